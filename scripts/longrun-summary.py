#!/usr/bin/env python3
"""Summarise the long runs of scripts/longrun-gpu-host.sh: one Markdown row per scene.

Usage: longrun-summary.py DIR   (reads DIR/longrun-*.json and DIR/stages.txt)
"""
import glob
import json
import math
import os
import sys


def finite(value):
    """True when every number inside value is finite (null counts as not finite)."""
    if value is None:
        return False
    if isinstance(value, bool) or isinstance(value, str):
        return True
    if isinstance(value, (int, float)):
        return math.isfinite(value)
    if isinstance(value, list):
        return all(finite(v) for v in value)
    if isinstance(value, dict):
        return all(finite(v) for k, v in value.items() if not k.startswith("hash_"))
    return True


def main(folder):
    walls = {}
    stages = os.path.join(folder, "stages.txt")
    if os.path.exists(stages):
        for line in open(stages):
            kind, scene, rc, wall = line.split()
            walls[(kind, scene)] = (rc, wall)
    print("| scene | steps | simulated s | wall | count min–max | non-finite frames "
          "| off-surface max | holes max | adherence RMS max [h_a] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for path in sorted(glob.glob(os.path.join(folder, "longrun-*.json"))):
        scene = os.path.basename(path)[len("longrun-"):-len(".json")]
        # The t = 0 frame is the initial placement, before any step.
        frames = [f for f in json.load(open(path))["frames"] if f["t"] > 0]
        counts = [f["count"] for f in frames]
        bad = sum(1 for f in frames if not finite(f))
        rc, wall = walls.get(("longrun", scene), ("?", "?"))
        print(f"| {scene} | {frames[-1]['step']} | {frames[-1]['t']:.0f} | {wall} (rc {rc}) "
              f"| {min(counts)}–{max(counts)} | {bad} of {len(frames)} "
              f"| {max(f['off_surface'] for f in frames)} "
              f"| {100 * max(f['hole_fraction'] for f in frames):.3f} % "
              f"| {max(f['adherence_rms'] for f in frames):.4f} |")


if __name__ == "__main__":
    main(sys.argv[1])
