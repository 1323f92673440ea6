#!/usr/bin/env bash
# Does a teacher that starts its turns later (`teacher:engage=E`, degrees; 12 by default) make
# a better 3D-CNN? The bundle pipeline for each training seed, everything else equal but the
# teacher: its 120-minute session (`record --policy teacher:engage=E`, layouts from seed
# 1000), behaviour cloning (4500 iterations), and the four DAgger rounds (1-2 on train.ron,
# 3-4 on train_fences.ron) labelled by that teacher (`dagger --teacher teacher:engage=E`).
# Each run's round is chosen on the six validation suites (chosen.json); then the chosen
# rounds fly, plain view, beside the pipeline's (WORK/rounds/fences-sS, bench/fence_rounds.sh)
# on the third draw of the validation suites (generators from seed 5 000 600 000,
# WORK/draw3), which no round choice and no bundle decision reads: WORK/engage/draw3-eE-sSEEDS
# (e.g. draw3-e18-s12).
#
#   bench/teacher_engage.sh WORK [SEEDS] [E]     (defaults "1 2" and 18)
#
# SEEDS are trained side by side. Run from the repository root after `cargo build
# --release`, `bench/lr_schedule.sh WORK SEEDS constant` and `bench/fence_rounds.sh WORK
# SEEDS fences`; resumable. About 75 minutes for two seeds on the project's 2-core machine.
set -euo pipefail
work="${1:?a work folder}"
seeds="${2:-1 2}"
engage="${3:-18}"
bin="${CARGO_TARGET_DIR:-target}/release"
# shellcheck source=bench/lib.sh
source bench/lib.sh
teacher="teacher:engage=$engage"
data="$work/engage/data/teacher-e$engage-120m"
record_teacher "$data" 120 "$teacher"
for seed in $seeds; do
    (
        bc="$work/engage/runs/e$engage-s$seed"
        train "$bc" --model 3dcnn --hidden 256 --seed "$seed" --iterations 4500 \
            --lr-schedule constant --data "$data"
        pipeline_dagger 3dcnn "$seed" "$data" "$bc" "$work/engage/rounds/e$engage-s$seed" \
            --lr-schedule constant --teacher "$teacher"
    ) > "$work/engage/e$engage-s$seed.log" 2>&1 &
done
wait
chosen_rounds "$work/engage/rounds/e$engage" "$seeds"
against_pipeline "$work" "$work/engage/draw3-e$engage-s${seeds// /}" "engage $engage" "engage 12" "$seeds" \
    "${chosen[@]}"
