"""The learners: GPOMDP with CONJPOMDP/GSEARCH (the paper's MAGRADASCENT) and, registered
lazily, hysteretic Q-learning.

- ``gpomdp``: the all-agents gradient estimate (paper eq. 5-6).
- ``gsearch``: GSEARCH, CONJPOMDP and MAGRADASCENT (paper Algorithm 1).
- ``config``: ``TrainConfig``, the frozen description of a training run.
- ``learner``: the ``Learner`` protocol and the method registry.
- ``run``: run folders, checkpoints, resume, the ``train`` and ``plot`` commands.
"""
