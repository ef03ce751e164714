"""Does the training reward prefer the residual that lifts?  Episode sums of every reward term (and the
discounted return PPO maximises) for the nominal controller (v = 0) and the hand-written upward
residual of lift_bias_residual.py, on the same episodes.

    python scripts/diagnostics/reward_of_lift_bias.py [episodes] [v in m/s ...]   # default 64, 0 0.01 0.03
    VARIANT=tracking_rrl BACKEND=native python scripts/diagnostics/reward_of_lift_bias.py ...  # no anti-swing, MuJoCo C

If the lifting residual does not earn a clearly higher discounted return, PPO is pushed elsewhere and
no amount of training will find it.  Output (stdout): committed as experiments/diagnostics/reward_of_lift_bias.txt.
"""

import crane_mjx  # noqa: F401  (XLA flags before JAX)

# isort: split
import os
import sys

import jax
import jax.numpy as jnp
import numpy as np

from crane_mjx.fields import replace
from crane_mjx.learn.ppo_config import PPOConfig
from crane_mjx.provenance import environment_info
from crane_mjx.sim import rewards
from crane_mjx.sim.config import PRESETS
from crane_mjx.sim.env import CraneLiftEnv
from crane_mjx.sim.scripted import lift_bias
from crane_mjx.study.runner import split_sides

n = int(sys.argv[1]) if len(sys.argv) > 1 else 64
speeds = [float(x) for x in sys.argv[2:]] or [0.0, 0.01, 0.03]
variant = os.environ.get("VARIANT", "tracking_antiswing_rrl")
cfg = replace(PRESETS[variant](), backend=os.environ.get("BACKEND", "mjx"))
env = CraneLiftEnv(cfg)
gamma = PPOConfig().discounting
steps = cfg.termination.episode_steps
base = jax.random.PRNGKey(0)
keys = jax.vmap(lambda i: jax.random.fold_in(base, i))(jnp.arange(n))
sides = jnp.asarray(split_sides(n, "both"))
weights = {k: getattr(cfg.reward, k) for k in rewards.TERMS}
print(f"preset {variant}, backend {cfg.backend}, {n} episodes, seed 0, scale (0.5, 1.5), gamma {gamma}")
print(environment_info())
print("reward weights:", weights)


@jax.jit
def episode_sums(v):
    act = lift_bias(env, v)
    state = jax.vmap(env.reset_side)(keys, sides)

    def one(carry, t):
        state, alive, sums, ret = carry
        state = jax.vmap(env.step)(state, jax.vmap(act)(state.obs))
        terms = {k: state.metrics[f"reward/{k}"] for k in rewards.TERMS}
        sums = {k: sums[k] + alive * terms[k] for k in terms}
        ret = ret + alive * gamma**t * state.reward
        return (state, alive * (1.0 - state.done), sums, ret), None

    init = (state, jnp.ones(n), {k: jnp.zeros(n) for k in rewards.TERMS}, jnp.zeros(n))
    (state, _, sums, ret), _ = jax.lax.scan(one, init, jnp.arange(steps, dtype=jnp.float32))
    return sums, ret, state.task.success


for v in speeds:
    sums, ret, success = jax.device_get(episode_sums(jnp.float32(v)))
    weighted = sum(weights[k] * sums[k] for k in sums)
    print(
        f"v = {v:.3f} m/s: success {np.mean(success):.3f}; discounted return {np.mean(ret):8.1f} "
        f"(± {np.std(ret) / np.sqrt(n):.1f} s.e.); undiscounted {np.mean(weighted):8.1f}; per term (unweighted "
        "episode sums): " + ", ".join(f"{k} {np.mean(sums[k]):.1f}" for k in sums),
        flush=True,
    )
