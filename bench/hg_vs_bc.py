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

from seeds import outcomes, print_differences

FPS = 15


def minutes(hg: Path, up_to: int = -1) -> float:
    """The person's minutes in rounds 0 to `up_to` (default: all)."""
    with open(hg / "rounds.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    return round(int(rows[up_to]["labels"]) / FPS / 60, 1)


def success(flight: Path) -> dict:
    """Per policy spec, per map or suite: the share of trials that reached the goal."""
    return {p: {m: sum(v) / len(v) for m, v in maps.items()} for p, maps in outcomes(flight).items()}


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
    print_differences("\nHG-DAgger minus BC, percentage points, per seed (fresh mean, then each "
                      "test map):", seeds, diff)


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "minutes":
        print(minutes(Path(sys.argv[2])))
    elif len(sys.argv) >= 4 and sys.argv[1] == "table":
        table(Path(sys.argv[2]), sys.argv[3:])
    else:
        sys.exit(__doc__)
