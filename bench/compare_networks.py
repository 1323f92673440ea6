"""The table of bench/compare_networks.sh: each network's success per column (the validation
suite, then each test map), as the mean over its training seeds with a 95 % t-interval over
seeds and every seed's own figure.

    python3 bench/compare_networks.py REPORT

REPORT is the `trials` folder the script wrote. A policy `NET:PATH/NET-sSEED...` is network
NET with training seed SEED; the expert is its own row. Standard library only.
"""

import csv
import re
import statistics
import sys
from collections import defaultdict

# Two-sided 95 % quantiles of Student's t, by degrees of freedom.
T95 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262}


def main(report: str) -> None:
    cells = defaultdict(lambda: [0, 0])  # (network, seed, column) -> [successes, trials]
    columns = []
    for row in csv.DictReader(open(f"{report}/trials.csv")):
        spec, column = row["policy"], row["map"]
        if column not in columns:
            columns.append(column)
        found = (re.findall(r"-s(\d+)", spec) or [None])[-1]
        network = spec.split(":")[0]
        seed = found if found and spec != "expert" else "-"
        cell = cells[(network, seed, column)]
        cell[0] += row["outcome"] == "success"
        cell[1] += 1
    columns.sort(key=lambda c: (not c.startswith("validation"), c))
    networks = sorted({n for n, _, _ in cells}, key=lambda n: (n == "expert", n))
    print("| network | " + " | ".join(columns) + " |")
    print("|---|" + "---:|" * len(columns))
    for network in networks:
        seeds = sorted({s for n, s, _ in cells if n == network})
        out = []
        for column in columns:
            rates = [100 * cells[(network, s, column)][0] / cells[(network, s, column)][1]
                     for s in seeds if cells[(network, s, column)][1]]
            mean = statistics.mean(rates)
            if len(rates) > 1:
                half = T95.get(len(rates) - 1, 1.96) * statistics.stdev(rates) / len(rates) ** 0.5
                interval = f" [{max(0, mean - half):.0f}–{min(100, mean + half):.0f}]"
            else:
                interval = ""
            each = "/".join(f"{r:.0f}" for r in rates)
            out.append(f"{mean:.1f} %{interval} ({each})")
        print(f"| {network} | " + " | ".join(out) + " |")
    print("\nMean over training seeds, % of trials reaching the goal, with a 95 % t-interval over"
          " seeds and each seed's figure in parentheses (validation: over its layouts;"
          " a test map: over starts of its one layout).")


if __name__ == "__main__":
    main(sys.argv[1])
