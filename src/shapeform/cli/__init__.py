"""The command line: parse, call the library, print. Thin on purpose.

One module per command family, each with an ``add_commands(subparsers)``:

- ``simulate``: ``shapes``, ``worlds``, ``eval``, ``show``;
- ``train``: ``demo``, ``train``, ``plot``, ``sweep``;
- ``corner``: ``corner``;
- ``exact``: ``exact`` (ground truth for small tasks);
- ``dpomdp``: ``dpomdp export|solve|value``;
- ``study``: ``study table1|consistency|obstacles|modelbased`` (the paper's experiments);
- ``reproduce``: ``reproduce`` (all of them, one report);
- ``tools``: ``reevaluate``, ``current-policy``, ``replay-curriculum`` (a finished
  reproduction, run or curriculum, read back), ``soften`` (a table mixed off the shape);
- ``continuous``: ``continuous`` (grid policies run by robots in the plane, against
  actuation noise).

Every command that can fail on the user's input raises ``ShapeformError``; ``main`` prints
its one line on stderr and returns 2. Before any command runs, ``main`` checks its ``--out``
(``shapeform.output``: writable, not under a file, a sane name, a figure format the writer
has), so that no run fails at its first write. SIGTERM is handled as Ctrl-C is (the
command stops, saying how to continue, exit status 130). An unexpected exception is a bug:
one line naming it, exit status 1 (``SHAPEFORM_TRACEBACK=1`` shows the traceback).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import traceback
from collections.abc import Sequence

from shapeform import __version__
from shapeform.cli import (
    continuous,
    corner,
    dpomdp,
    exact,
    reproduce,
    simulate,
    study,
    tools,
    train,
)
from shapeform.cli.common import Parser
from shapeform.errors import ShapeformError, Terminated
from shapeform.output import Kind, check_output

OUTPUTS: dict[str, Kind] = {
    "train": "folder", "sweep": "folder", "reproduce": "folder", "study": "folder",
    "plot": "figure", "show": "animation", "exact": "file", "dpomdp export": "file",
    "continuous": "folder",
    "soften": "file",
}
"""What each command's ``--out`` names (commands are named as typed, without flags)."""


def build_parser() -> Parser:
    parser = Parser(prog="shapeform", description="Multi-agent shape formation: simulate, "
                    "train, evaluate and study groups of anonymous agents on a grid.")
    parser.add_argument("--version", action="version", version=f"shapeform {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    train.add_commands(sub)
    simulate.add_commands(sub)
    corner.add_commands(sub)
    exact.add_commands(sub)
    dpomdp.add_commands(sub)
    study.add_commands(sub)
    reproduce.add_commands(sub)
    tools.add_commands(sub)
    continuous.add_commands(sub)
    return parser


def check_out(args: argparse.Namespace) -> None:
    """Refuse the command's ``--out`` now, before any work (see ``shapeform.output``)."""
    command = args.command
    if command == "dpomdp":
        command = f"dpomdp {args.dpomdp_command}"
    kind = OUTPUTS.get(command)
    if kind is None or not hasattr(args, "out"):
        return
    if args.out is None:
        if command in ("show", "exact", "study", "continuous"):  # optional there
            return
    elif command == "exact" and not getattr(args, "optimize", False):
        return
    check_output(args.out, kind)


def _terminate(signum: int, frame: object) -> None:
    raise Terminated()


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # a bad flag (one line printed), --help, --version
        return exc.code if isinstance(exc.code, int) else 2
    previous = signal.getsignal(signal.SIGTERM)
    try:
        signal.signal(signal.SIGTERM, _terminate)
    except ValueError:  # not the main thread: leave SIGTERM alone
        previous = None
    try:
        check_out(args)
        return int(args.func(args) or 0)
    except ShapeformError as exc:
        print(f"shapeform: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("shapeform: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except MemoryError:
        print("shapeform: error: out of memory (a size this machine cannot hold; see "
              "docs/reliability.md for the limits)", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 -- a bug: one line, not a page of traceback
        if os.environ.get("SHAPEFORM_TRACEBACK"):
            traceback.print_exc()
        line = str(exc).splitlines()[0] if str(exc) else ""
        print(f"shapeform: internal error: {type(exc).__name__}: {line[:200]} (a bug; "
              "SHAPEFORM_TRACEBACK=1 shows where)", file=sys.stderr)
        return 1
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
