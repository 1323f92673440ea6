"""The numbers of bench/label_lead.sh. Standard library only.

    python3 bench/label_lead.py choose WORK SEED LEAD...
    python3 bench/label_lead.py table WORK

`choose`: of the students WORK/leadL-sSEED, the lead whose mean success over the validation
suites is highest (ties: the smaller lead), as a number of frames.

`table`: every student's validation flight (success per suite, %, their mean, and the held-out
balanced accuracy of its training); then, per training seed, the final students on the fresh
layouts (WORK/final-fresh) and the test maps (WORK/final-test) with 95 % Wilson intervals per
test map, the pilots beside them, and the chosen lead minus lead 0 per seed with a 95 %
Student's t interval of the mean over seeds.
"""

import json
import math
import re
import statistics
import sys
from collections import defaultdict
from pathlib import Path

from seeds import outcomes, print_differences


def rate(trials: list) -> float:
    return sum(trials) / len(trials)


def validation(run: Path) -> dict:
    """A student's success per validation suite, from its own flight."""
    maps = next(v for k, v in outcomes(run / "validation").items() if k.startswith("3dcnn:"))
    return {m: rate(v) for m, v in maps.items()}


def wilson(k: int, n: int) -> tuple:
    z = 1.96
    centre = (k + z * z / 2) / (n + z * z)
    half = z * math.sqrt(k * (n - k) / n + z * z / 4) / (n + z * z)
    return centre - half, centre + half


def name(suite: str) -> str:
    suite = suite.removeprefix("fresh").removeprefix("validation").removeprefix("_")
    return suite or "random field"


def choose(work: Path, seed: str, leads: list) -> int:
    means = {int(lead): statistics.mean(validation(work / f"lead{lead}-s{seed}").values())
             for lead in leads}
    return max(sorted(means), key=lambda lead: means[lead])


def runs(work: Path) -> list:
    """(lead, seed, folder) of every student, by lead then seed."""
    found = []
    for run in work.glob("lead*-s*"):
        m = re.fullmatch(r"lead(\d+)-s(\d+)", run.name)
        if m and (run / "validation" / "trials.csv").exists():
            found.append((int(m[1]), int(m[2]), run))
    return sorted(found)


def table(work: Path) -> None:
    found = runs(work)
    suites = sorted(validation(found[0][2]))
    head = ["lead (frames)", "seed", "held-out balanced accuracy"] + [name(s) for s in suites]
    print("| " + " | ".join(head + ["mean"]) + " |")
    print("|" + "---|" * (len(head) + 1))
    for lead, seed, run in found:
        v = validation(run)
        accuracy = json.loads((run / "eval.json").read_text())["test_balanced_accuracy"]
        cells = [f"{100 * v[s]:.0f}" for s in suites] + [f"{100 * statistics.mean(v.values()):.1f}"]
        print(f"| {lead} | {seed} | {100 * accuracy:.1f} % | " + " | ".join(cells) + " |")
    if not (work / "final-test" / "trials.csv").exists():
        return
    fresh, test = outcomes(work / "final-fresh"), outcomes(work / "final-test")
    fresh_suites = sorted(next(iter(fresh.values())))
    maps = sorted(next(iter(test.values())))
    head = ["student or pilot"] + [name(s) for s in fresh_suites] + ["fresh mean"] + maps
    print("\n| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    by_lead = defaultdict(dict)
    for spec in fresh:
        m = re.search(r"/lead(\d+)-s(\d+)@", spec)
        f, t = fresh[spec], test[spec]
        mean = statistics.mean(rate(f[s]) for s in fresh_suites)
        cells = [f"{100 * rate(f[s]):.0f}" for s in fresh_suites] + [f"{100 * mean:.1f}"]
        for map_ in maps:
            lo, hi = wilson(sum(t[map_]), len(t[map_]))
            cells.append(f"{100 * rate(t[map_]):.0f} [{100 * lo:.0f}–{100 * hi:.0f}]")
        label = f"lead {m[1]}, seed {m[2]}" if m else spec
        print(f"| {label} | " + " | ".join(cells) + " |")
        if m:
            by_lead[int(m[1])][int(m[2])] = [mean] + [rate(t[map_]) for map_ in maps]
    for lead, per_seed in sorted(by_lead.items()):
        cols = list(zip(*per_seed.values()))
        print(f"lead {lead}, mean over seeds {sorted(per_seed)} (fresh mean, then each test map): "
              + ", ".join(f"{100 * statistics.mean(c):.1f}" for c in cols))
    leads = sorted(by_lead)
    if len(leads) == 2:
        base, led = by_lead[leads[0]], by_lead[leads[1]]
        seeds = sorted(set(base) & set(led))
        diff = [[a - b for a, b in zip(led[s], base[s])] for s in seeds]
        print_differences(f"\nlead {leads[1]} minus lead {leads[0]}, percentage points (fresh "
                          "mean, then each test map):", seeds, diff)


if __name__ == "__main__":
    if len(sys.argv) >= 5 and sys.argv[1] == "choose":
        print(choose(Path(sys.argv[2]), sys.argv[3], sys.argv[4:]))
    elif len(sys.argv) == 3 and sys.argv[1] == "table":
        table(Path(sys.argv[2]))
    else:
        sys.exit(__doc__)
