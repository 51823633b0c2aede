#!/usr/bin/env bash
# The paper-hard world's figures on held-out builds (README "Experiments"): Table I, the two
# tracking experiments, the error budget and the ideal world beside them. Builds 21-25 are held
# out: nothing was tuned on them. Writes results/paper_world/; --resume keeps what an interrupted
# run finished. Bulls-eye in kinect_only mode comes last: its trials run to the 20 s timeout
# (about 10 minutes a build on 2 cores).
# Usage: bash bench/paper_world.sh [WORKERS]   (about 2 hours on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
W=${1:-2}
OUT=results/paper_world
HELD=(21 22 23 24 25)
sweep() { python -m hybrid_vs.experiments.sweep --workers "$W" --seeds 1 --resume "$@"; }
sweep --scenarios tracking_etoh tracking_einh --modes hybrid --builds "${HELD[@]}" --out $OUT/tracking
sweep --scenarios ball --modes hybrid kinect_only --builds "${HELD[@]}" --out $OUT/ball
sweep --scenarios bullseye --modes hybrid --builds "${HELD[@]}" --out $OUT/bullseye
sweep --scenarios straw --modes hybrid --builds "${HELD[@]}" --out $OUT/straw
bash bench/error_budget.sh $OUT "$W"
sweep --scenarios hand --modes hybrid kinect_only --builds 21 22 23 --out $OUT/hand
# the ideal world (none of the error sources), on two of the held-out builds
sweep --world ideal --scenarios tracking_etoh tracking_einh --modes hybrid --builds 21 22 --out $OUT/ideal_tracking
sweep --world ideal --scenarios ball --modes hybrid kinect_only --builds 21 22 --out $OUT/ideal_ball
sweep --world ideal --scenarios bullseye straw --modes hybrid --builds 21 22 --out $OUT/ideal_table1
sweep --scenarios bullseye --modes kinect_only --builds "${HELD[@]}" --out $OUT/bullseye_kinect_only
