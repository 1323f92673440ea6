#!/usr/bin/env bash
# A play session at real time under Xvfb with a student flying, recorded from the start (R):
# play's pace line on leaving (wall and simulated seconds, late updates, the camera's frames
# shown, shown late, unshown and lost to lag), then the frames the session recorded against
# those it expected (its manifest).
#
#   bench/play_pace.sh STUDENT SECONDS OUT
#
# Needs Xvfb, xdotool and `cargo build --release --features play`; OUT must not exist. Run
# from the repository root; BENCHMARKS.md ("Play at real time") has its results.
set -euo pipefail
if [[ $# -ne 3 ]]; then
    sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'
    exit 2
fi
student=$1
seconds=$2
out=$3
play=${CARGO_TARGET_DIR:-target}/release/play
export DISPLAY=:77 XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp}
Xvfb "$DISPLAY" -screen 0 1280x800x24 -nolisten tcp -noreset 2>/dev/null &
xvfb=$!
trap 'kill $xvfb 2>/dev/null || true' EXIT
until xdotool getmouselocation >/dev/null 2>&1; do sleep 0.2; done
"$play" --student "$student" --out "$out" --quit-after "$seconds" >"$out.pace" 2>"$out.log" &
pid=$!
until xdotool search --name "kestrel play" >/dev/null 2>&1; do sleep 0.5; done
sleep 3
xdotool search --name "kestrel play" windowfocus --sync keydown r sleep 0.25 keyup r
wait "$pid"
grep pace "$out.pace"
python3 - "$out/manifest.json" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
print("recorded frames:", m["frames_written"], "of", m["frames_expected"], "expected")
PY
