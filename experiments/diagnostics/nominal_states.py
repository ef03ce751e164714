"""The states of nominal episodes (zero residual) that the network diagnostics read their networks on: one
helper for ``paper_run_critic.py`` and ``critic_prev_action_pull.py``.  Not a script of its own."""

import jax
import jax.numpy as jnp
import numpy as np

from crane_mjx.sim.model import tcp_jacobian
from crane_mjx.sim.observations import LAYOUT


def nominal_states(env, episodes: int) -> dict[str, np.ndarray]:
    """``episodes`` nominal episodes (the first half left, the rest right, seed 0) of ``env`` over its time
    limit: per state before each step taken while the episode ran, the observation, the TCP Jacobian, the
    segment of the step, the TCP's height and that of its active reference point (flat arrays)."""
    keys = jax.random.split(jax.random.PRNGKey(0), episodes)
    sides = jnp.where(jnp.arange(episodes) < episodes // 2, 1.0, -1.0)
    state = jax.jit(jax.vmap(env.reset_side))(keys, sides)
    zero = jnp.zeros((episodes, env.action_size))

    @jax.jit
    def rollout(state):
        def body(s, _):
            q = s.data.qpos[:, env.model.crane_qpos]
            jac = jax.vmap(lambda qi: tcp_jacobian(env.model, qi))(q)
            nxt = jax.vmap(env.step)(s, zero)
            # the segment and reference of the step about to be taken from s (the env advances first)
            rec = {
                "obs": s.obs,
                "jac": jac,
                "segment": nxt.metrics["segment"],
                "tcp_z": s.task.kin.tcp[:, 2],
                "ref_z": s.task.kin.tcp[:, 2] + s.obs[:, LAYOUT["ref_rel"][0] + 2],
                "alive": ~s.done.astype(bool),
            }
            return nxt, rec

        return jax.lax.scan(body, state, None, length=env.cfg.termination.episode_steps)[1]

    rec = jax.device_get(rollout(state))
    alive = rec["alive"].reshape(-1)
    return {k: np.asarray(v).reshape((-1,) + np.asarray(v).shape[2:])[alive] for k, v in rec.items() if k != "alive"}
