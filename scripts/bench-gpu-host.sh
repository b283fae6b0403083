#!/usr/bin/env bash
# The session's GPU measurements on an NVIDIA host (see docs/BENCHMARKS.md), written into $1 and
# bundled as $1/results.tar.gz (the device tool brings back at most 8 files):
# the surface step with and without the fate pass at 1M particles; the GPU time per scene step and
# the quality of the 117,649-atom dam break (bench-data/r01: frames of
# `scripts/sequences/make.sh OUT dambreak-r01` copied there); the quality of the repository's two
# 25 fps sequences on the GPU path; and `compare` at 1080p (points against marching cubes at 128³)
# at three times of each sequence.
# Run from the checkout's root after the loader set-up that ../shared/tools/gpu-host-prep.sh prints,
# with the release binary at target/release/metasurf (or $BIN).
set -uo pipefail
out=${1:?output folder}
bin=${BIN:-target/release/metasurf}
# The results are gathered outside $1 and bundled into it, so that what comes back is few files.
res=${RES:-/tmp/metasurf-bench}/results
mkdir -p "$res" "$out"
# Each stage runs under its own limit (seconds) and logs its wall time, so that one slow stage
# still leaves the others' results; the bundle is written after every stage.
stage() {
  local name=$1 limit=$2
  shift 2
  local t0=$SECONDS
  timeout "$limit" "$@"
  echo "$name rc=$? wall_s=$((SECONDS - t0))" >> "$res/stages.txt"
  tar -czf "$out/results.tar.gz" -C "$res/.." results
}
r02=data/splishsplash-dambreak-r0.02-25fps/bgeo/*.bgeo
drop=data/splishsplash-drop-r0.025/bgeo/*.bgeo
# $2 picks the parts: "a" (bench and the 117k-atom sequence), "b" (the repository's sequences:
# quality and compare), "f" (the renderers' bench at 1080p), "r" (the render frame loop), "s" (the
# GPU fluid's bench at 262k, 1M and 4M atoms), "l" (live frames of dam-break-1m with 1M surface
# particles at 1080p), "i" (pictures of the scenes at scale, at full size, and the frames of a
# short film of dam-break-large as $1/frames.tar), "q" (the surface's quality on the scenes at scale,
# live at full size), "v" (the viewer's frame loop headless at 1080p, with and without its
# panels, beside bench --live), "w" (the counterparts with tracking substeps: the 25 fps
# sequences and the two dam breaks at scale with --tracking-substeps), "t" (dam-break-1m with
# the former atom_travel 0.5, live bench and quality, beside parts "l" and "q" at the scene's 1.0);
# all when absent. Each fits one 10-minute device call.
part=${2:-abfrsliqvwt}
$bin info > "$res/info.txt" 2>&1
if [[ $part == *a* ]]; then
stage bench 240 $bin bench -q --count-mode fixed,area --particles 1048576 --atoms 100000 --steps 20 \
  -o "$res/bench.md" --save-json "$res/bench.json" 2> "$res/bench.log"
if ls bench-data/r01/*.bgeo > /dev/null 2>&1; then
  stage r01 200 $bin simulate -q --gpu --timing --input bench-data/r01/*.bgeo --fps 25 --particles 131072 \
    --frame-interval 0.04 --json -o "$res/r01.json" 2> "$res/r01.log"
  for t in 0.1 0.2 0.3; do
    stage "compare-r01-$t" 45 $bin compare -q --input bench-data/r01/*.bgeo --fps 25 --particles 131072 \
      --size 1920x1080 --warmup $t --mc-res 128 --json -o "$res/compare-r01-$t.png" \
      > "$res/compare-r01-$t.json" 2>> "$res/compare.log"
  done
fi
fi
if [[ $part == *b* ]]; then
# shellcheck disable=SC2086
stage r02 60 $bin simulate -q --gpu --timing --input $r02 --fps 25 --particles 32768 --frame-interval 0.04 \
  --json -o "$res/r02.json" 2> "$res/r02.log"
# shellcheck disable=SC2086
stage drop 60 $bin simulate -q --gpu --timing --input $drop --fps 25 --particles 16384 --frame-interval 0.04 \
  --json -o "$res/drop.json" 2> "$res/drop.log"
for t in 0.3 0.6 1.0; do
  # shellcheck disable=SC2086
  stage "compare-r02-$t" 40 $bin compare -q --input $r02 --fps 25 --particles 32768 --size 1920x1080 \
    --warmup $t --mc-res 128 --json -o "$res/compare-r02-$t.png" > "$res/compare-r02-$t.json" 2>> "$res/compare.log"
  # shellcheck disable=SC2086
  stage "compare-drop-$t" 40 $bin compare -q --input $drop --fps 25 --particles 16384 --size 1920x1080 \
    --warmup $t --mc-res 128 --json -o "$res/compare-drop-$t.png" > "$res/compare-drop-$t.json" 2>> "$res/compare.log"
done
fi
if [[ $part == *f* ]]; then
# The renderers at 1080p over 1M particles: the tiled points with field normals (field_shade) and
# with splat normals side by side, the other back ends, marching cubes at 128³ and the ray tracer.
stage render-bench 150 $bin bench -q --render --particles 1048576 --atoms 100000 --mc-res 128 \
  -o "$res/render-bench.md" --save-json "$res/render-bench.json" 2> "$res/render-bench.log"
fi
if [[ $part == *s* ]]; then
stage fluid-bench 150 $bin bench -q --fluid --atoms 262144,1048576,4194304 --steps 30 \
  -o "$res/fluid-bench.md" --save-json "$res/fluid-bench.json" 2> "$res/fluid-bench.log"
fi
if [[ $part == *l* ]]; then
stage live-bench 200 $bin bench -q --live --scene dam-break-1m --particles 1048576 --steps 30 \
  -o "$res/live-bench.md" --save-json "$res/live-bench.json" 2> "$res/live-bench.log"
fi
if [[ $part == *r* ]]; then
# The frame loop of `render --input`: 25 frames of the 32k-particle 25 fps dam break to 1080p
# PNGs, written on the loop's thread (--png-workers 0) and on worker threads (the default).
for w in 0 default; do
  flag=()
  [[ $w == default ]] || flag=(--png-workers "$w")
  # shellcheck disable=SC2086
  stage "render-r02-png-$w" 60 $bin render --input $r02 --fps 25 --particles 32768 --size 1920x1080 \
    --warmup 0.04 --frames 25 --frame-interval 0.04 "${flag[@]}" -o "/tmp/render-$w-%04d.png" \
    2> "$res/render-r02-png-$w.log"
done
# pysplashsurf (splashsurf 0.14's CLI through its Python wheel, unpacked into bench-data/pyss-lib)
# meshing the same 25 files on the same machine, one after another, all cores per file; it writes
# meshes (VTK), not pictures.
if [[ -d bench-data/pyss-lib ]] && command -v python3 > /dev/null; then
  mkdir -p /tmp/pyss-out
  first=$(ls data/splishsplash-dambreak-r0.02-25fps/bgeo/ | sed 's/[^0-9]//g' | sort -n | head -1)
  stage pysplashsurf-r02 120 env PYTHONPATH=bench-data/pyss-lib python3 -c "
import sys, time, pysplashsurf
t = time.time()
pysplashsurf.run_splashsurf(['pysplashsurf', 'reconstruct',
    'data/splishsplash-dambreak-r0.02-25fps/bgeo/ParticleData_Fluid_{}.bgeo',
    '-r', '0.02', '-l', '2.0', '-c', '0.5', '-t', '0.6', '--output-dir', '/tmp/pyss-out',
    '-s', '$first', '-e', str($first + 24)])
print(f'pysplashsurf: 25 files in {time.time() - t:.3f} s wall', file=sys.stderr)
" > "$res/pysplashsurf-r02.log" 2>&1
fi
fi
if [[ $part == *i* ]]; then
for spec in "dam-break-large 1.2" "drop-pool 0.45" "double-dam-break 0.6" "dam-break-1m 1.2"; do
  read -r name at <<< "$spec"
  stage "image-$name" 40 $bin render --scene "$name" --size 1280x720 --warmup "$at" \
    -o "$res/image-$name.png" 2> "$res/image-$name.log"
done
mkdir -p /tmp/metasurf-frames
stage frames-dam-break-large 100 $bin render --scene dam-break-large --size 800x450 --warmup 0 \
  --frames 75 --frame-interval 0.04 -o /tmp/metasurf-frames/f_%04d.png 2> "$res/frames.log"
tar -cf "$out/frames.tar" -C /tmp/metasurf-frames .
fi
if [[ $part == *q* ]]; then
for spec in "dam-break-large 1.2" "drop-pool 0.9" "double-dam-break 1.2" "dam-break-1m 0.6"; do
  read -r name secs <<< "$spec"
  stage "quality-$name" 150 $bin simulate -q --gpu --timing --scene "$name" --seconds "$secs" \
    --frame-interval 0.1 --json -o "$res/quality-$name.json" 2> "$res/quality-$name.log"
done
fi
if [[ $part == *v* ]]; then
for name in glass dam-break-large; do
  for panels in "" "--no-panels"; do
    stage "view-$name$panels" 120 $bin view --headless --scene "$name" --size 1920x1080 --frames 120 \
      --steps-per-frame 1 $panels >> "$res/view.txt" 2>> "$res/view.log"
  done
done
stage live-bench-large 120 $bin bench -q --live --scene dam-break-large --steps 30 \
  -o "$res/live-bench-large.md" 2> "$res/live-bench-large.log"
fi
if [[ $part == *w* ]]; then
# shellcheck disable=SC2086
stage r02-tracking 60 $bin simulate -q --gpu --timing --input $r02 --fps 25 --particles 32768 \
  --frame-interval 0.04 --tracking-substeps --json -o "$res/r02-tracking.json" 2> "$res/r02-tracking.log"
# shellcheck disable=SC2086
stage drop-tracking 60 $bin simulate -q --gpu --timing --input $drop --fps 25 --particles 16384 \
  --frame-interval 0.04 --tracking-substeps --json -o "$res/drop-tracking.json" 2> "$res/drop-tracking.log"
# shellcheck disable=SC2086
stage render-r02-tracking 60 $bin render --input $r02 --fps 25 --particles 32768 --size 1920x1080 \
  --warmup 0.04 --frames 25 --frame-interval 0.04 --tracking-substeps -o "/tmp/render-tracking-%04d.png" \
  2> "$res/render-r02-tracking.log"
for spec in "dam-break-large 1.2" "dam-break-1m 0.6"; do
  read -r name secs <<< "$spec"
  stage "quality-$name-tracking" 150 $bin simulate -q --gpu --timing --scene "$name" --seconds "$secs" \
    --frame-interval 0.1 --tracking-substeps --json -o "$res/quality-$name-tracking.json" \
    2> "$res/quality-$name-tracking.log"
done
fi
if [[ $part == *t* ]]; then
sed 's/^atom_travel = .*/atom_travel = 0.5/' crates/metasurf-core/scenes/dam-break-1m.toml \
  > /tmp/dam-break-1m-travel05.toml
stage live-bench-travel05 200 $bin bench -q --live --scene /tmp/dam-break-1m-travel05.toml \
  --particles 1048576 --steps 30 -o "$res/live-bench-travel05.md" 2> "$res/live-bench-travel05.log"
stage quality-dam-break-1m-travel05 150 $bin simulate -q --gpu --timing \
  --scene /tmp/dam-break-1m-travel05.toml --seconds 0.6 --frame-interval 0.1 --json \
  -o "$res/quality-dam-break-1m-travel05.json" 2> "$res/quality-dam-break-1m-travel05.log"
fi
ls -la "$res"
