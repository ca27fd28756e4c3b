"""The project's own exception type for errors a user can fix."""


class ShapeformError(Exception):
    """Bad input or a refused operation, described in one clear line.

    The command line prints the message (prefixed by ``shapeform: error:``) on
    stderr and exits with status 2; it never shows a traceback for these.
    """
