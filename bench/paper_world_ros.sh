#!/usr/bin/env bash
# Table I's hybrid rows through the whole ROS graph on held-out builds, at full length, seed 1
# (README "Through ROS"): writes results/paper_world/ros_builds/<scenario>_hybrid_b<N>_s1; then
# `python bench/paper_world_tables.py results/paper_world` sets them beside the in-process sweep.
# Usage: bash bench/paper_world_ros.sh BUILD...   (about 20 minutes a build on 2 cores)
set -uo pipefail
cd "$(dirname "$0")/.."
OUT=$PWD/results/paper_world/ros_builds
mkdir -p "$OUT"
for b in "$@"; do
  for st in ball:22 bullseye:24 straw:24 hand:12; do
    s=${st%:*}; n=${st#*:}
    dir="$OUT/${s}_hybrid_b${b}_s1"
    [ -f "$dir/summary.json" ] && continue   # finished before
    t0=$(date +%s)
    roslaunch hybrid_vs experiment.launch scenario:="$s" trials:="$n" mode:=hybrid seed:=1 build:="$b" \
      results_dir:="$dir" > "$OUT/${s}_b${b}.log" 2>&1
    echo "$s build $b rc=$? wall=$(( $(date +%s) - t0 )) s" >> "$OUT/runs.txt"
  done
done
