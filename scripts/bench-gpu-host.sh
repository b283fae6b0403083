#!/usr/bin/env bash
# The session's GPU measurements on an NVIDIA host (see docs/BENCHMARKS.md), written into $1:
# the surface step with and without the fate pass at 1M particles, the GPU time per scene step of
# the 117,649-atom dam break (bench-data/r01: frames of `scripts/sequences/make.sh OUT dambreak-r01`
# copied there), and the quality of the repository's two 25 fps sequences on the GPU path.
# Run from the checkout's root after the loader set-up that ../shared/tools/gpu-host-prep.sh prints,
# with the release binary at target/release/metasurf.
set -uo pipefail
out=${1:?output folder}
bin=target/release/metasurf
mkdir -p "$out"
$bin info > "$out/info.txt" 2>&1
$bin bench -q --count-mode fixed,area --particles 1048576 --atoms 100000 --steps 20 \
  -o "$out/bench.md" --save-json "$out/bench.json" 2> "$out/bench.log"
if ls bench-data/r01/*.bgeo > /dev/null 2>&1; then
  $bin simulate -q --gpu --timing --input bench-data/r01/*.bgeo --fps 25 --particles 131072 \
    --frame-interval 0.04 --json -o "$out/r01.json" 2> "$out/r01.log"
fi
$bin simulate -q --gpu --timing --input data/splishsplash-dambreak-r0.02-25fps/bgeo/*.bgeo --fps 25 \
  --particles 32768 --frame-interval 0.1 --json -o "$out/r02.json" 2> "$out/r02.log"
$bin simulate -q --gpu --timing --input data/splishsplash-drop-r0.025/bgeo/*.bgeo --fps 25 \
  --particles 16384 --frame-interval 0.1 --json -o "$out/drop.json" 2> "$out/drop.log"
ls -la "$out"
