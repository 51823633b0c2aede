"""Entry point of a render worker process: ``python -m hybrid_vs.sim.render_worker --fd N``.

Started by :class:`hybrid_vs.sim.rendering.RenderPool`; not meant to be run by hand.
"""
from __future__ import annotations

import argparse
import signal
import sys
from multiprocessing.connection import Connection

from hybrid_vs.sim.rendering import worker_loop


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="hybrid_vs render worker (started by RenderPool)")
    parser.add_argument("--fd", type=int, required=True, help="file descriptor of the socket to the simulation")
    args = parser.parse_args(argv)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the simulation ends us through the socket
    worker_loop(Connection(args.fd))
    return 0


if __name__ == "__main__":
    sys.exit(main())
