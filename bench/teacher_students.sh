#!/usr/bin/env bash
# Which teacher makes the better student? A cheap first look before a teacher setting goes
# through the 3D-CNN's pipeline: for each teacher spec, 60 simulated minutes of it (`record
# --policy SPEC --minutes 60 --seed 1000`, the same layouts and perturbations for every
# teacher; `record` prints its label runs, from which the command changes per simulated
# second follow), behaviour cloning of the CNN with the bundle's settings (`train --model cnn
# --hidden 256`, 1500 iterations) for each training seed, and every student flown with the
# mirror view on the six validation suites (WORK/students). Prints each later teacher's
# students against the first's, paired by training seed (bench/seeds.py).
#
#   bench/teacher_students.sh WORK "SPEC..." [SEEDS]   (SEEDS default "1 2 3")
#   e.g. bench/teacher_students.sh /root/so "teacher teacher:engage=18"
#
# Run from the repository root after `cargo build --release`; resumable. About 4 minutes a
# teacher's session, 1.5 a student and 5 for the flight of twelve students on the project's
# 2-core machine.
set -euo pipefail
work="${1:?a work folder}"
read -r -a specs <<<"${2:?teacher specs, the baseline first}"
seeds="${3:-1 2 3}"
bin="${CARGO_TARGET_DIR:-target}/release"
# shellcheck source=bench/lib.sh
source bench/lib.sh
name() { sed -e 's/[:,]/-/g' -e 's/=//g' <<<"$1"; }
students=()
for spec in "${specs[@]}"; do
    data="$work/data-$(name "$spec")"
    # Its report is kept beside it (read below), so a recorded session is not asked again.
    [ -f "$data/manifest.json" ] || record_teacher "$data" 60 "$spec" >"$data.log"
    python3 - "$spec" "$data.log" <<'PY'
import re, sys
text = open(sys.argv[2]).read()
runs = sum(int(n) for n in re.findall(r"(\d+) runs", text))
episodes, reached = map(int, re.search(r"(\d+) episodes \((\d+) reached", text).groups())
minutes = float(re.search(r"([\d.]+) simulated minutes", text).group(1))
print(f"{sys.argv[1]}: {reached} of {episodes} episodes reached the goal, "
      f"{(runs - episodes) / (60 * minutes):.2f} command changes per simulated second")
PY
    for seed in $seeds; do
        run="$work/cnn-$(name "$spec")-s$seed"
        train "$run" --model cnn --hidden 256 --seed "$seed" --data "$data" >/dev/null
        students+=(--policy "cnn:$run@mirror")
    done
done
suites=()
for scene in scenes/validation*.ron; do suites+=(--suite "$scene"); done
fly "$work/students" "${students[@]}" "${suites[@]}" >/dev/null
n=$(wc -w <<<"$seeds")
for ((i = 1; i < ${#specs[@]}; i++)); do
    python3 bench/seeds.py "$work/students" "${specs[i]}" "${specs[0]}" "$seeds" \
        "${students[@]:$((2 * n * i)):$((2 * n))}" "${students[@]:0:$((2 * n))}"
done
