"""The learners: GPOMDP with CONJPOMDP/GSEARCH (the paper's MAGRADASCENT) and hysteretic
Q-learning.

- ``gpomdp``: the all-agents gradient estimate (paper eq. 5-6).
- ``gsearch``: GSEARCH and CONJPOMDP's direction update.
- ``ascent``: MAGRADASCENT over them (paper Algorithm 1), with restarts and polishing.
- ``hql``: hysteretic Q-learning (the baseline).
- ``config``: ``TrainConfig``, the frozen description of a training run.
- ``learner``: the ``Learner`` protocol and the learners by method name.
- ``rundir``: the run folder's files; ``run``: a run driven into its folder; ``sweep``: a
  grid of runs.
"""
