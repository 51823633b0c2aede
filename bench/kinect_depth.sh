#!/usr/bin/env bash
# The Kinect depth correction and the online refinement on the held-out builds 21-25 (README
# "Kinect depth correction on held-out builds"): each build calibrated twice, with the paper's
# rigid registration and with the bundle fit, then tracking_etoh and tracking_etoh_corners on
# each, the kinect-only ball on the bundle's, and tracking_etoh --refine on the bundle's. Writes
# results/kinect_depth/<scenario>/<rigid|bundle>/build<N>/; then
# `python bench/kinect_depth_table.py results/kinect_depth` prints the table.
# Usage: bash bench/kinect_depth.sh [BUILD ...]   (about 2 hours on 2 cores, one build at a time)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=results/kinect_depth
BUILDS=("${@:-21 22 23 24 25}")
run() { python -m hybrid_vs.experiments --seed 1 --workers 0 "$@"; }
for b in ${BUILDS[@]}; do
  RIGID=$(python -m hybrid_vs.experiments.builds --build "$b" --kinect-fit rigid | tail -1)
  BUNDLE=$(python -m hybrid_vs.experiments.builds --build "$b" | tail -1)
  for reg in rigid bundle; do
    CAL=$RIGID; [ "$reg" = bundle ] && CAL=$BUNDLE
    run --scenario tracking_etoh --trials 5 --build "$b" --calibration "$CAL" --out "$OUT/tracking_etoh/$reg/build$b"
    run --scenario tracking_etoh_corners --trials 8 --build "$b" --calibration "$CAL" \
        --out "$OUT/tracking_etoh_corners/$reg/build$b"
  done
  run --scenario ball --mode kinect_only --trials 22 --build "$b" --calibration "$BUNDLE" \
      --out "$OUT/ball_kinect_only/bundle/build$b"
  run --scenario tracking_etoh --refine --trials 5 --build "$b" --calibration "$BUNDLE" \
      --out "$OUT/tracking_etoh_refine/bundle/build$b"
done
