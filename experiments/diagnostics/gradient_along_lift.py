"""Which way does PPO's gradient point along the lift, and which way does the return?  (no training)

From a run's checkpoint, episodes of the exploring policy (mean + its Gaussian noise, pre-tanh sample
x = loc + std * eps) under native physics.  Along the joint-space direction that raises the TCP,
u = (J_z * scale) / |J_z * scale| at each step, the score s_t = (x_t - loc_t) . u / std^2 is the gradient of
log pi(x_t) with respect to a shift of the mean along u.  Per episode, over the steps where the residual acts
(segment B), sum_t A_t s_t is a policy-gradient estimate of d(return)/d(shift) with advantages A_t from

* GAE as Brax's PPO computes it (its gamma; lambda 0.95 in windows of ``unroll_length`` steps, each
  bootstrapped with the critic at the window's end: what the training used), and with other lambdas/windows;
* ``mc``: the Monte-Carlo return to the episode's end minus the critic's V(s_t) (unbiased whatever the critic);
* the same with gamma^t weights, an estimate of the derivative of the return from t = 0;

and, as the ground truth for the last, the finite difference of the discounted return from t = 0 between
the mean shifted by +delta u and by -delta u in B, on the same episodes and the same noise (common random numbers).
Means over episodes with their standard errors, in scaled reward units (reward_scaling, as the critic).

    python scripts/diagnostics/gradient_along_lift.py RUN STEP [episodes] [delta]   # default 256, 0.1

Output (stdout): committed as experiments/diagnostics/gradient_along_lift_<run>.txt.
"""

import crane_mjx  # noqa: F401  (XLA flags before JAX)

# isort: split
import pathlib
import shlex
import sys

import jax
import jax.numpy as jnp
import numpy as np

from crane_mjx.fields import replace
from crane_mjx.learn import checkpoint
from crane_mjx.learn._brax import ppo_losses
from crane_mjx.learn.policy import build_networks, param_template
from crane_mjx.learn.wrappers import critic_observation
from crane_mjx.provenance import environment_info, git_commit
from crane_mjx.sim.env import CraneLiftEnv
from crane_mjx.sim.model import tcp_jacobian

run = pathlib.Path(sys.argv[1])
step = int(sys.argv[2])
episodes = int(sys.argv[3]) if len(sys.argv) > 3 else 256
delta = float(sys.argv[4]) if len(sys.argv) > 4 else 0.1
cfg = checkpoint.read_config(run)
env = CraneLiftEnv(replace(cfg.env, backend="native"))
p = cfg.ppo
nets = build_networks(cfg)
(normalizer, policy_params, value_params), _ = checkpoint.restore(run, step, param_template(nets, p.network))
scale = jnp.asarray(cfg.env.residual.scale)
T = cfg.env.termination.episode_steps
print(f"`python {shlex.join(sys.argv)}` at commit {git_commit()}")
print(f"{environment_info()}")
print(
    f"run {run} step {step:,d}: residual {cfg.env.residual.space}, gamma {p.discounting}, lambda {p.gae_lambda}, "
    f"unroll {p.unroll_length}, reward scaling {p.reward_scaling}; {episodes} episodes (seed 0), delta {delta}"
)


def network_input(s):
    """The networks' observation as the training wrapper builds it (wrappers.wrap_for_brax_training)."""
    net = p.network
    if not net.dict_observation:
        return s.obs
    obs = {"state": s.obs}
    if net.critic_input:
        obs["privileged_state"] = critic_observation(env, net, s)
    if net.gate_policy:
        obs["residual_active"] = jax.vmap(env.residual_active_next)(s.task).astype(jnp.float32)[:, None]
    return obs


def up_direction(state):
    q = state.data.qpos[env.model.crane_qpos]
    u = tcp_jacobian(env.model, q)[2] * scale
    return u / jnp.linalg.norm(u), jnp.linalg.norm(u)


@jax.jit
def rollout(shift):
    keys = jax.random.split(jax.random.PRNGKey(0), episodes + 1)
    state = jax.vmap(env.reset)(keys[1:])
    noise_key = keys[0]

    def body(carry, t):
        s, alive = carry
        obs = network_input(s)
        logits = nets.policy_network.apply(normalizer, policy_params, obs)
        dist = nets.parametric_action_distribution.create_dist(logits)
        loc, std = dist.loc, dist.scale
        u, u_norm = jax.vmap(up_direction)(s)
        eps = jax.random.normal(jax.random.fold_in(noise_key, t), loc.shape)
        x = loc + std * eps
        value = nets.value_network.apply(normalizer, value_params, obs)
        nxt = jax.vmap(env.step)(s, jnp.tanh(x + shift * u))
        applied = nxt.metrics["residual_applied"]
        # the env steps on after an episode ended: the steps after its end are masked (absorbing, reward 0)
        rec = {
            "score": jnp.sum((x - loc) * u, axis=-1) / jnp.mean(std, axis=-1) ** 2,
            "value": value * alive,
            "reward": nxt.reward * alive,
            "applied": applied * alive,
            "done": nxt.done.astype(jnp.float32) * alive,
            "alive": alive,
            "u_norm": u_norm,
            "std": jnp.mean(std, axis=-1),
        }
        # x + shift * u only where the residual acts (elsewhere the env ignores the action)
        return (nxt, alive * (1.0 - nxt.done.astype(jnp.float32))), rec

    (_, _), rec = jax.lax.scan(body, (state, jnp.ones(episodes)), jnp.arange(T))
    return rec


def discounted_return(rec):
    g = p.discounting ** np.arange(T)[:, None]
    return np.sum(g * p.reward_scaling * rec["reward"], axis=0)


def gae(rec, window, lam):
    r = p.reward_scaling * rec["reward"]
    v, done = rec["value"], rec["done"]
    adv = np.zeros_like(r)
    for start in range(0, T, window):
        end = min(start + window, T)
        boot = v[end] if end < T else np.zeros(episodes)
        term = np.maximum(done[start:end], 1.0 - rec["alive"][start:end])
        _, a = ppo_losses.compute_gae(
            truncation=jnp.zeros_like(term),
            termination=jnp.asarray(term),
            rewards=jnp.asarray(r[start:end]),
            values=jnp.asarray(v[start:end]),
            bootstrap_value=jnp.asarray(boot),
            lambda_=lam,
            discount=p.discounting,
        )
        adv[start:end] = np.asarray(a)
    return adv


def window_parts(rec, window):
    """lambda = 1 in windows of ``window`` steps split into its two parts: the discounted rewards from t to the
    window's end, and the critic's gamma^(end - t) V(s_end) - V(s_t) (V(s_t) does not depend on a_t: it only
    takes variance out of the critic's part)."""
    r = p.reward_scaling * rec["reward"]
    v = rec["value"]
    rewards_part, critic_part = np.zeros_like(r), np.zeros_like(r)
    for start in range(0, T, window):
        end = min(start + window, T)
        boot = v[end] if end < T else np.zeros(episodes)
        acc = np.zeros(episodes)
        for t in range(end - 1, start - 1, -1):
            acc = r[t] + p.discounting * acc * (1.0 - rec["done"][t])
            rewards_part[t] = acc
            survive = np.prod(1.0 - rec["done"][t:end], axis=0)
            critic_part[t] = p.discounting ** (end - t) * survive * boot - v[t]
    return rewards_part, critic_part


def monte_carlo(rec):
    r = p.reward_scaling * rec["reward"]
    g = np.zeros_like(r)
    acc = np.zeros(episodes)
    for t in range(T - 1, -1, -1):
        acc = r[t] + p.discounting * acc * (1.0 - rec["done"][t])
        g[t] = acc
    return g - rec["value"]


def mean_se(x):
    return f"{np.mean(x):+9.2f} ± {np.std(x) / np.sqrt(len(x)):6.2f}"


base = jax.device_get(rollout(jnp.float32(0.0)))
mask = base["applied"]
print(
    f"residual steps per episode {np.mean(mask.sum(0)):.0f}; policy std {np.mean(base['std'][mask > 0]):.3f}; "
    f"|J_z * scale| {1e3 * np.mean(base['u_norm'][mask > 0]):.1f} mm/s per action unit (shift {delta} = "
    f"{1e3 * delta * np.mean(base['u_norm'][mask > 0]):.1f} mm/s up)"
)
window, lam = p.unroll_length, p.gae_lambda
rewards_part, critic_part = window_parts(base, window)
mc = monte_carlo(base)
advantages = {
    f"gae (lambda {lam}, windows of {window}; the training's)": gae(base, window, lam),
    f"gae (lambda {lam}, whole episode)": gae(base, T, lam),
    "gae (lambda 0.99, windows of 80)": gae(base, 80, 0.99),
    "gae (lambda 1, windows of 80)": gae(base, 80, 1.0),
    f"gae (lambda 1, windows of {window})": rewards_part + critic_part,
    f"  of which the rewards inside the window of {window}": rewards_part,
    "  of which the critic: gamma^n V(window's end) - V(s_t)": critic_part,
    "mc (return to the end - V)": mc,
    "mc with gamma^t weights (d return from t = 0)": p.discounting ** np.arange(T)[:, None] * mc,
}
print("\nPG estimate along the lift, per episode (sum over B steps of A_t s_t):")
for name, adv in advantages.items():
    print(f"  {name:56s} {mean_se(np.sum(mask * adv * base['score'], axis=0))}")
plus, minus = jax.device_get(rollout(jnp.float32(delta))), jax.device_get(rollout(jnp.float32(-delta)))
fd = (discounted_return(plus) - discounted_return(minus)) / (2 * delta)
print(f"  {'finite difference of the return from t = 0 (ground truth)':56s} {mean_se(fd)}")
for name, rec in (("-delta", minus), ("0", base), ("+delta", plus)):
    print(f"  shift {name:6s}: discounted return {mean_se(discounted_return(rec))}")
