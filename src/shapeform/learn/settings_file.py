"""Reading a TOML file of training settings (a sweep's, a curriculum's): one clear error
for a file that cannot be read, is not TOML, has tables it should not, or names a field
that is not a settable ``TrainConfig`` field."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from shapeform import schema
from shapeform.errors import ShapeformError
from shapeform.learn.config import EXECUTION_FIELDS, flat_paths

MAX_SETTINGS_BYTES = 2**20
"""The largest sweep or curriculum file read (1 MiB)."""

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]


def read_toml(path: Path, what: str, tables: tuple[str, ...], usage: str,
              arrays: tuple[str, ...] = ()) -> dict[str, Any]:
    """The top-level tables of the TOML file ``path`` (a ``what``: "sweep", ...), refused
    if it has any but ``tables`` (``usage`` says which to use), if one of them is not a
    table, or one of ``arrays`` not an array of tables (``[[stage]]``); the file is UTF-8
    of at most ``MAX_SETTINGS_BYTES``."""
    text = schema.read_text(path, what, MAX_SETTINGS_BYTES)
    try:
        data = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, ValueError) as exc:  # ValueError: a 5,000-digit int
        reason = str(exc).splitlines()[0][:120]
        raise ShapeformError(f"{path}: not valid TOML ({reason})") from None
    unknown = sorted(set(data) - set(tables))
    if unknown:
        raise ShapeformError(f"{path}: unknown tables {unknown} (use {usage})")
    for name, value in data.items():
        if name in arrays:
            if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
                raise ShapeformError(f"{path}: {name} must be an array of tables "
                                     f"([[{name}]]), not {type(value).__name__}")
        elif not isinstance(value, dict):
            raise ShapeformError(f"{path}: {name} must be a table ([{name}]), not "
                                 f"{type(value).__name__}")
    return data


def check_fields(path: Path, where: str, names: dict[str, Any]) -> None:
    """Refuse names in ``where`` (a table of ``path``) that are not settable ``TrainConfig``
    fields (flat names; the execution settings come from the command line)."""
    unknown = sorted(set(names) - (set(flat_paths()) - set(EXECUTION_FIELDS)))
    if unknown:
        raise ShapeformError(f"{path}: unknown fields in {where}: {unknown}")
