"""Does the policy mean walk along the critic's slope in the previous-action slot? (no training)

The observation holds the previous action (the slot ``prev_action``, 7 values), which during training is the
*sampled* action.  The TD error delta_t = r_t + gamma V(s_{t+1}) - V(s_t) then contains gamma k . a_t with
k = dV/d(prev-action slot) at s_{t+1}, a term that depends on the sampled action through the critic alone, and
PPO's gradient on the policy mean, E[eps_t A_t] / sigma^2, picks up gamma k: the mean is pulled along k whatever
the action's real effect.  This reads, for each pair of consecutive checkpoints of a run, on the states of
nominal episodes (zero residual, the run's env config, native physics):

* k: the critic's input gradient in the previous-action slot, per unit of action, mean over the states of a
  segment (at the earlier checkpoint);
* dmu: the change of the policy mean between the two checkpoints, mean over the same states;
* their cosine, and k's and dmu's norms; and what k means as an upward TCP velocity ((J @ scale * k)_z per
  unit norm) next to the policy mean's own vz;
* at each checkpoint, the policy's gain on its own previous action, d(mean)/d(prev-action slot) (7 x 7, mean
  over the segment's states): its mean diagonal and spectral radius.

    python scripts/diagnostics/critic_prev_action_pull.py RUN [episodes]   # default 16 (8 left, 8 right)

Output (stdout): committed as experiments/diagnostics/critic_prev_action_pull.txt for
experiments/learning/e1_paper_rs0003 (the paper preset at reward scaling 0.003, checkpoints every 2M).
"""

import crane_mjx  # noqa: F401  (XLA flags before JAX)

# isort: split
import pathlib
import shlex
import sys

import jax
import jax.numpy as jnp
import numpy as np
from nominal_states import nominal_states  # this folder's helper (the script's folder is on sys.path)

from crane_mjx.fields import replace
from crane_mjx.learn import checkpoint
from crane_mjx.learn.policy import build_networks, param_template
from crane_mjx.provenance import environment_info, git_commit
from crane_mjx.sim.env import CraneLiftEnv
from crane_mjx.sim.observations import LAYOUT

SEGMENTS = ("A", "B", "C")

run = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else pathlib.Path("experiments/learning/e1_paper_rs0003")
episodes = int(sys.argv[2]) if len(sys.argv) > 2 else 16
cfg = checkpoint.read_config(run)
env = CraneLiftEnv(replace(cfg.env, backend="native"))
nets = build_networks(cfg)
steps = checkpoint.complete_steps(run)
print(f"`python {shlex.join(sys.argv)}` at commit {git_commit()}")
print(f"{environment_info()}")
print(f"run {run}: {cfg.variant}, residual {cfg.env.residual.space}, checkpoints {steps}")

flat = nominal_states(env, episodes)
scale = jnp.asarray(cfg.env.residual.scale)
seg = flat["segment"].astype(int)
obs = jnp.asarray(flat["obs"])
jac_z = jnp.asarray(flat["jac"])[:, 2, :]  # (n, 7): d(TCP z)/d(joint velocity)
lo, hi = LAYOUT["prev_action"]
print(
    f"{episodes} nominal episodes, {len(flat['obs']):,d} states: "
    + ", ".join(f"{n} {np.sum(seg == k):,d}" for k, n in enumerate(SEGMENTS))
)
template = param_template(nets, cfg.ppo.network)


def networks_at(step):
    (normalizer, policy_params, value_params), _ = checkpoint.restore(run, step, template)

    def value(o):
        return nets.value_network.apply(normalizer, value_params, o)

    def mean(o):
        logits = nets.policy_network.apply(normalizer, policy_params, o)
        return logits[0] if isinstance(logits, tuple) else logits[..., : env.action_size]  # (loc, std) or [loc, std]

    k = jax.jit(jax.vmap(jax.grad(lambda o: value(o[None])[0])))(obs)[:, lo:hi]
    # the policy's own feedback: d(mean)/d(previous-action slot), 7 x 7 per state
    gain = jax.jit(jax.vmap(jax.jacobian(lambda o: mean(o[None])[0])))(obs)[:, :, lo:hi]
    return np.asarray(k), np.asarray(jax.jit(mean)(obs)), np.asarray(gain)


def vz_mm_s(actions, mask):
    """The residual ``actions`` (n, 7) on the states ``mask`` as an upward TCP velocity, mm/s."""
    return 1e3 * np.asarray(jnp.einsum("nj,nj->n", jac_z[mask], scale * jnp.asarray(actions)))


at = {s: networks_at(s) for s in steps}
print("\n| from -> to | segment | cos(k, dmu) | |k| | |dmu| | k as vz mm/s per unit | mean vz before -> after mm/s |")
print("|---|---|---|---|---|---|---|")
for a, b in zip(steps, steps[1:]):
    k, mu_a, _ = at[a]
    _, mu_b, _ = at[b]
    for kseg, name in enumerate(SEGMENTS):
        m = seg == kseg
        kk, dmu = k[m].mean(0), (mu_b - mu_a)[m].mean(0)
        cos = float(kk @ dmu / (np.linalg.norm(kk) * np.linalg.norm(dmu) + 1e-12))
        k_dir = np.broadcast_to(kk / (np.linalg.norm(kk) + 1e-12), (int(m.sum()), kk.size))
        k_vz = vz_mm_s(k_dir, m)
        before, after = vz_mm_s(mu_a[m], m).mean(), vz_mm_s(mu_b[m], m).mean()
        print(
            f"| {a / 1e6:.1f}M -> {b / 1e6:.1f}M | {name} | {cos:+.2f} | {np.linalg.norm(kk):.3g} | "
            f"{np.linalg.norm(dmu):.3g} | {k_vz.mean():+.1f} | {before:+.1f} -> {after:+.1f} |"
        )

# The policy's feedback through its own previous action: in a deterministic rollout mu_t = g(s_t) + G mu_{t-1}
# (locally), so a gain G near 1 would integrate any bias g over the steps of a segment.
print(
    "\n| checkpoint | segment | mean diagonal of d mu / d prev-action | spectral radius of its mean | largest |entry| |"
)
print("|---|---|---|---|---|")
for step in steps:
    gain = at[step][2]
    for kseg, name in enumerate(SEGMENTS):
        g = gain[seg == kseg].mean(0)
        radius = float(np.max(np.abs(np.linalg.eigvals(g))))
        print(f"| {step / 1e6:.1f}M | {name} | {np.mean(np.diag(g)):+.3f} | {radius:.3f} | {np.max(np.abs(g)):.3f} |")
