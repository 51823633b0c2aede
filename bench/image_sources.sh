#!/usr/bin/env bash
# The four image sources (shadows, color_specular, stereo_motion_blur, stereo_half_occlusion) on
# held-out builds 21-25 (README "The image sources on held-out builds" and "The error budget"):
# the tracking with every source on, the error budget on build 21, the ball with every source on
# and paired without the four (each build on its paper-world calibration), the straw, the hand,
# the bulls-eye and the kinect-only ball; the ball, the straw and the hand through ROS.
# Writes results/image_sources/; --resume keeps what an interrupted sweep finished.
# Usage: bash bench/image_sources.sh   (about 3 hours on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=results/image_sources
HELD=(21 22 23 24 25)
NEW=(shadows color_specular stereo_motion_blur stereo_half_occlusion)
sweep() { python -m hybrid_vs.experiments.sweep --seeds 1 --resume "$@"; }
for b in "${HELD[@]}"; do python -m hybrid_vs.experiments.builds --build "$b" > /dev/null; done
sweep --workers 2 --scenarios tracking_etoh tracking_einh --modes hybrid --builds "${HELD[@]}" --out $OUT/tracking
# the EtoH tracking's five legs, as the figure before the four was measured
sweep --workers 2 --scenarios tracking_etoh --modes hybrid --trials 5 --builds "${HELD[@]}" --out $OUT/tracking5
bash bench/error_budget.sh $OUT 2
sweep --workers 2 --scenarios ball --modes hybrid --builds "${HELD[@]}" --out $OUT/ball
for b in "${HELD[@]}"; do   # the same trials without the four, on the build's paper-world calibration
  CAL=$(python -m hybrid_vs.experiments.builds --build "$b" | tail -1)
  python -m hybrid_vs.experiments --scenario ball --mode hybrid --trials 22 --seed 1 --workers 0 --build "$b" \
    --off "${NEW[@]}" --calibration "$CAL" --out $OUT/ball_without/ball_hybrid_b${b}_s1
done
sweep --workers 2 --scenarios straw --modes hybrid --builds "${HELD[@]}" --out $OUT/straw
sweep --workers 2 --scenarios hand --modes hybrid --builds 21 22 23 --out $OUT/hand
sweep --workers 1 --scenarios bullseye --modes hybrid --builds "${HELD[@]}" --out $OUT/bullseye
sweep --workers 1 --scenarios ball --modes kinect_only --builds "${HELD[@]}" --out $OUT/ball_kinect_only
# through ROS: the ball, the straw and the hand at full length (the in-process runs above are their pairs)
RUNNERS=ros SCENARIOS="ball straw hand" OUT=$PWD/$OUT/runners bash bench/held_out_runners.sh
python bench/held_out_tables.py --labels "with the four" "without" \
  --pairs $(for b in "${HELD[@]}"; do echo "$OUT/ball/ball_hybrid_b${b}_s1:$OUT/ball_without/ball_hybrid_b${b}_s1"; done)
