#!/usr/bin/env bash
# Does weighting key clips (`--keyframe-weight W`: clips whose command changed in the 3
# frames before them) in the DAgger rounds make a better 3D-CNN? For each training seed, the
# bundle pipeline's four DAgger rounds (1-2 on train.ron, 3-4 on train_fences.ron) again from
# the same behaviour cloning (WORK/runs/constant-sS, bench/lr_schedule.sh) with the weight,
# everything else equal, so round 1 flies the same layouts with the same student and records
# the same data as the unweighted run (WORK/rounds/fences-sS, bench/fence_rounds.sh). Each
# run's round is chosen on the six validation suites (chosen.json); then the chosen rounds of
# both arms fly, plain view, on the third draw of the validation suites (generators from seed
# 5 000 600 000, WORK/draw3), which no round choice and no bundle decision reads:
# WORK/keyframe/draw3-wW.
#
#   bench/keyframe.sh WORK [SEEDS] [W]     (defaults "1 2 3 4" and 3)
#
# Run from the repository root after `cargo build --release`, `bench/lr_schedule.sh WORK
# SEEDS constant` and `bench/fence_rounds.sh WORK SEEDS fences`; resumable. About 13 minutes
# a run and 10 for the final flights on the project's 2-core machine.
set -euo pipefail
work="${1:?a work folder}"
seeds="${2:-1 2 3 4}"
weight="${3:-3}"
bin="${CARGO_TARGET_DIR:-target}/release"
# shellcheck source=bench/lib.sh
source bench/lib.sh
data="$work/data/teacher-120m"
chosen=()
for seed in $seeds; do
    run="$work/keyframe/w$weight-s$seed"
    pipeline_dagger 3dcnn "$seed" "$data" "$work/runs/constant-s$seed" "$run" \
        --keyframe-weight "$weight"
    chosen+=(--policy "3dcnn:$(json_field "$run/chosen.json" model)")
done
for seed in $seeds; do
    chosen+=(--policy "3dcnn:$(json_field "$work/rounds/fences-s$seed/chosen.json" model)")
done
third_draw "$work"
fly "$work/keyframe/draw3-w$weight" "${chosen[@]}" "${suites[@]}"
# Per seed, each arm's chosen round on the third draw (success %, per suite and the mean),
# then the weighted minus the unweighted arm with the 95 % t interval of the mean over seeds.
python3 - "$work/keyframe/draw3-w$weight" "$weight" "$seeds" "${chosen[@]}" <<'PY'
import statistics, sys
from pathlib import Path
sys.path.insert(0, "bench")
from seeds import outcomes, print_differences
flight, weight, seeds, specs = sys.argv[1], sys.argv[2], sys.argv[3].split(), sys.argv[5::2]
trials = outcomes(Path(flight))
suites = sorted(trials[specs[0]])
rates = {s: [statistics.mean(trials[s][m]) for m in suites] for s in specs}
print("| arm | seed | " + " | ".join(suites) + " | mean |")
print("|---|---:|" + "---:|" * (len(suites) + 1))
n = len(seeds)
for arm, group in ((f"weight {weight}", specs[:n]), ("weight 1", specs[n:])):
    for seed, spec in zip(seeds, group):
        r = rates[spec]
        print(f"| {arm} | {seed} | " + " | ".join(f"{100 * x:.0f}" for x in r)
              + f" | {100 * statistics.mean(r):.1f} |")
diff = [[statistics.mean(rates[a]) - statistics.mean(rates[b])]
        + [x - y for x, y in zip(rates[a], rates[b])] for a, b in zip(specs[:n], specs[n:])]
print_differences(f"weight {weight} minus weight 1 (mean, then " + ", ".join(suites) + "):",
                  seeds, diff)
PY
