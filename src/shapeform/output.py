"""Output paths checked before any work, so that a long run cannot fail at its first write.

``check_output(path, kind)`` refuses, in one line, an empty path, a name longer than the
file system takes, a path under a regular file, a place this process cannot create files
in (``/proc``, ``/sys``, a read-only mount, a folder without write permission: tried by
creating and removing a temporary file in the nearest existing folder, which also works
for root) and, for figures and animations, a format the writer does not have. It creates
nothing that stays.
"""

from __future__ import annotations

import os
import tempfile
from functools import lru_cache
from pathlib import Path
from typing import Literal

from shapeform.errors import ShapeformError
from shapeform.figures.episodes import ANIMATION_SUFFIXES

Kind = Literal["folder", "file", "figure", "animation"]
NAME_MAX = 255
"""Bytes of the longest file or folder name (Linux, macOS)."""
PATH_MAX = 4096


@lru_cache(maxsize=1)
def figure_formats() -> tuple[str, ...]:
    """The suffixes matplotlib can save a figure as (``png``, ``pdf``, ``svg``, ...)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return tuple(sorted(FigureCanvasBase.get_supported_filetypes()))


def check_output(path: str | os.PathLike[str] | None, kind: Kind, flag: str = "--out",
                 suffixes: tuple[str, ...] | None = None) -> Path:
    """``path`` as a ``Path``, if a ``kind`` can be written there (see the module
    docstring); ``suffixes`` restricts a file's suffix."""
    if path is None or str(path).strip() == "":
        raise ShapeformError(f"{flag}: empty; give a {'folder' if kind == 'folder' else 'file'}"
                             " to write")
    text = os.fspath(path)
    if "\x00" in text:
        raise ShapeformError(f"{flag}: the path holds a NUL character")
    if len(os.fsencode(text)) > PATH_MAX:
        raise ShapeformError(f"{flag}: the path is {len(os.fsencode(text)):,} bytes long, "
                             f"more than the {PATH_MAX:,} a path may have")
    out = Path(text)
    for part in out.parts:
        if len(os.fsencode(part)) > NAME_MAX - 32:  # room for the atomic write's temp name
            raise ShapeformError(f"{flag}: the name {part[:20]!r}... is "
                                 f"{len(os.fsencode(part))} bytes long, more than the "
                                 f"{NAME_MAX - 32} allowed")
    _check_format(out, kind, flag, suffixes)
    if kind == "folder":
        if out.exists() and not out.is_dir():
            raise ShapeformError(f"{flag} {out}: exists and is not a folder")
    elif out.is_dir() or text.endswith(os.sep):
        raise ShapeformError(f"{flag} {out}: is a folder; give a file name")
    _check_writable(out if kind == "folder" else out.parent, flag, out)
    return out


def _check_format(out: Path, kind: Kind, flag: str, suffixes: tuple[str, ...] | None) -> None:
    suffix = out.suffix.lower()
    if kind == "figure":
        formats = figure_formats()
        if suffix.lstrip(".") not in formats:
            raise ShapeformError(f"{flag} {out}: {suffix or 'no suffix'} is not a figure "
                                 f"format (use .{', .'.join(formats)})")
    elif kind == "animation" and suffix not in ANIMATION_SUFFIXES:
        raise ShapeformError(f"{flag} {out}: writes an animation, "
                             f"{' or '.join(ANIMATION_SUFFIXES)}")
    if suffixes is not None and suffix not in suffixes:
        raise ShapeformError(f"{flag} {out}: the file must end in {' or '.join(suffixes)}")


def _check_writable(folder: Path, flag: str, out: Path) -> None:
    """Refuse ``folder`` if a file cannot be created in it or, when it does not exist yet,
    in its nearest existing ancestor (which must be a folder, not a file)."""
    probe = folder if str(folder) else Path(".")
    while not probe.exists():
        if probe.is_symlink():
            raise ShapeformError(f"{flag} {out}: {probe} is a broken symbolic link")
        parent = probe.parent
        if parent == probe:
            break
        probe = parent
    if not probe.is_dir():
        raise ShapeformError(f"{flag} {out}: {probe} is a file, not a folder")
    try:
        fd, name = tempfile.mkstemp(prefix=".shapeform-probe-", dir=probe)
    except OSError as exc:
        raise ShapeformError(f"{flag} {out}: cannot write in {probe} "
                             f"({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(name)
