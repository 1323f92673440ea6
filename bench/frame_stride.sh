#!/usr/bin/env bash
# Does the 3D-CNN fly better with a longer memory? The bundle pipeline's behaviour cloning
# (the 120 simulated minutes of the teacher that bench/compare_networks.sh kestrel records,
# the causal 3D-CNN with the heading and a hidden layer of 256, 4500 iterations) with clips of
# 15 frames taken STRIDE frames apart (`train --frame-stride`: 1 is today's 1 s clip, 2 spans
# about 2 s, 3 about 2.8 s), for each training seed; then every model trained under WORK flown
# with the mirror view on the six validation suites in one `trials` run, and a table of
# success per suite.
#
#   bench/frame_stride.sh WORK [SEEDS] [STRIDES]     (defaults "1 2 3" and "1 2")
#
# Run from the repository root after `cargo build --release`; resumable (finished steps are
# kept; a new stride or seed adds its runs and the flight is flown again for all of them).
set -euo pipefail
work="${1:?a work folder}"
seeds="${2:-1 2 3}"
strides="${3:-1 2}"
bin="${CARGO_TARGET_DIR:-target}/release"
# shellcheck source=bench/lib.sh
source bench/lib.sh
data="$work/data/teacher-120m"
record_teacher "$data" 120
for stride in $strides; do
    for seed in $seeds; do
        train "$work/runs/stride$stride-s$seed" --model 3dcnn --hidden 256 --seed "$seed" \
            --iterations 4500 --frame-stride "$stride" --data "$data"
    done
done
policies=()
for run in "$work"/runs/*/; do
    [ -f "$run/eval.json" ] && policies+=(--policy "3dcnn:${run%/}@mirror")
done
suites=()
for scene in scenes/validation*.ron; do suites+=(--suite "$scene"); done
flight="$work/validation-$(date +%s)"
"$bin/trials" --headless "${policies[@]}" "${suites[@]}" --out "$flight"
python3 - "$flight/trials.csv" <<'PY'
import csv, sys
from collections import defaultdict
wins = defaultdict(lambda: defaultdict(list))
for row in csv.DictReader(open(sys.argv[1])):
    wins[row["policy"]][row["map"]].append(row["outcome"] == "success")
suites = ["validation", "validation_barriers", "validation_pockets", "validation_poles",
          "validation_widths", "validation_clusters"]
print("| policy | random field | barriers | pockets | poles | widths | fences | mean |")
print("|---|" + "---:|" * 7)
for policy, maps in wins.items():
    rates = [100 * sum(maps[s]) / len(maps[s]) for s in suites]
    print(f"| {policy} | " + " | ".join(f"{r:.0f}" for r in rates)
          + f" | {sum(rates) / len(rates):.1f} |")
PY
