"""Headroom check: nominal success when the insertion path (segment B) is moved up or down.

    python scripts/diagnostics/insertion_height.py [episodes] [offsets in m ...]   # default 64, -0.01 0 0.01 0.02

If a few millimetres of reference offset change the nominal success a lot, a residual has an easy,
learnable correction to find (and a better-tuned nominal reference would find it too).  Output:
experiments/diagnostics/insertion_height.txt (stdout).
"""

import crane_mjx  # noqa: F401  (XLA flags before JAX)

# isort: split
import sys

from crane_mjx.fields import replace
from crane_mjx.provenance import environment_info
from crane_mjx.sim.config import PRESETS, TaskConfig
from crane_mjx.sim.env import CraneLiftEnv
from crane_mjx.study.runner import run_episodes

n = int(sys.argv[1]) if len(sys.argv) > 1 else 64
offsets = [float(x) for x in sys.argv[2:]] or [-0.01, 0.0, 0.01, 0.02]
print(f"preset tracking_antiswing, {n} episodes, seed 0, scale (0.5, 1.5); {environment_info()}")
for off in offsets:
    height = TaskConfig.hook_height_above_roof + off
    env = CraneLiftEnv(replace(PRESETS["tracking_antiswing"](), **{"task.hook_height_above_roof": height}))
    batch = run_episodes(env, seed=0, num_episodes=n, progress=False)
    print(
        f"insertion height offset {off:+.3f} m (hook_height_above_roof {height:.3f} m): "
        f"success {batch.success.mean():.3f} ({batch.success.sum()}/{n})",
        flush=True,
    )
