#!/usr/bin/env bash
# The two runners on the dev build at the issue's full lengths (README "The two runners on the
# dev build at full length"): build 7 with its shipped calibration, seed 7, hybrid, the ROS graph
# (experiment.launch) and the in-process runner (inline rendering) one after the other, alone on
# the machine. Writes results/one_graph/{S}_{ros,inprocess}_s7/ and results/one_graph/runs.txt.
# About 40 minutes on 2 cores. Usage: bash bench/one_graph_dev.sh [SCENARIO:TRIALS ...]
set -uo pipefail
cd "$(dirname "$0")/.."
OUT=$PWD/results/one_graph
mkdir -p "$OUT"
runs=("$@")
[ ${#runs[@]} -eq 0 ] && runs=(bullseye:24 ball:22 hand:12 straw:24)
for st in "${runs[@]}"; do
  s=${st%:*}; n=${st#*:}
  rm -rf "$OUT/${s}_ros_s7" "$OUT/${s}_inprocess_s7"
  t0=$(date +%s)
  roslaunch hybrid_vs experiment.launch scenario:="$s" trials:="$n" mode:=hybrid seed:=7 \
    results_dir:="$OUT/${s}_ros_s7" > "$OUT/${s}_ros.log" 2>&1
  echo "$s ros rc=$? wall=$(( $(date +%s) - t0 )) s" >> "$OUT/runs.txt"
  find "$OUT/${s}_ros_s7" -name '*.bag' -delete
  t0=$(date +%s)
  python -m hybrid_vs.experiments --scenario "$s" --trials "$n" --mode hybrid --seed 7 --workers 0 \
    --out "$OUT/${s}_inprocess_s7" > "$OUT/${s}_inprocess.log" 2>&1
  echo "$s inprocess rc=$? wall=$(( $(date +%s) - t0 )) s" >> "$OUT/runs.txt"
done
