"""Can the residual action space (crane joint velocities, added in segment B) express the fix that
insertion_height.py found?  A hand-written residual, no learning: in B, add the joint velocities that
move the TCP straight up at ``v`` m/s (J^+ [0, 0, v], J the TCP Jacobian at the observed joint
positions), divided by the residual scale and clipped to [-1, 1] like a policy's output.

    python scripts/diagnostics/lift_bias_residual.py [episodes] [v in m/s ...]   # default 64, 0.002 0.005 0.01
    VARIANT=tracking_rrl python scripts/diagnostics/lift_bias_residual.py ...     # the no-anti-swing variant

If success rises towards the +1 cm insertion-height result, the residual can express the correction
and PPO just has not found it yet; if not, the nominal loop (admittance with integral action) cancels
a biased residual.  Output (stdout): committed as experiments/diagnostics/lift_bias_residual.txt.
"""

import crane_mjx  # noqa: F401  (XLA flags before JAX)

# isort: split
import os
import sys

import jax

from crane_mjx.provenance import environment_info
from crane_mjx.sim.config import PRESETS
from crane_mjx.sim.env import CraneLiftEnv
from crane_mjx.sim.scripted import lift_bias
from crane_mjx.study.runner import run_episodes

n = int(sys.argv[1]) if len(sys.argv) > 1 else 64
speeds = [float(x) for x in sys.argv[2:]] or [0.002, 0.005, 0.01]
variant = os.environ.get("VARIANT", "tracking_antiswing_rrl")
env = CraneLiftEnv(PRESETS[variant]())
print(f"preset {variant} (residual in B only), {n} episodes, seed 0, scale (0.5, 1.5); {environment_info()}")
for v in speeds:
    batch = run_episodes(env, seed=0, num_episodes=n, policy=jax.vmap(lift_bias(env, v)), progress=False)
    print(
        f"upward TCP residual {v:.3f} m/s in B: success {batch.success.mean():.3f} ({batch.success.sum()}/{n})",
        flush=True,
    )
