"""``python -m hybrid_vs.analysis BAG --out DIR``: recompute an experiment's summary from its bag.

The replay lives in ``hybrid_vs.experiments.analysis``; this entry point keeps the command short
and imports it only when run, so that importing ``hybrid_vs.analysis`` loads no simulator.
"""
from __future__ import annotations

import sys

if __name__ == "__main__":
    from hybrid_vs.experiments.analysis import main

    sys.exit(main())
