#!/usr/bin/env bash
# Do the DAgger rounds on fences train too little? The bundle pipeline's rounds 3-4 (on
# train_fences.ron) train 500 warm-started iterations of batch 50 on the pooled sessions,
# about 25 000 clips: less than one pass over the teacher's 108 000 frames and the rounds'
# 54 000. For each training seed, a copy of the pipeline's run up to round 2 (WORK/dagger/
# constant-sS, bench/lr_schedule.sh) gets rounds 3-4 with N iterations each, everything else
# equal, so round 3 flies the same student on the same layouts and records the same data as
# the pipeline's run (WORK/rounds/fences-sS, bench/fence_rounds.sh). Each run's round is
# chosen on the six validation suites (chosen.json); then the chosen rounds of both arms fly,
# plain view, on the third draw of the validation suites (generators from seed 5 000 600 000,
# WORK/draw3), which no round choice and no bundle decision reads: WORK/round-iterations/
# draw3-nN.
#
#   bench/round_iterations.sh WORK [SEEDS] [N]     (defaults "1 2 3 4" and 1500)
#
# Run from the repository root after `cargo build --release`, `bench/lr_schedule.sh WORK
# SEEDS constant` and `bench/fence_rounds.sh WORK SEEDS fences`; resumable. About 15 minutes
# a run at N = 1500 and 10 for the final flights on the project's 2-core machine.
set -euo pipefail
work="${1:?a work folder}"
seeds="${2:-1 2 3 4}"
n="${3:-1500}"
bin="${CARGO_TARGET_DIR:-target}/release"
# shellcheck source=bench/lib.sh
source bench/lib.sh
chosen=()
for seed in $seeds; do
    run="$work/round-iterations/n$n-s$seed"
    copy_run "$work/dagger/constant-s$seed" "$run"
    extend_dagger "$run" 4 scenes/train_fences.ron --round-iterations "$n"
    chosen+=(--policy "3dcnn:$(json_field "$run/chosen.json" model)")
done
against_pipeline "$work" "$work/round-iterations/draw3-n$n" "$n iterations" "500 iterations" \
    "$seeds" "${chosen[@]}"
