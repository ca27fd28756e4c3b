"""The project's own exception type for errors a user can fix."""


class ShapeformError(ValueError):
    """Bad input or a refused operation, described in one clear line.

    The command line prints the message (prefixed by ``shapeform: error:``) on
    stderr and exits with status 2; it never shows a traceback for these.

    A subclass of ``ValueError``, so that code written for any Gymnasium or PettingZoo
    environment, which expects bad arguments to raise ``ValueError``, still catches it.
    """
