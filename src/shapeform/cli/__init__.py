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
  reproduction, run or curriculum, read back).

Every command that can fail on the user's input raises ``ShapeformError``; ``main`` prints
its one line on stderr and returns 2.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from shapeform import __version__
from shapeform.cli import corner, dpomdp, exact, reproduce, simulate, study, tools, train
from shapeform.cli.common import Parser
from shapeform.errors import ShapeformError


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
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ShapeformError as exc:
        print(f"shapeform: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("shapeform: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
