# l25: a finals checkpoint's pool tables as policy files (for screens)
import sys
import numpy as np
from shapeform.policy import load_policy, save_policy
folder, out = sys.argv[1], sys.argv[2]
pol = load_policy(f"{folder}/policy.npz")
with np.load(f"{folder}/checkpoint.npz", allow_pickle=False) as z:
    pool = z["learner_finals_pool"].copy()
for k, th in enumerate(pool):
    save_policy(f"{out}{k+1}.npz", pol.__class__(**{**pol.__dict__, "theta": th}))
    print(k + 1, "width", float(np.max(th.max(-1) - th.min(-1))))
