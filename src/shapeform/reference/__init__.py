"""Plain-Python twins of ``shapeform.kernels``, and the simulator contract as code.

``shapeform.reference`` itself re-exports the simulator layer (``observe``, ``step``,
``is_goal``, ...); the learners' twins live in ``reference.gpomdp`` and ``reference.hql``,
the vector environment's in ``reference.vector``, continuous execution's in
``reference.continuous``.
"""

from shapeform.reference.simulator import (
    SplitMix64,
    cell_content,
    continuing_run,
    decode,
    is_goal,
    observe,
    record_episode,
    step,
    steps_to_goal,
    steps_to_hold,
)

__all__ = [
    "SplitMix64", "cell_content", "continuing_run", "decode", "is_goal", "observe",
    "record_episode", "step", "steps_to_goal", "steps_to_hold",
]
