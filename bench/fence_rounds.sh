#!/usr/bin/env bash
# More DAgger rounds for the bundle pipeline's 3D-CNN, on which layouts? Takes the
# constant-rate runs of bench/lr_schedule.sh (the teacher's 120 minutes, behaviour cloning,
# DAgger rounds 1-2 on train.ron) and extends a copy of each to four rounds per arm:
#
#   more:   rounds 3-4 on train.ron, as rounds 1-2;
#   fences: rounds 3-4 on train_fences.ron (train.ron drawing 1-3 fences a layout, not 0-2).
#
# Each run's round is then chosen on the six validation suites (chosen.json), as before.
# Prints every run's rounds from 3 and the chosen round, plain view, as `dagger` flies them.
#
#   bench/fence_rounds.sh WORK [SEEDS] [ARMS] [ROUNDS]   (defaults "1 2 3", "more fences", 4)
#
# ROUNDS above 4 extends a copy of each four-round run (WORK/rounds/ARM-sS) on to ROUNDS
# rounds on the arm's layouts (WORK/rounds/ARMROUNDS-sS), then flies the chosen round of
# both, plain view, on a third draw of the validation suites (their generators from seed
# 5 000 600 000, WORK/draw3), which neither the round choices nor the bundle's decisions
# (second draw) read: WORK/rounds/draw3-ROUNDS.
#
# Run from the repository root after `cargo build --release` and `bench/lr_schedule.sh WORK
# SEEDS constant`; resumable. About 6 minutes a run per two rounds on the project's 2-core
# machine.
set -euo pipefail
work="${1:?a work folder}"
seeds="${2:-1 2 3}"
arms="${3:-more fences}"
rounds="${4:-4}"
bin="${CARGO_TARGET_DIR:-target}/release"
# shellcheck source=bench/lib.sh
source bench/lib.sh

chosen=()
for arm in $arms; do
    scene=scenes/train.ron
    [ "$arm" = fences ] && scene=scenes/train_fences.ron
    for seed in $seeds; do
        run="$work/rounds/$arm-s$seed"
        copy_run "$work/dagger/constant-s$seed" "$run"
        extend_dagger "$run" 4 "$scene"
        chosen+=(--policy "3dcnn:$(json_field "$run/chosen.json" model)")
        if [ "$rounds" -gt 4 ]; then
            copy_run "$run" "$work/rounds/$arm$rounds-s$seed"
            run="$work/rounds/$arm$rounds-s$seed"
            extend_dagger "$run" "$rounds" "$scene"
            # A round of 0-4 is the four-round run's model, flown already.
            [ "$(json_field "$run/chosen.json" round)" -gt 4 ] &&
                chosen+=(--policy "3dcnn:$(json_field "$run/chosen.json" model)")
        fi
        python3 - "$run" "$arm" "$seed" <<'PY'
import csv, json, sys
from pathlib import Path
run = Path(sys.argv[1])
chosen = json.loads((run / "chosen.json").read_text())["round"]
for row in csv.DictReader(open(run / "rounds.csv")):
    if int(row["round"]) >= 3 or int(row["round"]) == chosen:
        rates = [100 * float(v) for k, v in row.items() if k.endswith("_success")]
        print(f"{sys.argv[2]} seed {sys.argv[3]} round {row['round']}: "
              + " / ".join(f"{r:.0f}" for r in rates)
              + f" = {sum(rates) / len(rates):.1f} %" + ("  (chosen)" * (int(row["round"]) == chosen)))
PY
    done
done
if [ "$rounds" -gt 4 ]; then
    third_draw "$work"
    fly "$work/rounds/draw3-$rounds" "${chosen[@]}" --policy expert "${suites[@]}"
fi
