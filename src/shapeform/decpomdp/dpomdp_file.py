"""The MADP toolbox's ``.dpomdp`` file format (ALGORITHMS.md section 8): the public names.

- :mod:`~.dpomdp_reader`: :func:`parse_dpomdp` and :func:`read_dpomdp` turn ``.dpomdp``
  text into a :class:`~.model.DecPOMDP`, reporting every problem as ``file:line: what is
  wrong`` in a :class:`DpomdpError`; its docstring is the grammar the reader accepts.
- :mod:`~.dpomdp_writer`: :func:`format_dpomdp` and :func:`write_dpomdp`, the model as
  ``.dpomdp`` text that reads back to the same model.
"""

from __future__ import annotations

from shapeform.decpomdp.dpomdp_reader import DpomdpError, parse_dpomdp, read_dpomdp
from shapeform.decpomdp.dpomdp_writer import format_dpomdp, write_dpomdp

__all__ = ["DpomdpError", "format_dpomdp", "parse_dpomdp", "read_dpomdp", "write_dpomdp"]
