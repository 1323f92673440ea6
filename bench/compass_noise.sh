#!/usr/bin/env bash
# Success of a learned policy on the validation suite against the compass's bias and noise
# (the scene's `compass: (bias_deg, noise_deg)`): a copy of scenes/validation.ron per
# setting, flown with `trials --suite`. Prints one Markdown row per setting.
#
#     bench/compass_noise.sh [POLICY] [LAYOUTS]
#
# Defaults: the bundled 3D-CNN as trials flies it, 100 layouts. Run from the repository root
# after `cargo build --release`.
set -euo pipefail
policy="${1:-3dcnn:assets/models/3dcnn@mirror}"
layouts="${2:-100}"
bin="${CARGO_TARGET_DIR:-target}/release/trials"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
echo "| bias ° | noise ° | success on $layouts validation layouts | mean farthest m |"
echo "|---:|---:|---:|---:|"
for bias in 0 5 10; do
    for noise in 0 2 5; do
        scene="$work/validation-b${bias}-n${noise}.ron"
        sed "s/^    name: \"validation\",/    name: \"validation\",\n    compass: (bias_deg: ${bias}.0, noise_deg: ${noise}.0),/" \
            scenes/validation.ron > "$scene"
        out="$work/run-b${bias}-n${noise}"
        "$bin" --headless --policy "$policy" --suite "$scene:$layouts" --out "$out" > /dev/null
        # The policy's row of the suite table: "| 3dcnn | 99% (99/100) [95–100] |".
        label="${policy%%:*}"
        success="$(grep -m1 "^| $label |" <(sed -n '/^Success on suites/,$p' "$out/summary.md") | cut -d'|' -f3 | xargs)"
        farthest="$(grep "^| $label |" <(sed -n '/^Mean farthest point along x on the suites/,$p' "$out/summary.md") | head -1 | cut -d'|' -f3 | xargs)"
        echo "| $bias | $noise | $success | $farthest |"
    done
done
