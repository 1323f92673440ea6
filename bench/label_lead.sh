#!/usr/bin/env bash
# A person's reaction delay taken out of the labels (issue 27): `train --label-lead N` on two
# simulated hours of a person, the lead chosen on the validation suites, then compared with
# the labels as recorded over several training seeds and flown once on fresh layouts and the
# test maps:
#
#     bench/label_lead.sh WORK [LEADS] [SEEDS] [PERSON]
#
# 1. Two simulated hours of the person (`human-sim:seed=PERSON`, default 1; no recovery
#    perturbations, layouts from seed 2000, as bench/hg_vs_bc.sh and BENCHMARKS.md's two hours).
# 2. The sweep: kestrel's 3D-CNN (the heading, a hidden layer of 256, the `cpu` preset's 1500
#    iterations) trained with every lead in LEADS (default "0 2 3 4 5", frames at 15 Hz) and
#    the first of SEEDS, each flown with the mirror view on the validation suites; the lead of
#    the best mean success is chosen (ties: the smaller lead).
# 3. The chosen lead and lead 0 trained with the other SEEDS (default "1 2 3").
# 4. After every choice, once: those students and the person (the expert flies in every
#    `trials` run) on fresh layouts of every validation suite (generator seeds from
#    9 000 000 000, which no step reads) and on the test maps, 50 trials each;
#    WORK/final-fresh and WORK/final-test.
# Then bench/label_lead.py table WORK prints the tables. Resumable (finished steps are kept);
# run from the repository root after `cargo build --release`.
set -euo pipefail
work="${1:?a work folder}"
work="${work%/}" # the policy specs label_lead.py looks up are built from it
leads="${2:-0 2 3 4 5}"
seeds="${3:-1 2 3}"
person="${4:-1}"
bin="${CARGO_TARGET_DIR:-target}/release"
pilot="human-sim:seed=$person"
# shellcheck source=bench/lib.sh
source bench/lib.sh
demos="$work/data/person$person-120m"
record_person "$demos" 120
validation=()
for scene in scenes/validation*.ron; do validation+=(--suite "$scene"); done
# Trains the student of lead $1 and seed $2 and flies it on the validation suites.
student() {
    local run="$work/lead$1-s$2"
    train "$run" --model 3dcnn --hidden 256 --seed "$2" --label-lead "$1" --data "$demos"
    fly "$run/validation" --policy "3dcnn:$run@mirror" "${validation[@]}"
}
read -r first others <<<"$seeds"
for lead in $leads; do student "$lead" "$first"; done
# shellcheck disable=SC2086 # the leads are separate arguments
chosen="$(python3 bench/label_lead.py choose "$work" "$first" $leads)"
echo "lead chosen on the validation suites: $chosen frames"
finals=()
for seed in $seeds; do
    for lead in $(printf '%s\n' 0 "$chosen" | sort -nu); do
        student "$lead" "$seed"
        finals+=(--policy "3dcnn:$work/lead$lead-s$seed@mirror")
    done
done
fresh_suites "$work/fresh" 9000000000
fly "$work/final-fresh" "${finals[@]}" --policy "$pilot" "${suites[@]}"
fly "$work/final-test" "${finals[@]}" --policy "$pilot" --trials 50
python3 bench/label_lead.py table "$work"
