#!/usr/bin/env bash
# Does learning the teacher's aim beside its command (`--aim-weight W`: where its plan
# steers, which moves before the command does) make a better 3D-CNN? The bundle pipeline for
# each training seed, everything else equal but the aim's loss: the teacher's 120-minute
# session recorded again with its aim (`record --policy teacher --minutes 120 --seed 1000`:
# the same frames and commands as the pipeline's, labels.csv format 3), behaviour cloning
# (4500 iterations, the aim's unit on the hidden layer of 256) and the four DAgger rounds (1-2
# on train.ron, 3-4 on train_fences.ron), all with `--aim-weight W`. The aim's unit draws its
# weights after every other layer, so each seed starts from the pipeline's network and draws
# its batches. Each run's round is chosen on the six validation suites (chosen.json); then
# the chosen rounds fly, plain view, beside the pipeline's (WORK/rounds/fences-sS,
# bench/fence_rounds.sh) on the third draw of the validation suites (WORK/draw3), which no
# round choice and no bundle decision reads: WORK/aim/draw3-wW-sSEEDS (e.g. draw3-w1-s12).
# Then bench/aim.py prints what the aim carries in the session, and per seed how far the
# behaviour cloning's loss lies above the pipeline's (WORK/runs/constant-sS).
#
#   bench/aim.sh WORK [SEEDS] [W]     (defaults "1 2" and 1)
#
# SEEDS are trained side by side. Run from the repository root after `cargo build
# --release`, `bench/lr_schedule.sh WORK SEEDS constant` and `bench/fence_rounds.sh WORK
# SEEDS fences`; resumable. About 75 minutes for two seeds on the project's 2-core machine.
set -euo pipefail
work="${1:?a work folder}"
seeds="${2:-1 2}"
weight="${3:-1}"
bin="${CARGO_TARGET_DIR:-target}/release"
# shellcheck source=bench/lib.sh
source bench/lib.sh
data="$work/aim/data/teacher-120m"
record_teacher "$data" 120
for seed in $seeds; do
    (
        bc="$work/aim/runs/w$weight-s$seed"
        train "$bc" --model 3dcnn --hidden 256 --seed "$seed" --iterations 4500 \
            --lr-schedule constant --aim-weight "$weight" --data "$data"
        pipeline_dagger 3dcnn "$seed" "$data" "$bc" "$work/aim/rounds/w$weight-s$seed" \
            --lr-schedule constant --aim-weight "$weight"
    ) > "$work/aim/w$weight-s$seed.log" 2>&1 &
done
wait
chosen_rounds "$work/aim/rounds/w$weight" "$seeds"
against_pipeline "$work" "$work/aim/draw3-w$weight-s${seeds// /}" "aim $weight" "commands alone" "$seeds" \
    "${chosen[@]}"
python3 bench/aim.py lead "$data"
for seed in $seeds; do
    python3 bench/aim.py loss "$work/aim/runs/w$weight-s$seed" "$work/runs/constant-s$seed"
done
