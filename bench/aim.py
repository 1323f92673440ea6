"""The numbers of bench/aim.sh beside its flight. Standard library only.

    python3 bench/aim.py lead SESSION
    python3 bench/aim.py loss WITH WITHOUT

`lead`: what the aim carries in a recorded session (format 3, the teacher's): on frames
labelled straight, how often the aim lies more than LEAD_DEG off the heading; before each turn
(a left or right label after a straight one), for how many frames the aim already lay more
than LEAD_DEG towards that turn.

`loss`: how much higher the training loss of the run WITH the aim's term is than the run
WITHOUT it (two `train --out` folders, their loss.csv), over the first FIRST and the last
LAST iterations: the aim's own squared error, as the network learns it.
"""

import csv
import math
import statistics
import sys
from pathlib import Path

LEAD_DEG = 3.0  # an aim this far off the heading counts as steering somewhere, degrees
FIRST, LAST = 50, 200  # iterations over which `loss` averages


def lead(session: Path) -> None:
    straight_off, runs = [], []
    for labels in sorted(session.glob("episodes/*/labels.csv")):
        with labels.open() as f:
            rows = [(r["label"], math.degrees(float(r["aim"]))) for r in csv.DictReader(f)]
        for i, (label, aim) in enumerate(rows):
            if label == "straight":
                straight_off.append(abs(aim))
            elif i > 0 and rows[i - 1][0] == "straight":
                # The aim is relative to the heading, positive to the left.
                toward = 1 if label == "left" else -1
                n = 0
                while i - n - 1 >= 0 and rows[i - n - 1][0] == "straight" \
                        and toward * rows[i - n - 1][1] > LEAD_DEG:
                    n += 1
                runs.append(n)
    if not runs:
        sys.exit(f"{session}: no turn after a straight frame in any episodes/*/labels.csv")
    off = [a for a in straight_off if a > LEAD_DEG]
    print(f"{session}: straight frames with the aim more than {LEAD_DEG:g}° off "
          f"{len(off) / len(straight_off):.0%} of {len(straight_off)} (median of those "
          f"{statistics.median(off):.0f}°)")
    print(f"before a turn, frames with the aim more than {LEAD_DEG:g}° towards it: median "
          f"{statistics.median(runs):g} ({statistics.median(runs) / 15:.1f} s); 3 or more before "
          f"{sum(n >= 3 for n in runs) / len(runs):.0%} of {len(runs)} turns")


def losses(run: Path) -> list:
    with (run / "loss.csv").open() as f:
        return [float(r["loss"]) for r in csv.DictReader(f)]


def loss(with_aim: Path, without: Path) -> None:
    a, b = losses(with_aim), losses(without)
    if len(a) != len(b) or len(a) < FIRST + LAST:
        sys.exit(f"{with_aim} and {without}: loss.csv of {len(a)} and {len(b)} iterations, "
                 f"not the same number of at least {FIRST + LAST}")
    first = statistics.mean(a[:FIRST]) - statistics.mean(b[:FIRST])
    last = statistics.mean(a[-LAST:]) - statistics.mean(b[-LAST:])
    print(f"{with_aim} minus {without}: loss {first:+.2f} over the first {FIRST} iterations, "
          f"{last:+.2f} over the last {LAST}")


def main() -> None:
    if len(sys.argv) == 3 and sys.argv[1] == "lead":
        lead(Path(sys.argv[2]))
    elif len(sys.argv) == 4 and sys.argv[1] == "loss":
        loss(Path(sys.argv[2]), Path(sys.argv[3]))
    else:
        sys.exit(__doc__)


if __name__ == "__main__":
    main()
