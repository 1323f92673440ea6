#!/usr/bin/env bash
# Does a wider network make a better student? `--channels C` gives the convolutions C and 2C
# channels (the thesis's: 8 and 16). The bundle pipeline's steps for one network
# (bench/compare_networks.sh kestrel: behaviour cloning for 4500 iterations on the teacher's
# 120 simulated minutes, DAgger rounds 1-2 on train.ron and 3-4 on train_fences.ron, the round
# chosen on the six validation suites), once with 8 channels and once with C, everything else
# equal (the wider network draws other initial weights, its layers having other shapes; its
# batches are the same):
#
#     bench/channels.sh WORK [SEEDS] [MODEL] [C]   (defaults "1 2 3", cnn, 16)
#
# Runs: WORK/channels/MODEL-cN-sS (and -bc), one background job per seed, side by side.
# Every run's chosen round is then flown, plain view, on the third draw of the validation
# suites (WORK/draw3), which no round choice and no bundle decision reads:
# WORK/channels/draw3-MODEL-cC-sSEEDS, and the two arms' table and seed-paired differences
# printed (bench/seeds.py). Run from the repository root after `cargo build --release`;
# resumable. `bench learn --cpu-only --channels 8,C` times both widths.
set -euo pipefail
work="${1:?a work folder}"
seeds="${2:-1 2 3}"
model="${3:-cnn}"
channels="${4:-16}"
bin="${CARGO_TARGET_DIR:-target}/release"
# shellcheck source=bench/lib.sh
source bench/lib.sh
data="$work/data/teacher-120m"
record_teacher "$data" 120
mkdir -p "$work/channels"
for seed in $seeds; do
    for c in 8 "$channels"; do
        run="$work/channels/$model-c$c-s$seed"
        pipeline_train "$model" "$seed" "$data" "$run-bc" "$run" --channels "$c"
    done > "$work/channels/$model-s$seed.log" 2>&1 &
done
wait
wide=() narrow=()
for seed in $seeds; do
    wide+=(--policy "$model:$(json_field "$work/channels/$model-c$channels-s$seed/chosen.json" model)")
    narrow+=(--policy "$model:$(json_field "$work/channels/$model-c8-s$seed/chosen.json" model)")
done
third_draw "$work"
flight="$work/channels/draw3-$model-c$channels-s${seeds// /}"
fly "$flight" "${wide[@]}" "${narrow[@]}" --policy expert "${suites[@]}"
python3 bench/seeds.py "$flight" "$channels channels" "8 channels" "$seeds" "${wide[@]}" "${narrow[@]}"
