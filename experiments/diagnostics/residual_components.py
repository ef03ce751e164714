"""Which components of the trained TCP-space residual do the work, and which make it lopsided?

The full-system policy lifts 99.3 % of the study's left containers but 88.0 % of the right ones (nominal:
78.7 / 79.3 %).  Its action is a world-frame TCP velocity (x, y, z).  This reruns the 300 study episodes
(seed 0, scale 0.5-1.5, 150 left then 150 right) with the policy's output masked to chosen components:

    python scripts/diagnostics/residual_components.py [policy dir] [episodes]   # default the committed policy, 300

Masks: xyz (the policy as trained), z only, xy only.  Output (stdout): committed as
experiments/diagnostics/residual_components.txt.
"""

import crane_mjx  # noqa: F401  (XLA flags before JAX)

# isort: split
import sys

import jax.numpy as jnp

from crane_mjx.learn import policy as policy_lib
from crane_mjx.provenance import environment_info
from crane_mjx.sim.env import CraneLiftEnv
from crane_mjx.study.conditions import eval_env_config
from crane_mjx.study.runner import run_episodes

path = sys.argv[1] if len(sys.argv) > 1 else "experiments/policies/tracking_antiswing_rrl"
n = int(sys.argv[2]) if len(sys.argv) > 2 else 300
pi = policy_lib.load(path)
assert pi.env_config.residual.space == "tcp", "the masks are for a TCP-space residual"
env = CraneLiftEnv(eval_env_config(pi))
print(f"policy {path} step {pi.step:,d}, {n} episodes, seed 0, scale (0.5, 1.5); {environment_info()}")
for name, mask in (("xyz", (1.0, 1.0, 1.0)), ("z", (0.0, 0.0, 1.0)), ("xy", (1.0, 1.0, 0.0))):
    m = jnp.asarray(mask)
    batch = run_episodes(
        env, seed=0, num_episodes=n, policy=lambda obs, m=m: pi.fn(obs) * m, progress=False, batch_size=min(n, 150)
    )
    s, left = batch.success, batch.side > 0
    print(
        f"residual {name:>3}: success {s.mean():.3f} ({s.sum()}/{n}); left {s[left].mean():.3f}, "
        f"right {s[~left].mean():.3f}",
        flush=True,
    )
