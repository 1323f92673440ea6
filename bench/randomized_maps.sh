#!/usr/bin/env bash
# Flies policies on copies of the test maps with the randomization example of
# scenes/README.md (light, shades, textures, per-frame brightness and sensor noise, drawn per
# trial), to compare with the un-randomized maps. Extra arguments go to `trials`.
# Usage: bench/randomized_maps.sh OUT_DIR [trials flags...]   (release build first)
set -euo pipefail
out="$1"
shift
trials="${CARGO_TARGET_DIR:-target}/release/trials"
maps="$out/maps"
mkdir -p "$maps"
block='    randomization: (sun_azimuth_deg: 45.0, sun_elevation_deg: 15.0, sun_intensity: 0.2, ambient: 0.1, shade: 0.1, texture: 0.3, brightness: 0.05, noise: 2.0),'
args=()
for i in 1 2 3 4; do
    # The copy keeps the map's name, so its column reads like the original's.
    awk -v block="$block" '/^    obstacles: \[/ { print block } { print }' \
        "scenes/test_$i.ron" >"$maps/test_$i.ron"
    grep -q randomization "$maps/test_$i.ron"
    args+=("$maps/test_$i.ron")
done
"$trials" --headless --map "${args[@]}" --out "$out/report" "$@"
