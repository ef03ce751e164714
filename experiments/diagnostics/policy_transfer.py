"""Does the full-system residual policy help the nominal controller *without* anti-swing?

The tracking + anti-swing + RRL policy learned a ~35 mm/s upward TCP residual in segment B; a hand-written
5 cm/s lift in B takes tracking-only from 56 to 97 % (lift_bias_residual.txt).  This runs that policy,
unchanged, on the tracking-only nominal controller (preset tracking_rrl with the policy's residual
settings), on the 300 study episodes (seed 0, scale 0.5-1.5, 150 left then 150 right):

    python scripts/diagnostics/policy_transfer.py [policy dir] [episodes]   # default the committed policy, 300

Nominal tracking-only on the same episodes: 150/300 (experiments/results/tracking__scale_0.5_1.5.json).
If it helps, the policy is a starting point for training tracking + RRL (train --init-from).
Output (stdout): committed as experiments/diagnostics/policy_transfer.txt.
"""

import crane_mjx  # noqa: F401  (XLA flags before JAX)

# isort: split
import sys

from crane_mjx.fields import replace
from crane_mjx.learn import policy as policy_lib
from crane_mjx.provenance import environment_info
from crane_mjx.sim.config import PRESETS, validate
from crane_mjx.sim.env import CraneLiftEnv
from crane_mjx.study.runner import run_episodes

path = sys.argv[1] if len(sys.argv) > 1 else "experiments/policies/tracking_antiswing_rrl"
n = int(sys.argv[2]) if len(sys.argv) > 2 else 300
pi = policy_lib.load(path)
cfg = validate(replace(PRESETS["tracking_rrl"](), residual=pi.env_config.residual))
env = CraneLiftEnv(cfg)
print(
    f"policy {path} ({pi.train_config.variant}, step {pi.step:,d}) on the tracking-only nominal controller, "
    f"{n} episodes, seed 0, scale {cfg.randomization.scale_range}; {environment_info()}"
)
batch = run_episodes(env, seed=0, num_episodes=n, policy=pi.fn, progress=False, batch_size=min(n, 150))
s, left = batch.success, batch.side > 0
print(f"success {s.mean():.3f} ({s.sum()}/{n}); left {s[left].mean():.3f}, right {s[~left].mean():.3f}", flush=True)
