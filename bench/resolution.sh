#!/usr/bin/env bash
# Does the student see more at 80×60 than at 40×30? The bundle pipeline's steps for one
# network (bench/compare_networks.sh kestrel: behaviour cloning for 4500 iterations on the
# teacher's 120 simulated minutes, DAgger rounds 1-2 on train.ron and 3-4 on
# train_fences.ron, the round chosen on the six validation suites), once with the camera's
# 160×120 frames downsampled by 4 (the cpu preset) and once by 2, everything else equal:
#
#     bench/resolution.sh WORK [SEEDS] [MODEL] [DOWNSAMPLES]   (defaults "1 2 3", cnn, "4 2")
#
# Every run's chosen round is then flown, plain view, on a third draw of the validation
# suites (their generators from seed 5 000 600 000, WORK/draw3), which no round choice and
# no bundle decision reads: WORK/resolution/draw3-MODEL. Runs: WORK/resolution/MODEL-dD-sS.
# Run from the repository root after `cargo build --release`; resumable.
set -euo pipefail
work="${1:?a work folder}"
seeds="${2:-1 2 3}"
model="${3:-cnn}"
downsamples="${4:-4 2}"
bin="${CARGO_TARGET_DIR:-target}/release"
# shellcheck source=bench/lib.sh
source bench/lib.sh
data="$work/data/teacher-120m"
record_teacher "$data" 120
policies=()
for seed in $seeds; do
    for d in $downsamples; do
        run="$work/resolution/$model-d$d-s$seed"
        pipeline_train "$model" "$seed" "$data" "$run-bc" "$run" --downsample "$d"
        policies+=(--policy "$model:$(json_field "$run/chosen.json" model)")
    done
done
third_draw "$work"
fly "$work/resolution/draw3-$model" "${policies[@]}" --policy expert "${suites[@]}"
