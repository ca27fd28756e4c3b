"""Dec-POMDP toolkit: explicit models, ``.dpomdp`` files and planners (issue 5).

- :mod:`shapeform.decpomdp.model`: the :class:`DecPOMDP` dataclass, DecTiger, and the
  shape-formation model generated from the simulator.
- :mod:`shapeform.decpomdp.dpomdp_file`: reader and writer of the MADP toolbox's format.
- :mod:`shapeform.decpomdp.planners`: exact evaluation, brute force, JESP, DICEPS and the
  exact value of a memoryless stochastic policy.
- :mod:`shapeform.decpomdp.study`: the ``study modelbased`` comparison.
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
