#!/usr/bin/env bash
# The continuous servo's figures on held-out builds (README "Beyond the paper"): the ball with
# both controllers, and the follow experiment at 15 cm/s on builds 21-25 and at the other speeds
# on builds 21-22, both controllers. Builds 21-25 are held out: nothing was tuned on them.
# Writes results/beyond_paper/; --resume keeps what an interrupted run finished.
# Usage: bash bench/beyond_paper.sh [WORKERS]   (about an hour on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
W=${1:-2}
OUT=results/beyond_paper
HELD=(21 22 23 24 25)
sweep() { python -m hybrid_vs.experiments.sweep --workers "$W" --seeds 1 --resume --controllers segmented hybrid "$@"; }
sweep --scenarios ball --modes hybrid --builds "${HELD[@]}" --out $OUT/ball
sweep --scenarios follow --modes hybrid --speeds 0.15 --trials 1 --builds "${HELD[@]}" --out $OUT/follow_15
sweep --scenarios follow --modes hybrid --speeds 0.05 0.10 0.20 --trials 1 --builds 21 22 --out $OUT/follow_speeds
