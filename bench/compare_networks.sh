#!/usr/bin/env bash
# The controlled comparison of the three networks (EVALUATION.md): the 3D-CNN, the CNN and
# the DNN trained through one pipeline, with the same sessions, inputs and budget, over
# several training seeds, then flown once on the validation suite and the test maps.
#
#     bench/compare_networks.sh MODE WORK [SEEDS] [TRIALS]
#
# thesis:  the thesis's setting: frames only (no heading), no hidden layer, the thesis's
#          padded 3D-CNN (`--temporal same`), behaviour cloning on one session of the
#          teacher (60 simulated minutes, seed 1000), plain view.
# thesis-causal: the same with kestrel's causal 3D-CNN (the padded one trains about 5×
#          slower here); the CNN and DNN runs are the thesis mode's own, shared.
# kestrel: kestrel's pipeline: the heading, a hidden layer of 256 units for the 3D-CNN and
#          the CNN (the DNN has its own three hidden layers), the causal 3D-CNN, behaviour
#          cloning for 4500 iterations (3x the preset's; BENCHMARKS.md, "Longer behaviour
#          cloning for the 3D-CNN") on a teacher session of 120 simulated minutes (seed
#          1000: the 60-minute session's episodes and as many more; BENCHMARKS.md, "Two
#          hours of the teacher") and DAgger rounds of 15 minutes, rounds 1-2 on train.ron's
#          layouts and 3-4 on train_fences.ron's (BENCHMARKS.md, "Two more DAgger rounds"),
#          the round kept the one `dagger` chooses on the validation suites (chosen.json),
#          mirror view.
#
# SEEDS (default "1 2 3") are the training seeds (kestrel: also DAgger's layout seeds,
# 1000·SEED); TRIALS (default 10) the trials per test map. Everything else is equal across
# networks. Results: WORK/MODE/report (one `trials` run of every network and seed, with the
# expert), and the table `bench/compare_networks.py WORK/MODE/report` prints. Run from the
# repository root after `cargo build --release`; resumable (finished steps are kept).
set -euo pipefail
mode="${1:?thesis, thesis-causal or kestrel}"
work="${2:?a work folder}"
seeds="${3:-1 2 3}"
trials="${4:-10}"
bin="${CARGO_TARGET_DIR:-target}/release"
# shellcheck source=bench/lib.sh
source bench/lib.sh
minutes=60
[ "$mode" = kestrel ] && minutes=120
data="$work/data/teacher-${minutes}m"
record_teacher "$data" "$minutes"
policies=()
for seed in $seeds; do
    for model in 3dcnn cnn dnn; do
        run="$work/$mode/$model-s$seed"
        case "$mode" in
        thesis | thesis-causal)
            run="$work/thesis/$model-s$seed"
            flags=(--no-heading)
            if [ "$model" = 3dcnn ] && [ "$mode" = thesis ]; then
                run="$work/thesis/3dcnn-padded-s$seed"
                flags+=(--temporal same)
            elif [ "$model" = 3dcnn ]; then
                run="$work/thesis/3dcnn-causal-s$seed"
            fi
            train "$run" --model "$model" "${flags[@]}" --seed "$seed" --data "$data"
            policies+=(--policy "$model:$run")
            ;;
        kestrel)
            pipeline_train "$model" "$seed" "$data" "$work/$mode/$model-bc-s$seed" "$run"
            chosen="$(json_field "$run/chosen.json" model)"
            policies+=(--policy "$model:$chosen@mirror")
            ;;
        *)
            echo "mode: thesis, thesis-causal or kestrel, not $mode" >&2
            exit 2
            ;;
        esac
    done
done
# REPORT=0 stops here: bench/bundle.sh trains through this script and flies its own report.
[ "${REPORT:-1}" = 0 ] && exit 0
report="$work/$mode/report"
if [ -f "$report/run.json" ]; then
    "$bin/trials" --headless --resume --out "$report"
else
    "$bin/trials" --headless "${policies[@]}" --suite scenes/validation.ron \
        --map scenes/test_1.ron scenes/test_2.ron scenes/test_3.ron scenes/test_4.ron \
        --trials "$trials" --out "$report"
fi
python3 bench/compare_networks.py "$report"
