"""Bytes one Ray task of an estimate carries (its pickled item: the compiled task, the
table's cumulative probabilities, the direction, the chains) and a chain of 50,000 steps
returns (its sparse counts), for the first stage of each curriculum given, at its initial
shared table (docs/cluster.md):

    python docs/large-groups/cluster-example/sizes.py docs/large-groups/square64.toml \
        docs/large-groups/square100.toml > docs/large-groups/cluster-example/sizes.txt
"""
import pickle
import sys

import numpy as np

from shapeform.learn.curriculum import load_curriculum
from shapeform.learn.gpomdp import GpomdpEstimator, run_chains
from shapeform.learn.run import task_of
from shapeform.parallel import SerialExecutor
from shapeform.policy import cumulative, load_policy, softmax

for path in sys.argv[1:]:
    c = load_curriculum(path).configs("x")[0]
    task = task_of(c)
    theta = load_policy(c.gpomdp.init_policy).theta[:1]
    est = GpomdpEstimator(task, c.gpomdp.beta, 1, shared=True, executor=SerialExecutor(),
                          slack=c.goal_slack)
    probs = softmax(theta)
    cum = cumulative(probs)
    dvec = np.ascontiguousarray(theta.reshape(1, -1))
    dmean = (probs * theta).sum(axis=-1)
    item = est.pieces(cum, dvec, dmean, [((0,), 1)], 1)[0]
    long = est.pieces(cum, dvec, dmean, [((0,), 1), ((1,), 50_000)], 2)[1]
    chain = len(pickle.dumps(run_chains(long), protocol=5))
    sent = len(pickle.dumps(item, protocol=5))
    print(f"{path}: {task.n_agents} agents, world {c.world}: an estimate's task carries "
          f"{sent:,} bytes; a chain of 50,000 steps returns {chain:,} bytes")
