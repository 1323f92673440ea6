"""What the bench/ tables share: trials read back, and differences paired by training seed.
Standard library only; imported by the scripts beside it (run from the repository root).
"""

import csv
import statistics
from collections import defaultdict
from pathlib import Path

# Student's t at 95 %, two-sided, for n - 1 degrees of freedom (from 9 on, 2.262).
T95 = {1: 12.71, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306}


def outcomes(flight: Path) -> dict:
    """Per policy spec, per map or suite: the list of its trials' successes (trials.csv)."""
    result = defaultdict(lambda: defaultdict(list))
    with open(flight / "trials.csv", newline="") as f:
        for row in csv.DictReader(f):
            result[row["policy"]][row["map"]].append(row["outcome"] == "success")
    return result


def print_differences(title: str, seeds: list, diff: list) -> None:
    """Prints `title`, then per seed its row of differences (shares, as percentage points),
    their mean, and with several seeds the mean's 95 % Student's t interval."""
    print(title)
    for seed, d in zip(seeds, diff):
        print(f"  seed {seed}: " + ", ".join(f"{100 * x:+.1f}" for x in d))
    cols = list(zip(*diff))
    means = [statistics.mean(c) for c in cols]
    print("  mean: " + ", ".join(f"{100 * x:+.1f}" for x in means))
    if len(diff) > 1:
        t = T95.get(len(diff) - 1, 2.262)
        half = [t * statistics.stdev(c) / len(c) ** 0.5 for c in cols]
        print("  95 % interval of the mean over seeds: " + ", ".join(
            f"[{100 * (m - h):+.1f}, {100 * (m + h):+.1f}]" for m, h in zip(means, half)))


def print_arms(flight: Path, arms: tuple, seeds: list, specs: list) -> None:
    """Per seed, each of two arms' students in the `trials` run `flight` (specs: arm A's by
    seed, then arm B's): success per suite and the mean, %, and the round flown; then A
    minus B with the 95 % t interval of the mean over seeds."""
    trials = outcomes(flight)
    suites = sorted(trials[specs[0]])
    rates = {s: [statistics.mean(trials[s][m]) for m in suites] for s in specs}
    print("| arm | seed | round | " + " | ".join(suites) + " | mean |")
    print("|---|---:|---|" + "---:|" * (len(suites) + 1))
    n = len(seeds)
    for arm, group in ((arms[0], specs[:n]), (arms[1], specs[n:])):
        for seed, spec in zip(seeds, group):
            r = rates[spec]
            print(f"| {arm} | {seed} | {Path(spec.split(':', 1)[1]).parent.name} | "
                  + " | ".join(f"{100 * x:.0f}" for x in r)
                  + f" | {100 * statistics.mean(r):.1f} |")
    diff = [[statistics.mean(rates[a]) - statistics.mean(rates[b])]
            + [x - y for x, y in zip(rates[a], rates[b])]
            for a, b in zip(specs[:n], specs[n:])]
    print_differences(f"{arms[0]} minus {arms[1]} (mean, then " + ", ".join(suites) + "):",
                      seeds, diff)


if __name__ == "__main__":
    # python3 bench/seeds.py FLIGHT "ARM A" "ARM B" "SEEDS" --policy SPEC ... (A's, then B's)
    import sys
    flight, arm_a, arm_b, seed_list = sys.argv[1:5]
    print_arms(Path(flight), (arm_a, arm_b), seed_list.split(), sys.argv[6::2])
