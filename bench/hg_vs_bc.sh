#!/usr/bin/env bash
# Human-gated DAgger against behaviour cloning at equal human minutes (issue 27), over
# several training seeds, with a simulated person:
#
#     bench/hg_vs_bc.sh WORK [SEEDS] [PERSON] [LEAD] [TAKEOVER]
#
# For each training seed S in SEEDS (default "1 2 3"), with person PERSON (`human-sim:seed=`,
# default 1), the CNN (hidden layer of 256, the heading), plain view, and every training's
# labels led by LEAD frames (`--label-lead`, default 0: the commands as recorded), and the
# person taking over below TAKEOVER metres of clearance (`dagger --takeover`, default 0.5):
# 1. BC-15: 15 simulated minutes of the person's demonstrations (no recovery perturbations:
#    a person gives none; layouts from seed 2000, the same for every S), 1500 iterations.
# 2. HG-DAgger from BC-15: two rounds of 10 minutes, the person as the gate, 500 iterations
#    each (layouts from seed 3000); its round chosen on the validation suites (chosen.json).
# 3. BC-M: the person's demonstrations for as many minutes as HG-DAgger's person flew in all
#    (BC-15's 15 and the takeovers of both rounds; the same layouts as BC-15's and more),
#    trained for HG-DAgger's 2500 iterations in all.
# 4. After every choice, once: HG-DAgger's chosen student and BC-M on fresh layouts of every
#    validation suite (the generators with seeds from 8 000 000 000, which no step reads) and
#    on the test maps, 50 trials each; WORK/final-fresh and WORK/final-test.
# Then bench/hg_vs_bc.py WORK SEEDS prints the table. Resumable (finished steps are kept);
# run from the repository root after `cargo build --release`.
set -euo pipefail
work="${1:?a work folder}"
work="${work%/}" # the policy specs hg_vs_bc.py looks up are built from it
seeds="${2:-1 2 3}"
person="${3:-1}"
lead="${4:-0}"
takeover="${5:-0.5}"
bin="${CARGO_TARGET_DIR:-target}/release"
pilot="human-sim:seed=$person"
# shellcheck source=bench/lib.sh
source bench/lib.sh
demos15="$work/data/person$person-15m"
record_person "$demos15" 15
finals=()
for seed in $seeds; do
    bc15="$work/bc15-s$seed"
    hg="$work/hg-s$seed"
    train "$bc15" --model cnn --hidden 256 --seed "$seed" --label-lead "$lead" --data "$demos15"
    dagger "$hg" --model cnn --bc-data "$demos15" --bc-model "$bc15" --gate human \
        --takeover "$takeover" --teacher "$pilot" --rounds 2 --minutes 10 \
        --round-iterations 500 --seed 3000 --label-lead "$lead"
    minutes="$(python3 bench/hg_vs_bc.py minutes "$hg")"
    demos="$work/data/person$person-s$seed-${minutes}m"
    record_person "$demos" "$minutes"
    bc="$work/bc-s$seed"
    train "$bc" --model cnn --hidden 256 --seed "$seed" --label-lead "$lead" --data "$demos" \
        --iterations 2500
    chosen="$(json_field "$hg/chosen.json" model)"
    finals+=(--policy "cnn:$chosen" --policy "cnn:$bc")
done
fresh_suites "$work/fresh" 8000000000
fly "$work/final-fresh" "${finals[@]}" --policy "$pilot" "${suites[@]}"
fly "$work/final-test" "${finals[@]}" --policy "$pilot" --trials 50
# shellcheck disable=SC2086 # the seeds are separate arguments
python3 bench/hg_vs_bc.py table "$work" $seeds
