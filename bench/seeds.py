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
