"""``shapeform study ...``: the paper's experiments (being moved here from studies/)."""

from __future__ import annotations

import argparse

from shapeform.cli.common import Parser


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``study`` and its experiments."""
    study = sub.add_parser("study", help="the paper's studies")
    study_sub = study.add_subparsers(dest="study", required=True, parser_class=Parser)
    del study_sub
