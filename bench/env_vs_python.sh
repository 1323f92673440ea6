#!/usr/bin/env bash
# Steps per second of kestrel's step loop from Rust (`bench env`) and from Python
# (`bench/python_env.py`: DroneEnv, and DroneVectorEnv of 2), interleaved so that both see the
# same machine load: ROUNDS rounds of each, printed side by side. Compare as ratios per round.
#
#   bench/env_vs_python.sh [ROUNDS] [PYTHON] [STEPS]
#
# PYTHON has the package installed (`pip install ./python`); `bench` must be built
# (`cargo build --release`). Run from the repository root.
set -euo pipefail
if [[ ${1:-} == -h || ${1:-} == --help ]]; then
    sed -n '2,9p' "$0" | sed 's/^# \{0,1\}//'
    exit 0
fi
rounds=${1:-3}
python=${2:-python3}
steps=${3:-3000}
bench=${CARGO_TARGET_DIR:-target}/release/bench
for round in $(seq 1 "$rounds"); do
    echo "round $round"
    "$bench" env --steps "$steps"
    "$python" bench/python_env.py --steps "$steps"
done
