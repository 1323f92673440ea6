"""How the learned students of a `trials` run fail on one suite: heading at the end, turns
held into the collision, where along the corridor, and how many students fail each layout.
Standard library only.

    python3 bench/failures.py FLIGHT [SUITE] [GROUP...]

FLIGHT is a `trials --out` folder (its trials/*.json hold every trajectory); SUITE its suite
or map name (default draw3_clusters, the third draw's fences). Each GROUP, a substring of
policy specs, gets its own line of the heading and held-turn counts. The expert is left out.
"""

import json
import math
import statistics
import sys
from collections import Counter, defaultdict
from pathlib import Path


def failure(trial: dict) -> dict:
    """What a failed trial's trajectory ends in."""
    path = trial["trajectory"]
    last = path[-1]
    held = 0
    for point in reversed(path):
        if point["command"] != last["command"]:
            break
        held += 1
    return {
        "end_deg": abs(math.degrees(last["heading"])),
        "max_deg": max(abs(math.degrees(p["heading"])) for p in path),
        "turning": last["command"] != "Straight",
        "held_s": held / 15,
        "x": last["x"],
    }


def counts(failures: list) -> str:
    end = [f["end_deg"] for f in failures]
    return (f"{len(failures)} failures: heading at the end within 45° {sum(d <= 45 for d in end)}, "
            f"45–90° {sum(45 < d <= 90 for d in end)}, past 90° {sum(d > 90 for d in end)} "
            f"(past 90° at some point {sum(f['max_deg'] > 90 for f in failures)}); "
            f"a turn held 1 s or more into it {sum(f['turning'] and f['held_s'] >= 1 for f in failures)}")


def main() -> None:
    flight = Path(sys.argv[1])
    suite = sys.argv[2] if len(sys.argv) > 2 else "draw3_clusters"
    groups = sys.argv[3:]
    failures, outcomes = [], Counter()
    failed_by = defaultdict(set)
    for file in sorted((flight / "trials").glob(f"*__{suite}__*.json")):
        trial = json.loads(file.read_text())
        if trial["policy"] == "expert" or trial["outcome"] == "success":
            continue
        outcomes[trial["outcome"]] += 1
        failures.append((trial["policy"], failure(trial)))
        failed_by[trial["layout_seed"]].add(trial["policy"])
    if not failures:
        print(f"{flight}: no failures on {suite}")
        return
    every = [f for _, f in failures]
    print(f"{suite}: " + counts(every) + "; " + ", ".join(f"{k} {n}" for k, n in outcomes.items()))
    for group in groups:
        print(f"  {group}: " + counts([f for p, f in failures if group in p]))
    xs = [f["x"] for f in every]
    print(f"x at the end: {min(xs):.1f} to {max(xs):.1f} m, median {statistics.median(xs):.1f} m")
    per_layout = Counter(len(p) for p in failed_by.values())
    print(f"layouts failed by at least one student: {len(failed_by)}; by k students: "
          + ", ".join(f"{k}: {n}" for k, n in sorted(per_layout.items())))


if __name__ == "__main__":
    main()
