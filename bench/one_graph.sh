#!/usr/bin/env bash
# The two runners on held-out build 21, seed 1, hybrid, at full length (README "Through ROS"):
# ball and bulls-eye through the whole ROS graph, in-process with the simulator's render workers
# and in-process inline. Writes results/one_graph/. About 15 minutes on 2 cores.
set -uo pipefail
cd "$(dirname "$0")/.."
OUT=$PWD/results/one_graph
for st in ball:22 bullseye:24; do
  s=${st%:*}; n=${st#*:}
  roslaunch hybrid_vs experiment.launch scenario:="$s" trials:="$n" mode:=hybrid seed:=1 build:=21 \
    results_dir:="$OUT/ros/${s}_hybrid_b21_s1" > "$OUT/ros_$s.log" 2>&1
  python -m hybrid_vs.experiments --scenario "$s" --trials "$n" --mode hybrid --seed 1 --build 21 \
    --out "$OUT/inprocess/${s}_hybrid_b21_s1" > "$OUT/inproc_$s.log" 2>&1
  python -m hybrid_vs.experiments --scenario "$s" --trials "$n" --mode hybrid --seed 1 --build 21 --workers 0 \
    --out "$OUT/inprocess_inline/${s}_hybrid_b21_s1" > "$OUT/inline_$s.log" 2>&1
done
