#!/usr/bin/env bash
# The four image sources (shadows, color_specular, stereo_motion_blur, stereo_half_occlusion) on
# held-out builds 21-25 (README "The image sources on held-out builds" and "The error budget"):
# the tracking with every source on, the error budget on build 21, the ball with every source on
# and paired without the four (each build on its paper-world calibration), the straw and the hand.
# Writes results/image_sources/; --resume keeps what an interrupted sweep finished.
# Usage: bash bench/image_sources.sh   (about 100 minutes on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=results/image_sources
HELD=(21 22 23 24 25)
NEW=(shadows color_specular stereo_motion_blur stereo_half_occlusion)
sweep() { python -m hybrid_vs.experiments.sweep --seeds 1 --resume "$@"; }
for b in "${HELD[@]}"; do python -m hybrid_vs.experiments.builds --build "$b" > /dev/null; done
sweep --workers 2 --scenarios tracking_etoh tracking_einh --modes hybrid --builds "${HELD[@]}" --out $OUT/tracking
CAL=$(python -m hybrid_vs.experiments.builds --build 21 | tail -1)
budget() { sweep --workers 2 --trials 4 --scenarios tracking_etoh tracking_einh --modes hybrid --builds 21 "$@"; }
budget --calibration "$CAL" --out $OUT/budget4/all_on
for src in $(python -c "from hybrid_vs.sim.errors import SOURCES; print(' '.join(sorted(SOURCES)))"); do
  budget --off "$src" --calibration "$CAL" --out $OUT/budget4/off_$src
done
budget --world ideal --out $OUT/budget4/ideal
python -m hybrid_vs.experiments.budget $OUT --on budget4/all_on --off-root budget4 --ideal budget4/ideal
sweep --workers 2 --scenarios ball --modes hybrid --builds "${HELD[@]}" --out $OUT/ball
for b in "${HELD[@]}"; do   # the same trials without the four, on the build's paper-world calibration
  CAL=$(python -m hybrid_vs.experiments.builds --build "$b" | tail -1)
  python -m hybrid_vs.experiments --scenario ball --mode hybrid --trials 22 --seed 1 --workers 0 --build "$b" \
    --off "${NEW[@]}" --calibration "$CAL" --out $OUT/ball_without/ball_hybrid_b${b}_s1
done
sweep --workers 2 --scenarios straw --modes hybrid --builds "${HELD[@]}" --out $OUT/straw
sweep --workers 2 --scenarios hand --modes hybrid --builds 21 22 23 --out $OUT/hand
python bench/held_out_tables.py --labels "with the four" "without" \
  --pairs $(for b in "${HELD[@]}"; do echo "$OUT/ball/ball_hybrid_b${b}_s1:$OUT/ball_without/ball_hybrid_b${b}_s1"; done)
