"""Where the TCP and the hook are, relative to their references, at the last step of segment B.

    python scripts/diagnostics/end_of_b_offsets.py [preset] [episodes]   # default tracking_antiswing 64

Prints, for successful and failed episodes separately, the mean and std of the offsets of the hook
crook centre from its target (the B end point moved down by the hook depth) and of the TCP from the B
end point, split into along the insertion, lateral and vertical; the steps spent in B; and the swing
angle (rad).  Evidence behind RewardConfig.cross_track (output: experiments/diagnostics/end_of_b_offsets.txt).
"""

import crane_mjx  # noqa: F401  (XLA flags before JAX)

# isort: split
import sys

import numpy as np

from crane_mjx.provenance import environment_info
from crane_mjx.sim.config import PRESETS
from crane_mjx.sim.env import CraneLiftEnv
from crane_mjx.study.runner import run_episodes

preset = sys.argv[1] if len(sys.argv) > 1 else "tracking_antiswing"
n = int(sys.argv[2]) if len(sys.argv) > 2 else 64
env = CraneLiftEnv(PRESETS[preset]())
batch = run_episodes(env, seed=0, num_episodes=n, progress=False)
tr = batch.traces
hook_depth = env.model.hook_depth
rows, ok = [], []
for i in range(n):
    in_b = np.where(tr["segment"][:, i] == 1)[0]
    if len(in_b) == 0:
        continue
    i0, i1 = in_b[0], in_b[-1]
    along = tr["ref"][i1, i] - tr["ref"][i0, i]
    along[2] = 0.0
    along /= np.linalg.norm(along) + 1e-9
    lateral = np.array([-along[1], along[0], 0.0])
    e_hook = tr["hook"][i1, i] - (tr["ref"][i1, i] - np.array([0.0, 0.0, hook_depth]))
    e_tcp = tr["tcp"][i1, i] - tr["ref"][i1, i]
    rows.append(
        (
            e_hook @ along,
            e_hook @ lateral,
            e_hook[2],
            e_tcp @ along,
            e_tcp @ lateral,
            e_tcp[2],
            i1 - i0 + 1,
            tr["swing_angle"][i1, i],
        )
    )
    ok.append(batch.success[i])
rows, ok = np.array(rows), np.array(ok)
print(f"preset {preset}, {n} episodes, seed 0, scale {env.cfg.randomization.scale_range}; {environment_info()}")
print(f"success {ok.mean():.3f} ({ok.sum()} of {len(ok)} that reached B)")
names = [
    "hook_along_m",
    "hook_lateral_m",
    "hook_z_m",
    "tcp_along_m",
    "tcp_lateral_m",
    "tcp_z_m",
    "steps_in_B",
    "swing_rad",
]
for j, name in enumerate(names):
    print(
        f"{name:15s} success mean {rows[ok, j].mean():+.4f} std {rows[ok, j].std():.4f} | "
        f"failure mean {rows[~ok, j].mean():+.4f} std {rows[~ok, j].std():.4f}"
    )
