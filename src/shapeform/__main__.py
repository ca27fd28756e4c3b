"""``python -m shapeform``: the same as the ``shapeform`` command.

Ctrl-C or SIGTERM while the package is still importing ends the command quietly (exit
status 130); once ``main`` runs, it handles them itself.
"""

import os
import signal
import sys


def _stop(signum: int, frame: object) -> None:
    print("shapeform: interrupted", file=sys.stderr, flush=True)
    os._exit(130)


signal.signal(signal.SIGINT, _stop)
signal.signal(signal.SIGTERM, _stop)

from shapeform.cli import main

signal.signal(signal.SIGINT, signal.default_int_handler)
sys.exit(main())
