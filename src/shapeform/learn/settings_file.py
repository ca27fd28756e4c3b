"""Reading a TOML file of training settings (a sweep's, a curriculum's): one clear error
for a file that cannot be read, is not TOML, has tables it should not, or names a field
that is not a settable ``TrainConfig`` field."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from shapeform.errors import ShapeformError
from shapeform.learn.config import EXECUTION_FIELDS, flat_paths

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]


def read_toml(path: Path, what: str, tables: tuple[str, ...], usage: str) -> dict[str, Any]:
    """The top-level tables of the TOML file ``path`` (a ``what``: "sweep", ...), refused
    if it has any but ``tables`` (``usage`` says which to use)."""
    try:
        with open(path, "rb") as handle:
            data = tomllib.load(handle)
    except OSError as exc:
        raise ShapeformError(f"{path}: cannot read the {what} ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ShapeformError(f"{path}: not valid TOML ({exc})") from None
    unknown = sorted(set(data) - set(tables))
    if unknown:
        raise ShapeformError(f"{path}: unknown tables {unknown} (use {usage})")
    return data


def check_fields(path: Path, where: str, names: dict[str, Any]) -> None:
    """Refuse names in ``where`` (a table of ``path``) that are not settable ``TrainConfig``
    fields (flat names; the execution settings come from the command line)."""
    unknown = sorted(set(names) - (set(flat_paths()) - set(EXECUTION_FIELDS)))
    if unknown:
        raise ShapeformError(f"{path}: unknown fields in {where}: {unknown}")
