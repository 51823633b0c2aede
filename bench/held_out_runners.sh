#!/usr/bin/env bash
# Table I's hybrid rows on the held-out builds through both runners at today's code (each build
# calibrated by the current procedure, cached), seed 1, at full length: the in-process sweep and
# the whole ROS graph, side by side (README "Table I on held-out builds, both runners"). The two
# streams run at once, one core each; the ROS graph runs in lockstep, so its figures do not
# depend on the CPU. Writes results/held_out_runners/{inprocess/<scenario>, ros/<scenario>_b<N>};
# what a run finished before is kept. Then: python bench/held_out_tables.py results/held_out_runners
# Usage: bash bench/held_out_runners.sh   (about 100 minutes on 2 cores)
#        SCENARIOS="bullseye" bash bench/held_out_runners.sh   (only these scenarios)
#        RUNNERS=ros OUT=DIR bash bench/held_out_runners.sh     (only this runner, into DIR)
#        SCENARIOS="tracking_etoh tracking_einh" bash bench/held_out_runners.sh   (the tracking
#          experiments, 5 legs and 8 viewpoints a build: not in the default set)
set -uo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-$PWD/results/held_out_runners}
RUNNERS=${RUNNERS:-inprocess ros}
mkdir -p "$OUT/inprocess" "$OUT/ros"
HELD=(21 22 23 24 25)
SCENARIOS=${SCENARIOS:-ball straw hand bullseye}
wanted() { [[ " $SCENARIOS " == *" $1 "* ]]; }

inprocess() {
  for st in ball:"${HELD[*]}" straw:"${HELD[*]}" hand:"21 22 23" bullseye:"${HELD[*]}" \
            tracking_etoh:"${HELD[*]}" tracking_einh:"${HELD[*]}"; do
    s=${st%%:*}; builds=${st#*:}
    wanted "$s" || continue
    t0=$(date +%s)
    trials=(); case $s in tracking_etoh) trials=(--trials 5) ;; tracking_einh) trials=(--trials 8) ;; esac
    # shellcheck disable=SC2086
    python -m hybrid_vs.experiments.sweep --workers 1 --seeds 1 --resume --modes hybrid --scenarios "$s" \
      "${trials[@]}" --builds $builds --out "$OUT/inprocess/$s" > "$OUT/inprocess/$s.log" 2>&1
    echo "inprocess $s rc=$? wall=$(( $(date +%s) - t0 )) s" >> "$OUT/runs.txt"
  done
}

ros() {
  for st in ball:22:"${HELD[*]}" straw:24:"${HELD[*]}" hand:12:"21 22 23" bullseye:24:"21 22" \
            tracking_etoh:5:"${HELD[*]}" tracking_einh:8:"${HELD[*]}"; do
    s=${st%%:*}; rest=${st#*:}; n=${rest%%:*}; builds=${rest#*:}
    wanted "$s" || continue
    for b in $builds; do
      dir="$OUT/ros/${s}_b${b}"
      [ -f "$dir/summary.json" ] && continue   # finished before
      t0=$(date +%s)
      roslaunch hybrid_vs experiment.launch scenario:="$s" trials:="$n" mode:=hybrid seed:=1 build:="$b" \
        results_dir:="$dir" > "$OUT/ros/${s}_b${b}.log" 2>&1
      echo "ros $s build $b rc=$? wall=$(( $(date +%s) - t0 )) s" >> "$OUT/runs.txt"
    done
  done
}

echo "commit $(git rev-parse --short HEAD) scenarios: $SCENARIOS runners: $RUNNERS started $(date -u +%FT%TZ)" >> "$OUT/runs.txt"
for runner in $RUNNERS; do
  case $runner in
    inprocess) inprocess & ;;
    ros) ros & ;;
    *) echo "RUNNERS: $runner is not inprocess or ros" >&2; exit 2 ;;
  esac
done
wait
echo "finished $(date -u +%FT%TZ)" >> "$OUT/runs.txt"
