"""Write a gradient-ascent run's current policy (its last iterate, from the checkpoint)
beside the best one that the run keeps in ``policy.npz``.

    python benchmarks/current_policy.py RUN_FOLDER OUT.npz

The run's best policy is the one whose training estimate had the fewest steps per goal;
on a world set those estimates are noisy, so the last iterate can be the better policy.
Choose between them on held-apart worlds (``benchmarks/robust.py --validation``).
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from shapeform.learn import rundir
from shapeform.policy import load_policy, save_policy


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path)
    p.add_argument("out", type=Path)
    args = p.parse_args(argv)
    best = load_policy(args.run / rundir.POLICY)
    arrays = rundir.read_checkpoint(args.run)
    if arrays is None or "learner_theta" not in arrays:
        raise SystemExit(f"{args.run}: no gradient-ascent checkpoint")
    theta = np.asarray(arrays["learner_theta"], dtype=np.float64)
    if theta.shape[0] == 1 and best.n_agents > 1:
        theta = np.repeat(theta, best.n_agents, axis=0)
    save_policy(args.out, dataclasses.replace(best, theta=theta))
    print(f"wrote {args.out}: iteration {int(arrays['run_iteration'])} of {args.run}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
