#!/usr/bin/env bash
# Simulate the SPH test sequences with SPlisHSPlasH (pysplishsplash from PyPI).
#
#   bash scripts/sequences/make.sh OUT_ROOT [SCENE ...]
#
# SCENE is one of: drop dambreak-r02 dambreak-r01 emitter double-dambreak pillar (default: the first three, in that order).
# Each scene runs into OUT_ROOT/<scene>/; frames land in OUT_ROOT/<scene>/partio/ParticleData_Fluid_<k>.bgeo
# (k = 1 is t = 0). Environment: VENV (default /work/splash-venv), THREADS (OpenMP threads, default 1),
# STOP (simulated seconds, instead of each scene's own: STOP=0.33 gives its first 9 frames).
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
VENV="${VENV:-/work/splash-venv}"
THREADS="${THREADS:-1}"
VERSION="2.19.0"

if [ $# -lt 1 ]; then
  echo "usage: $0 OUT_ROOT [drop|dambreak-r02|dambreak-r01|emitter|double-dambreak|pillar ...]" >&2
  exit 2
fi
mkdir -p "$1"
OUT_ROOT="$(cd "$1" && pwd)"
shift
SCENES=("$@")
[ ${#SCENES[@]} -eq 0 ] && SCENES=(drop dambreak-r02 dambreak-r01)

# Simulated seconds per scene (frames at 25 fps: 1.2 s -> 31 files, 2 s -> 51 files).
stop_at() {
  case "$1" in
    drop | emitter | pillar) echo 1.2 ;;
    dambreak-r02 | dambreak-r01) echo 2.0 ;;
    double-dambreak) echo 1.6 ;;
    *) echo "unknown scene: $1" >&2; exit 2 ;;
  esac
}

if [ ! -x "$VENV/bin/splash" ]; then
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install --quiet "pysplishsplash==$VERSION"
fi

# The package installs its data folder next to the scripts (…/bin/data/models).
UNITBOX="$(find "$VENV" -path '*data/models/UnitBox.obj' -print -quit)"
if [ -z "$UNITBOX" ]; then
  echo "UnitBox.obj not found under $VENV" >&2
  exit 1
fi
MODELS="$(dirname "$UNITBOX")"

# SPlisHSPlasH looks for the emitters' boundary model (resources/emitter_boundary/EmitterBox.obj)
# beside the running executable, which is the interpreter the venv links to, not the venv's bin:
# link the package's resources there (the `emitter` scene needs them).
PYBIN="$(dirname "$(readlink -f "$VENV/bin/python")")"
if [ ! -e "$PYBIN/resources" ] && [ -d "$VENV/bin/resources" ]; then
  ln -s "$VENV/bin/resources" "$PYBIN/resources" || echo "could not link $PYBIN/resources" >&2
fi

# Preloading libGLdispatch avoids a crash when splash imports its GL bindings without a display.
PRELOAD=/usr/lib/x86_64-linux-gnu/libGLdispatch.so.0
[ -e "$PRELOAD" ] || PRELOAD=""

for scene in "${SCENES[@]}"; do
  T="${STOP:-$(stop_at "$scene")}"
  OUT="$OUT_ROOT/$scene"
  mkdir -p "$OUT"
  # Scene paths must be absolute; SPlisHSPlasH keeps its sampling/volume-map cache beside the scene file.
  sed "s#@MODELS@#$MODELS#g" "$HERE/$scene.json" > "$OUT/scene.json"
  echo "== $scene: $T s into $OUT ($THREADS thread(s))"
  start=$(date +%s)
  OMP_NUM_THREADS="$THREADS" LD_PRELOAD="$PRELOAD" nice -n 19 \
    "$VENV/bin/splash" --no-gui --no-initial-pause --stopAt "$T" \
    --output-dir "$OUT" "$OUT/scene.json" > "$OUT/splash.log" 2>&1
  end=$(date +%s)
  frames=$(ls "$OUT/partio" | wc -l)
  echo "$scene: $frames frames, $((end - start)) s wall, OMP_NUM_THREADS=$THREADS" | tee "$OUT/time.txt"
done
