"""The validation layer: typed checks for every value that comes from outside.

Everything the project reads (policy and checkpoint ``.npz`` archives, ``config.json``,
``history.csv``, world and shape files, sweep and curriculum TOML, ``.dpomdp`` files, the
command line, library constructors) passes through these checks before anything is
allocated from it. A check either returns the value, converted to its Python type, or
raises ``ShapeformError`` with one line naming the source (a file, a flag), the field and
the problem: ``run/checkpoint.npz: run_iteration: inf is not a whole number``.

Whole numbers are ASCII digits only (``int("²")`` and ``int("٣")`` are refused, not
guessed), with at most ``MAX_DIGITS`` digits; floats must be finite unless a check says
otherwise; booleans are never numbers and numbers never booleans.

The limits (``MAX_*``) say what this machine-independent code accepts at all; what a given
machine can hold is ``shapeform.limits``'s business.
"""

from __future__ import annotations

import json
import math
import os
import re
import tokenize
import zipfile
import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from shapeform.errors import ShapeformError

MAX_DIGITS = 19
"""Digits of the longest whole number read from text (int64 has 19)."""
INT64_MAX = 2**63 - 1
MAX_TEXT_FILE = 16 * 2**20
"""Bytes of the largest settings, world or shape file read (16 MiB)."""
MAX_ARCHIVE_MEMBER = 512 * 2**20
"""Bytes of the largest array a policy or checkpoint archive may hold (512 MiB)."""

_INTEGER = re.compile(r"[+-]?[0-9]+")


def fail(source: str, field: str, problem: str) -> ShapeformError:
    """The error for ``field`` of ``source``: ``source: field: problem`` (either may be
    empty)."""
    return ShapeformError(": ".join(part for part in (source, field, problem) if part))


def _show(value: Any) -> str:
    if isinstance(value, np.generic):
        value = value.item()
    text = repr(str(value) if isinstance(value, str) else value)
    return text if len(text) <= 40 else text[:37] + "..."


# --- scalars ----------------------------------------------------------------------------

def whole(value: Any, source: str, field: str, lo: int | None = 0,
          hi: int | None = INT64_MAX) -> int:
    """``value`` as an int in ``[lo, hi]``: an int (not a bool), an integral numpy scalar or
    0-d array, or ASCII decimal text."""
    if isinstance(value, np.ndarray):
        if value.shape != ():
            raise fail(source, field, f"expected one whole number, got an array of shape "
                                      f"{value.shape}")
        value = value[()]
    if isinstance(value, (bool, np.bool_)):
        raise fail(source, field, f"{_show(value)} is a boolean, not a whole number")
    if isinstance(value, str):
        text = value.strip()
        if not _INTEGER.fullmatch(text) or len(text.lstrip("+-")) > MAX_DIGITS:
            raise fail(source, field, f"{_show(value)} is not a whole number"
                                      + (f" of at most {MAX_DIGITS} digits"
                                         if _INTEGER.fullmatch(text) else ""))
        number = int(text)
    elif isinstance(value, (int, np.integer)):
        number = int(value)
    elif isinstance(value, (float, np.floating)) and math.isfinite(value) \
            and float(value).is_integer():
        raise fail(source, field, f"{_show(value)} is a float; write a whole number")
    else:
        raise fail(source, field, f"{_show(value)} is not a whole number")
    return _in_range(number, source, field, lo, hi)


def _in_range(number: Any, source: str, field: str, lo: Any, hi: Any) -> Any:
    if lo is not None and number < lo:
        raise fail(source, field, f"{number} is below the least allowed, {lo:,}")
    if hi is not None and number > hi:
        raise fail(source, field, f"{number:,} is above the most allowed, {hi:,}")
    return number


def real(value: Any, source: str, field: str, lo: float | None = None,
         hi: float | None = None, finite: bool = True) -> float:
    """``value`` as a float in ``[lo, hi]`` (finite unless ``finite`` is False): a number
    (not a bool), a numeric 0-d array, or decimal text."""
    if isinstance(value, np.ndarray):
        if value.shape != ():
            raise fail(source, field, f"expected one number, got an array of shape "
                                      f"{value.shape}")
        value = value[()]
    if isinstance(value, (bool, np.bool_)):
        raise fail(source, field, f"{_show(value)} is a boolean, not a number")
    if isinstance(value, str):
        text = value.strip()
        if not text.isascii() or len(text) > 64:
            raise fail(source, field, f"{_show(value)} is not a number")
        try:
            number = float(text)
        except ValueError:
            raise fail(source, field, f"{_show(value)} is not a number") from None
    elif isinstance(value, (int, float, np.integer, np.floating)):
        try:
            number = float(value)
        except OverflowError:
            raise fail(source, field, f"{_show(value)} is too large") from None
    else:
        raise fail(source, field, f"{_show(value)} is not a number")
    if finite and not math.isfinite(number):
        raise fail(source, field, f"{number} is not a finite number")
    if math.isnan(number):
        raise fail(source, field, "nan is not a number")
    return _in_range(number, source, field, lo, hi)


def flag(value: Any, source: str, field: str) -> bool:
    """``value`` as a bool: a bool or a boolean 0-d array, nothing else."""
    if isinstance(value, np.ndarray) and value.shape == () and value.dtype == np.bool_:
        return bool(value[()])
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise fail(source, field, f"{_show(value)} is not true or false")


def text(value: Any, source: str, field: str, max_len: int = 4096,
         choices: tuple[str, ...] | None = None) -> str:
    """``value`` as a str of at most ``max_len`` characters (one of ``choices`` if given):
    a str or a 0-d unicode array."""
    if isinstance(value, np.ndarray) and value.shape == () and value.dtype.kind == "U":
        value = str(value[()])
    if not isinstance(value, str):
        raise fail(source, field, f"{_show(value)} is not text")
    if len(value) > max_len:
        raise fail(source, field, f"{len(value):,} characters, more than the {max_len:,} "
                                  "allowed")
    if choices is not None and value not in choices:
        raise fail(source, field, f"{_show(value)} is not one of {'|'.join(choices)}")
    return value


def table(value: Any, source: str, field: str) -> dict[str, Any]:
    """``value`` as a dict (a TOML table, a JSON object)."""
    if not isinstance(value, Mapping):
        raise fail(source, field, f"{_show(value)} is not a table")
    return dict(value)


# --- files ------------------------------------------------------------------------------

def file_size(path: Path, what: str, limit: int) -> int:
    """The size of the regular file ``path`` (a ``what``), refused over ``limit`` bytes."""
    try:
        st = path.stat()
    except OSError as exc:
        raise ShapeformError(f"{path}: cannot read the {what} ({exc.strerror})") from None
    if not path.is_file():
        raise ShapeformError(f"{path}: not a {what} file (not a regular file)")
    if st.st_size > limit:
        raise ShapeformError(f"{path}: the {what} is {st.st_size:,} bytes, more than the "
                             f"{limit:,} allowed")
    return st.st_size


def read_text(path: str | os.PathLike[str], what: str, limit: int = MAX_TEXT_FILE) -> str:
    """The UTF-8 text of the file ``path`` (a ``what``), checked for size before reading."""
    path = Path(path)
    file_size(path, what, limit)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ShapeformError(f"{path}: cannot read the {what} ({exc.strerror})") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ShapeformError(f"{path}: the {what} is not UTF-8 text (byte {exc.start})"
                             ) from None


def read_json(path: str | os.PathLike[str], what: str, limit: int = MAX_TEXT_FILE,
              constants: bool = False) -> Any:
    """The JSON value of the file ``path`` (a ``what``), checked for size and UTF-8 first;
    NaN and Infinity (not JSON, though Python writes them) only with ``constants``."""
    text = read_text(path, what, limit)

    def constant(name: str) -> Any:
        if constants:
            return float(name)
        raise ValueError(f"{name} is not a JSON number")

    try:
        return json.loads(text, parse_constant=constant)
    except (ValueError, RecursionError) as exc:  # JSONDecodeError is a ValueError
        raise ShapeformError(f"{path}: cannot read the {what} ({_reason(exc)})") from None


def read_npz(path: str | os.PathLike[str], what: str,
             limit: int = MAX_ARCHIVE_MEMBER) -> dict[str, np.ndarray]:
    """Every array of the ``.npz`` archive ``path`` (a ``what``), never unpickling: its
    members' sizes are checked in the zip directory before any is read."""
    path = Path(path)
    file_size(path, what, 4 * limit)
    try:
        with zipfile.ZipFile(path) as archive:
            for info in archive.infolist():
                if info.file_size > limit:
                    raise ShapeformError(f"{path}: {info.filename} holds {info.file_size:,} "
                                         f"bytes, more than the {limit:,} allowed")
        with np.load(path, allow_pickle=False) as data:
            return {key: data[key] for key in data.files}
    except ShapeformError:
        raise
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error,
            NotImplementedError, RuntimeError, SyntaxError, tokenize.TokenError) as exc:
        # SyntaxError, TokenError: numpy parses a damaged .npy header as a Python literal
        raise ShapeformError(f"{path}: not a readable {what} ({_reason(exc)})") from None


def _reason(exc: BaseException) -> str:
    line = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return line if len(line) <= 120 else line[:117] + "..."


def array(fields: Mapping[str, np.ndarray], key: str, source: str, kinds: str,
          ndim: int | None = None) -> np.ndarray:
    """``fields[key]``, refused if missing, not of a dtype kind in ``kinds`` (numpy's
    letters: ``f`` float, ``i`` signed, ``u`` unsigned, ``b`` bool, ``U`` text) or not
    ``ndim``-dimensional."""
    if key not in fields:
        raise fail(source, key, "missing")
    value = np.asarray(fields[key])
    if value.dtype.kind not in kinds:
        raise fail(source, key, f"has dtype {value.dtype}, expected "
                                f"{' or '.join(_KIND_NAMES.get(k, k) for k in kinds)}")
    if ndim is not None and value.ndim != ndim:
        raise fail(source, key, f"has shape {value.shape}, expected {ndim} dimensions")
    return value


_KIND_NAMES = {"f": "float", "i": "int", "u": "unsigned int", "b": "bool", "U": "text"}


def finite_array(fields: Mapping[str, np.ndarray], key: str, source: str,
                 ndim: int | None = None) -> np.ndarray:
    """A float (or integer) array of ``fields`` whose values are all finite."""
    value = array(fields, key, source, "fiu", ndim)
    if value.dtype.kind == "f" and not np.all(np.isfinite(value)):
        raise fail(source, key, "holds non-finite values (nan or inf)")
    return value


TRUE_WORDS, FALSE_WORDS = ("1", "true", "yes", "on"), ("0", "false", "no", "off")


def typed(kind: type, value: Any, field: str, words: bool = False,
          int_hi: int | None = INT64_MAX, real_hi: float | None = None) -> Any:
    """``value`` as a ``kind`` (bool, str, int or float) by the functions above (ints at
    most ``int_hi``, floats at most ``real_hi``; no lower bound). ``words``: ``value`` is
    command-line text, so a bool may be a word (true/false, yes/no, on/off, 1/0)."""
    if kind is bool:
        if words and isinstance(value, str) and value.strip().lower() in TRUE_WORDS + FALSE_WORDS:
            return value.strip().lower() in TRUE_WORDS
        return flag(value, "", field)
    if kind is str:
        return text(value, "", field)
    if kind is int:
        return whole(value, "", field, lo=None, hi=int_hi)
    return real(value, "", field, hi=real_hi)
