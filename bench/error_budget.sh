#!/usr/bin/env bash
# The error budget (README "The error budget"): build 21's two tracking experiments, 4 trials a
# row, with every error source on, each off in turn and the ideal world, on build 21's
# paper-world calibration; then its table. Writes OUT/budget4/ and OUT/budget.{json,md}.
# Usage: bash bench/error_budget.sh OUT [WORKERS]   (about 20 minutes on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:?usage: bash bench/error_budget.sh OUT [WORKERS]}
W=${2:-2}
CAL=$(python -m hybrid_vs.experiments.builds --build 21 | tail -1)
budget() { python -m hybrid_vs.experiments.sweep --workers "$W" --seeds 1 --resume --trials 4 \
  --scenarios tracking_etoh tracking_einh --modes hybrid --builds 21 "$@"; }
budget --calibration "$CAL" --out "$OUT/budget4/all_on"
for src in $(python -c "from hybrid_vs.sim.errors import SOURCES; print(' '.join(sorted(SOURCES)))"); do
  budget --off "$src" --calibration "$CAL" --out "$OUT/budget4/off_$src"
done
budget --world ideal --out "$OUT/budget4/ideal"
python -m hybrid_vs.experiments.budget "$OUT" --on budget4/all_on --off-root budget4 --ideal budget4/ideal
