"""The numbers of bench/hg_vs_bc.sh. Standard library only.

    python3 bench/hg_vs_bc.py minutes HG_RUN
    python3 bench/hg_vs_bc.py table WORK SEED...

`minutes`: the simulated minutes the person flew in a human-gated DAgger run, all rounds
together (rounds.csv's cumulative labels, 15 frames a second), to one decimal.

`table`: per training seed, HG-DAgger's chosen student beside behaviour cloning on as many
minutes of the person as HG-DAgger's last round had in all, on the fresh layouts
(WORK/final-fresh) and the test maps (WORK/final-test): success per suite and map, %, and
the mean over the suites.
"""

import csv
import json
import statistics
import sys
from collections import defaultdict
from pathlib import Path

FPS = 15


def minutes(hg: Path, up_to: int = -1) -> float:
    """The person's minutes in rounds 0 to `up_to` (default: all)."""
    with open(hg / "rounds.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    return round(int(rows[up_to]["labels"]) / FPS / 60, 1)


def success(flight: Path) -> dict:
    """Per policy spec, per map or suite: the share of trials that reached the goal."""
    outcomes = defaultdict(lambda: defaultdict(list))
    with open(flight / "trials.csv", newline="") as f:
        for row in csv.DictReader(f):
            outcomes[row["policy"]][row["map"]].append(row["outcome"] == "success")
    return {p: {m: sum(v) / len(v) for m, v in maps.items()} for p, maps in outcomes.items()}


def table(work: Path, seeds: list) -> None:
    fresh, test = success(work / "final-fresh"), success(work / "final-test")
    suites = sorted(next(iter(fresh.values())))
    maps = sorted(next(iter(test.values())))
    names = ["random field" if s == "fresh" else s.removeprefix("fresh_") for s in suites]
    head = ["seed", "student", "human min"] + names
    head += ["fresh mean"] + maps
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    gains = defaultdict(list)
    for seed in seeds:
        hg = work / f"hg-s{seed}"
        chosen = json.loads((hg / "chosen.json").read_text())
        bc_run = work / f"bc-s{seed}"
        for pipeline, name, spec, human in (
            ("HG", f"HG-DAgger round {chosen['round']}", f"cnn:{chosen['model']}",
             minutes(hg, chosen["round"])),
            ("BC", "BC at HG's minutes", f"cnn:{bc_run}", minutes(hg)),
        ):
            f, t = fresh[spec], test[spec]
            mean = statistics.mean(f.values())
            gains[pipeline].append([mean] + [t[m] for m in maps])
            cells = [f"{100 * f[s]:.0f}" for s in suites] + [f"{100 * mean:.1f}"]
            cells += [f"{100 * t[m]:.0f}" for m in maps]
            print(f"| {seed} | {name} | {human} | " + " | ".join(cells) + " |")
    pilot = next(p for p in fresh if p.startswith("human-sim"))
    f, t = fresh[pilot], test[pilot]
    cells = [f"{100 * f[s]:.0f}" for s in suites] + [f"{100 * statistics.mean(f.values()):.1f}"]
    print(f"| – | {pilot} flying | – | " + " | ".join(cells + [f"{100 * t[m]:.0f}" for m in maps]) + " |")
    diff = [[h - b for h, b in zip(hr, br)] for hr, br in zip(gains["HG"], gains["BC"])]
    print("\nHG-DAgger minus BC, percentage points, per seed (fresh mean, then each test map):")
    for seed, d in zip(seeds, diff):
        print(f"  seed {seed}: " + ", ".join(f"{100 * x:+.1f}" for x in d))
    cols = list(zip(*diff))
    means = [statistics.mean(col) for col in cols]
    print("  mean: " + ", ".join(f"{100 * x:+.1f}" for x in means))
    if len(diff) > 1:
        # Student's t at 95 %, two-sided, for n - 1 degrees of freedom (from 9 on, 2.262).
        t = {1: 12.71, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306}
        t = t.get(len(diff) - 1, 2.262)
        half = [t * statistics.stdev(col) / len(col) ** 0.5 for col in cols]
        print("  95 % interval of the mean over seeds: " + ", ".join(
            f"[{100 * (m - h):+.1f}, {100 * (m + h):+.1f}]" for m, h in zip(means, half)))


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "minutes":
        print(minutes(Path(sys.argv[2])))
    elif len(sys.argv) >= 4 and sys.argv[1] == "table":
        table(Path(sys.argv[2]), sys.argv[3:])
    else:
        sys.exit(__doc__)
