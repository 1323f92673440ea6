#!/usr/bin/env bash
# Do the pipeline's own last two rounds make an ensemble, as other training seeds do? For
# each seed of bench/fence_rounds.sh (WORK/rounds/fences-sS), the ensemble of its rounds 3
# and 4 (the two fence rounds, which the pipeline trains anyway: no training time added),
# and for the pairs 1+2 and 3+4 the ensemble of both seeds' rounds 3 and 4 (four members);
# in WORK/snapshots/, flown, plain view, on the third draw of the validation suites
# (WORK/draw3, which no choice reads). Then each beside, paired: a seed's chosen round (from
# bench/keyframe.sh's flight of the single students, WORK/keyframe/draw3-w3) and a pair's
# two-member ensemble of chosen rounds (bench/ensembles.sh's flight, WORK/ensembles/draw3).
#
#   bench/snapshot_ensembles.sh WORK
#
# Run from the repository root after bench/ensembles.sh WORK; resumable. About 12 minutes
# on the project's 2-core machine.
set -euo pipefail
work="${1:?a work folder}"
bin="${CARGO_TARGET_DIR:-target}/release"
# shellcheck source=bench/lib.sh
source bench/lib.sh
policies=()
ensemble() {
    local dir="$work/snapshots/$1"
    shift
    mkdir -p "$dir"
    python3 -c 'import json, sys; json.dump({"members": sys.argv[2:]}, open(sys.argv[1], "w"))' \
        "$dir/ensemble.json" "$@"
    policies+=(--policy "3dcnn:$dir")
}
rounds() { for s in "$@"; do echo "$work/rounds/fences-s$s/round-3/model" "$work/rounds/fences-s$s/round-4/model"; done; }
for s in 1 2 3 4; do
    # shellcheck disable=SC2046 # one member per word
    ensemble "s$s-r34" $(rounds "$s")
done
# shellcheck disable=SC2046
ensemble s12-r34 $(rounds 1 2)
# shellcheck disable=SC2046
ensemble s34-r34 $(rounds 3 4)
third_draw "$work"
fly "$work/snapshots/draw3" "${policies[@]}" "${suites[@]}"
python3 - "$work" <<'PY'
import json, statistics, sys
from pathlib import Path
sys.path.insert(0, "bench")
from seeds import outcomes, print_differences
work = Path(sys.argv[1])
snap = outcomes(work / "snapshots" / "draw3")
pairs = outcomes(work / "ensembles" / "draw3")
singles = outcomes(work / "keyframe" / "draw3-w3")
suites = sorted(snap["expert"])
rates = lambda trials: [statistics.mean(trials[m]) for m in suites]
chosen = lambda s: "3dcnn:" + json.loads(
    (work / f"rounds/fences-s{s}/chosen.json").read_text())["model"]
print("| students | " + " | ".join(suites) + " | mean |")
print("|---|" + "---:|" * (len(suites) + 1))
def row(name, r):
    print(f"| {name} | " + " | ".join(f"{100 * x:.0f}" for x in r)
          + f" | {100 * statistics.mean(r):.1f} |")
    return r
diff = lambda a, b: [statistics.mean(a) - statistics.mean(b)] + [x - y for x, y in zip(a, b)]
one, two = [], []
for s in "1234":
    a = row(f"seed {s}, rounds 3+4", rates(snap[f"3dcnn:{work}/snapshots/s{s}-r34"]))
    one.append(diff(a, row(f"seed {s}, chosen round", rates(singles[chosen(s)]))))
for p in ("12", "34"):
    a = row(f"seeds {'+'.join(p)}, rounds 3+4", rates(snap[f"3dcnn:{work}/snapshots/s{p}-r34"]))
    b = row(f"seeds {'+'.join(p)}, chosen rounds", rates(pairs[f"3dcnn:{work}/ensembles/fences-{p}"]))
    two.append(diff(a, b))
row("expert", rates(snap["expert"]))
cols = "(mean, then " + ", ".join(suites) + ")"
print_differences("rounds 3+4 minus the chosen round " + cols, list("1234"), one)
print_differences("four members minus the pair of chosen rounds " + cols, ["1+2", "3+4"], two)
PY
