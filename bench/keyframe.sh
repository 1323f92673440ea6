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
against_pipeline "$work" "$work/keyframe/draw3-w$weight" "weight $weight" "weight 1" "$seeds" \
    "${chosen[@]}"
