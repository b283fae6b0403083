#!/usr/bin/env bash
# The long run of issue 11: every built-in scene for $2 steps (default 10^5) on the GPU path, all
# scenes at once, metrics every 10 simulated seconds (1,000 steps of 0.01 s), written into
# $1/longrun-SCENE.json; a 1,000-step probe of each scene first gives the rate. Each run is limited
# to $3 seconds of wall time (default 400). Summarise with scripts/longrun-summary.py.
# Run from the checkout's root after the loader set-up that ../shared/tools/gpu-host-prep.sh prints.
set -uo pipefail
out=${1:?output folder}
steps=${2:-100000}
limit=${3:-400}
bin=target/release/metasurf
mkdir -p "$out"
scenes=$($bin scenes | awk '/^[a-z]/ {print $1}')
for s in $scenes; do
  t0=$SECONDS
  $bin simulate -q --gpu --scene "$s" --steps 1000 --frame-interval 10 --json \
    -o "$out/probe-$s.json" 2> "$out/probe-$s.log"
  echo "probe $s rc=$? wall_s=$((SECONDS - t0))" >> "$out/stages.txt"
done
for s in $scenes; do
  (
    t0=$SECONDS
    timeout "$limit" $bin simulate -q --gpu --scene "$s" --steps "$steps" --frame-interval 10 --json \
      -o "$out/longrun-$s.json" 2> "$out/longrun-$s.log"
    echo "longrun $s rc=$? wall_s=$((SECONDS - t0))" >> "$out/stages.txt"
  ) &
done
wait
