#!/usr/bin/env bash
# Do ensembles of the pipeline's 3D-CNNs from other training seeds fly better than one? From
# the chosen rounds of both arms of bench/keyframe.sh (WORK/rounds/fences-sS unweighted,
# WORK/keyframe/wW-sS weighted), ensembles (`ensemble.json`, the members' mean probability) of
# seeds 1+2 and 3+4 and of all four, per arm, in WORK/ensembles/; flown, plain view, on the
# third draw of the validation suites (WORK/draw3, which no choice reads), then each set
# beside its members' mean from bench/keyframe.sh's flight of the single students
# (WORK/keyframe/draw3-wW), with the 95 % t interval of the mean over the pair ensembles.
#
#   bench/ensembles.sh WORK [W]     (default 3)
#
# Run from the repository root after `bench/keyframe.sh WORK "1 2 3 4" W`; resumable. About
# 9 minutes on the project's 2-core machine (an ensemble of n flies n networks a decision).
set -euo pipefail
work="${1:?a work folder}"
weight="${2:-3}"
bin="${CARGO_TARGET_DIR:-target}/release"
# shellcheck source=bench/lib.sh
source bench/lib.sh
member() { json_field "$work/$1-s$2/chosen.json" model; }
policies=()
for arm in rounds/fences keyframe/w$weight; do
    tag="${arm##*/}"
    for seeds in 12 34 1234; do
        dir="$work/ensembles/$tag-$seeds"
        mkdir -p "$dir"
        members=()
        for ((i = 0; i < ${#seeds}; i++)); do members+=("$(member "$arm" "${seeds:i:1}")"); done
        python3 -c 'import json, sys; json.dump({"members": sys.argv[2:]}, open(sys.argv[1], "w"))' \
            "$dir/ensemble.json" "${members[@]}"
        policies+=(--policy "3dcnn:$dir")
    done
done
third_draw "$work"
fly "$work/ensembles/draw3" "${policies[@]}" "${suites[@]}"
python3 - "$work" "$weight" <<'PY'
import json, statistics, sys
from pathlib import Path
sys.path.insert(0, "bench")
from seeds import outcomes, print_differences
work, weight = Path(sys.argv[1]), sys.argv[2]
ensembles = outcomes(work / "ensembles" / "draw3")
singles = outcomes(work / "keyframe" / f"draw3-w{weight}")
suites = sorted(next(iter(ensembles.values())))
rates = lambda trials: [statistics.mean(trials[m]) for m in suites]
print("| ensemble | " + " | ".join(suites) + " | mean | members' mean | best member |")
print("|---|" + "---:|" * (len(suites) + 3))
pairs, names, fours = [], [], []
for tag in ("fences", f"w{weight}"):
    arm = "rounds/fences" if tag == "fences" else f"keyframe/w{weight}"
    for seeds in ("12", "34", "1234"):
        e = rates(ensembles[f"3dcnn:{work}/ensembles/{tag}-{seeds}"])
        members = [rates(singles["3dcnn:" + json.loads((work / f"{arm}-s{s}" / "chosen.json")
                                                       .read_text())["model"]]) for s in seeds]
        mean = [statistics.mean(c) for c in zip(*members)]
        d = [statistics.mean(e) - statistics.mean(mean)] + [a - b for a, b in zip(e, mean)]
        (fours if seeds == "1234" else pairs).append(d)
        if seeds != "1234":
            names.append(f"{tag}-{seeds}")
        print(f"| {tag} {'+'.join(seeds)} | " + " | ".join(f"{100 * x:.0f}" for x in e)
              + f" | {100 * statistics.mean(e):.1f} | {100 * statistics.mean(mean):.1f}"
              + f" | {100 * max(statistics.mean(m) for m in members):.1f} |")
title = "minus the members' mean (mean, then " + ", ".join(suites) + ")"
print_differences("pair ensembles " + title, names, pairs)
print_differences("four-seed ensembles " + title, ["fences-1234", f"w{weight}-1234"], fours)
PY
