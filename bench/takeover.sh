#!/usr/bin/env bash
# Human-gated DAgger's takeover clearance, chosen on the validation suites (issue 27): for
# each training seed S in SEEDS (default "1 2 3") and takeover T in TAKEOVERS (default "0.5
# 0.75", metres of body clearance; `dagger --takeover`), bench/hg_vs_bc.sh's HG-DAgger run
# from its BC-15 (the person `human-sim:seed=PERSON`'s 15 minutes, the CNN, labels led by
# LEAD frames), everything but T equal. Prints each run's chosen round, its mean success over
# the six validation suites (plain view, as `dagger` flies them) and the person's minutes up
# to it; nothing else is flown.
#
#   bench/takeover.sh WORK [SEEDS] [TAKEOVERS] [PERSON] [LEAD]     (PERSON 1, LEAD 3)
#
# Run from the repository root after `cargo build --release`; resumable.
set -euo pipefail
work="${1:?a work folder}"
seeds="${2:-1 2 3}"
takeovers="${3:-0.5 0.75}"
person="${4:-1}"
lead="${5:-3}"
bin="${CARGO_TARGET_DIR:-target}/release"
pilot="human-sim:seed=$person"
# shellcheck source=bench/lib.sh
source bench/lib.sh
demos15="$work/data/person$person-15m"
record_person "$demos15" 15
for seed in $seeds; do
    bc15="$work/bc15-s$seed"
    train "$bc15" --model cnn --hidden 256 --seed "$seed" --label-lead "$lead" --data "$demos15"
    for takeover in $takeovers; do
        hg="$work/hg-t$takeover-s$seed"
        dagger "$hg" --model cnn --bc-data "$demos15" --bc-model "$bc15" --gate human \
            --takeover "$takeover" --teacher "$pilot" --rounds 2 --minutes 10 \
            --round-iterations 500 --seed 3000 --label-lead "$lead"
        python3 - "$hg" "$seed" "$takeover" <<'PY'
import json, sys
from pathlib import Path
sys.path.insert(0, "bench")
from hg_vs_bc import minutes
hg = Path(sys.argv[1])
chosen = json.loads((hg / "chosen.json").read_text())
print(f"seed {sys.argv[2]} takeover {sys.argv[3]} m: round {chosen['round']}, "
      f"{100 * chosen['validation_success']:.1f} % mean validation success, "
      f"{minutes(hg, chosen['round'])} person minutes")
PY
    done
done
