#!/usr/bin/env bash
# Training and inference speed of kestrel's 3D-CNNs beside PyTorch's, interleaved so that both
# see the same machine load: ROUNDS rounds of `bench learn` then `bench/pytorch_3dcnn.py`,
# each round's output kept in OUT/. Compare rows of one round (a ratio), then the medians.
#
#   bench/speed_vs_pytorch.sh OUT [ROUNDS] [PYTHON]
#
# PYTHON is an interpreter with torch 2.5.1 (default: python3); `bench learn` must be built
# (`cargo build --release`).
set -euo pipefail
if [[ $# -lt 1 || $1 == -h || $1 == --help ]]; then
    sed -n '2,9p' "$0" | sed 's/^# \{0,1\}//'
    exit 0
fi
out=$1
rounds=${2:-3}
python=${3:-python3}
bench=${CARGO_TARGET_DIR:-target}/release/bench
mkdir -p "$out"
for round in $(seq 1 "$rounds"); do
    "$bench" learn --kernels kestrel > "$out/kestrel-$round.txt"
    "$python" bench/pytorch_3dcnn.py 2> /dev/null > "$out/pytorch-$round.txt"
    echo "round $round done"
done
