"""The project's own exception type for errors a user can fix, and its warnings."""

import sys


class ShapeformError(ValueError):
    """Bad input or a refused operation, described in one clear line.

    The command line prints the message (prefixed by ``shapeform: error:``) on
    stderr and exits with status 2; it never shows a traceback for these.

    A subclass of ``ValueError``, so that code written for any Gymnasium or PettingZoo
    environment, which expects bad arguments to raise ``ValueError``, still catches it.
    The message is kept to one line: line breaks in it (from a user's text) are escaped.
    """

    def __init__(self, message: object = "") -> None:
        text = str(message)
        super().__init__(text.replace("\r", "\\r").replace("\n", "\\n"))


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where Ctrl-C's ``KeyboardInterrupt`` would be: the command line
    stops a run the same way for both (after its last finished iteration, resumable)."""


def warn(message: str) -> None:
    """Say something the user should know, in one line on stderr, and carry on."""
    print(f"shapeform: warning: {message}", file=sys.stderr, flush=True)
