#!/usr/bin/env bash
# Makes the bundle, assets/models/{3dcnn,cnn,dnn}, by the documented pipeline under the
# protocol of EVALUATION.md, then flies it once where no choice looks:
#
#     bench/bundle.sh WORK [SEEDS] [ENSEMBLE]
#
# 1. Trains every network for every training seed in SEEDS (default "1"): kestrel's pipeline
#    of bench/compare_networks.sh (one teacher session of 120 simulated minutes, behaviour
#    cloning, four DAgger rounds of 15 minutes, rounds 3-4 on scenes/train_fences.ron, each
#    round's student flown on the validation suites, `chosen.json` naming the round with
#    the best mean success over them).
# 2. For each network, the seed whose chosen round has the best mean validation success
#    (then the farthest mean point) becomes the candidate, WORK/candidates/NET
#    (bench/bundle.py pick; checkpoints left out). A network named in ENSEMBLE (e.g.
#    `3dcnn`, or `3dcnn,cnn`) gets instead the ensemble of every seed's chosen round,
#    members in the order of SEEDS (how the bundled 3D-CNN is made: SEEDS "1 2", ENSEMBLE
#    3dcnn; each decision then costs one network per seed).
# 3. The bundle in assets/models and the candidates fly the validation suites with the
#    mirror view, as the bundle flies (WORK/bundle-validation), on their second draw: the
#    suites' generators from seed 5 000 500 000 (WORK/validation-draw2, names draw2_*), which
#    no round choice or pick reads, so a candidate that was the best of many rounds on the
#    first 100 layouts is not favoured by that choice. A candidate replaces its network's
#    bundle only if its mean success over the suites is higher (bench/bundle.py decide,
#    WORK/candidates/decision.json). src/shipped.rs names the bundled folders it builds into
#    the binaries (an ensemble's members too): after a replacement that changes them, edit
#    its MODELS (the build names a missing file; a test, members that differ).
# 4. After every choice: the bundle, the teacher and the expert flown on the test maps (50
#    trials each) and on fresh layouts of every validation suite that no file holds (the
#    suites' generators with seeds from 7 000 000 000, written to WORK/fresh), which no step
#    above has seen.
#
# Resumable: finished steps are kept. Run from the repository root after
# `cargo build --release`. About 49 minutes with the default single seed on the project's
# 2-core machine (BENCHMARKS.md, "The bundle's pipeline with four rounds, all three
# networks"): the teacher's session 2 min, the 3D-CNN's training 28 min, the CNN's 6.5, the
# DNN's 4.5, the flights 7; each further seed about 40 minutes more.
set -euo pipefail
work="${1:?a work folder}"
seeds="${2:-1}"
ensemble="${3:-}"
bin="${CARGO_TARGET_DIR:-target}/release"
# shellcheck source=bench/lib.sh
source bench/lib.sh
REPORT=0 bench/compare_networks.sh kestrel "$work" "$seeds"
# shellcheck disable=SC2086 # the seeds are separate arguments
python3 bench/bundle.py pick "$work/kestrel" "$work/candidates" $seeds ${ensemble:+--ensemble "$ensemble"}
fresh_suites "$work/validation-draw2" 5000500000 draw2
both=()
for model in 3dcnn cnn dnn; do
    both+=(--policy "$model:assets/models/$model@mirror" --policy "$model:$work/candidates/$model@mirror")
done
fly "$work/bundle-validation" "${both[@]}" "${suites[@]}"
[ -f "$work/candidates/decision.json" ] ||
    python3 bench/bundle.py decide "$work/bundle-validation" "$work/candidates" assets/models
bundle=()
for model in 3dcnn cnn dnn; do
    bundle+=(--policy "$model:assets/models/$model@mirror")
done
fly "$work/bundle-test" "${bundle[@]}" --policy teacher --trials 50
fresh_suites "$work/fresh" 7000000000
fly "$work/bundle-fresh" "${bundle[@]}" --policy teacher "${suites[@]}"
