#!/usr/bin/env bash
# Does a cosine learning rate make a better 3D-CNN through the bundle's whole pipeline? The
# bundle pipeline's 3D-CNN (bench/bundle.sh: the teacher's 120 simulated minutes, behaviour
# cloning with the heading and a hidden layer of 256 for 4500 iterations, then two DAgger
# rounds of 15 minutes and 500 iterations, the round chosen on the six validation suites)
# with `--lr-schedule SCHEDULE` on `train` and on `dagger` (with `cosine` each round anneals
# its own iterations), for each schedule and training seed; everything else is equal.
# Prints each run's chosen round (plain view, as `dagger` flies the suites).
#
#   bench/lr_schedule.sh WORK [SEEDS] [SCHEDULES]     (defaults "1 2 3" and "constant cosine")
#
# Run from the repository root after `cargo build --release`; resumable (finished steps are
# kept; an interrupted DAgger run resumes). About 20 minutes a run on the project's 2-core
# machine (behaviour cloning 13, DAgger 7).
set -euo pipefail
work="${1:?a work folder}"
seeds="${2:-1 2 3}"
schedules="${3:-constant cosine}"
bin="${CARGO_TARGET_DIR:-target}/release"
# shellcheck source=bench/lib.sh
source bench/lib.sh
data="$work/data/teacher-120m"
record_teacher "$data" 120
for schedule in $schedules; do
    for seed in $seeds; do
        bc="$work/runs/$schedule-s$seed"
        train "$bc" --model 3dcnn --hidden 256 --seed "$seed" --iterations 4500 \
            --lr-schedule "$schedule" --data "$data"
        run="$work/dagger/$schedule-s$seed"
        dagger "$run" --model 3dcnn --rounds 2 --minutes 15 --round-iterations 500 \
            --seed "$((1000 * seed))" --lr-schedule "$schedule" --bc-data "$data" \
            --bc-model "$bc"
        python3 - "$run/chosen.json" "$schedule" "$seed" <<'PY'
import json, sys
chosen = json.load(open(sys.argv[1]))
print(f"{sys.argv[2]} seed {sys.argv[3]}: round {chosen['round']}, "
      f"{100 * chosen['validation_success']:.1f} % mean validation success")
PY
    done
done
