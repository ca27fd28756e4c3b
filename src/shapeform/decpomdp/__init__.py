"""Dec-POMDP toolkit: explicit models, ``.dpomdp`` files and planners (issue 5).

- :mod:`shapeform.decpomdp.model`: the :class:`DecPOMDP` dataclass, DecTiger, and the
  shape-formation model generated from the simulator.
- :mod:`shapeform.decpomdp.dpomdp_file`: the MADP toolbox's format, read by
  :mod:`~shapeform.decpomdp.dpomdp_reader` and written by
  :mod:`~shapeform.decpomdp.dpomdp_writer`.
- :mod:`shapeform.decpomdp.planners`: exact evaluation, best responses, brute force, JESP,
  DICEPS and the exact value of a memoryless stochastic policy, one module each.

Imports run one way: planners and the file modules use the model, never each other.
"""

from shapeform.decpomdp.dpomdp_file import DpomdpError, read_dpomdp, write_dpomdp
from shapeform.decpomdp.model import DecPOMDP, dectiger, shape_formation_model

__all__ = [
    "DecPOMDP",
    "DpomdpError",
    "dectiger",
    "read_dpomdp",
    "shape_formation_model",
    "write_dpomdp",
]
