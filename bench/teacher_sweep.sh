#!/usr/bin/env bash
# Sweeps the teacher's sensing range, memory window and turn hysteresis one at a time around
# the defaults, on generator seeds of scenes/train.ron (never the test maps), with recording's
# default recovery perturbations. Prints success and how long turns are held, per setting.
# Usage: bench/teacher_sweep.sh [MINUTES] [SEED]   (release build of `record` first)
set -euo pipefail
minutes="${1:-15}"
seed="${2:-7000}"
record="${CARGO_TARGET_DIR:-target}/release/record"
out="$(mktemp -d)"
settings=(
    "" "range=2" "range=3" "range=6"
    "memory=0" "memory=0.5" "memory=3"
    "engage=2" "engage=4" "engage=14" "engage=20"
)
for s in "${settings[@]}"; do
    dir="$out/${s:-default}"
    report="$("$record" --headless --policy "teacher:$s" --minutes "$minutes" --seed "$seed" --out "$dir")"
    ok="$(grep -o '([0-9]* reached the goal, [0-9.]*%)' <<<"$report" | grep -o '[0-9.]*%')"
    turns="$(grep -E '^  (left|right) ' <<<"$report" | grep runs | awk '{printf " %s mean %s, %s one-frame;", $1, $5, $7}')"
    printf '%-12s success %7s |%s\n' "${s:-default}" "$ok" "$turns"
done
rm -rf "$out"
