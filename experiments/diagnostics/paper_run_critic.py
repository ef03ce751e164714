"""What the paper's formulation learned, read from its networks on a nominal rollout (no training).

The run ``experiments/training_cpu/native_paper_joint_full`` (joint-space residual every control step, 2,048
envs, the paper's network) peaked at 2.05M steps and fell below the nominal controller afterwards. This loads its
parameters at 2.05M and at 50.5M (the two checkpoints kept), runs nominal episodes of the paper's task (zero
residual, native physics, the run's own env config) and evaluates both checkpoints' networks on the states
visited, per segment A / B / C:

* the policy mean's residual as an upward TCP velocity, ``(J(q) @ (scale * a))_z`` (mm/s);
* the critic V (in the run's scaled return units, ``ppo.reward_scaling``) against the TCP height in B: the
  slope of a least-squares fit of V on the TCP's height above the active reference point, and V's change when
  the observation says the TCP is 1 cm higher relative to the reference (the three ``ref_rel`` z entries 1 cm
  lower);
* V against the previous-action slot (the 7 values of the action applied one step earlier): V's change when
  that slot holds +0.5 or -0.5 in every joint instead of 0, and the slot's share of |dV/dobs| (input gradient
  of the normalised critic), next to V's spread over the B states.

    python scripts/diagnostics/paper_run_critic.py [episodes]     # default 16 (8 left, 8 right), seed 0

Output (stdout): committed as experiments/diagnostics/paper_run_critic.txt.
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

RUN = pathlib.Path("experiments/training_cpu/native_paper_joint_full")
STEPS = (2_048_000, 50_544_640)
SEGMENTS = ("A", "B", "C")

episodes = int(sys.argv[1]) if len(sys.argv) > 1 else 16
cfg = checkpoint.read_config(RUN)
env = CraneLiftEnv(replace(cfg.env, backend="native"))
nets = build_networks(cfg)
print(f"`python {shlex.join(sys.argv)}` at commit {git_commit()}")
print(f"{environment_info()}")
print(
    f"run {RUN}: {cfg.variant}, residual {cfg.env.residual.space} every step, reward_scaling {cfg.ppo.reward_scaling}"
)

# --- a nominal rollout: the states the critic and the policy are read on -----------------------------------
flat = nominal_states(env, episodes)
scale = jnp.asarray(cfg.env.residual.scale)
seg = flat["segment"].astype(int)
print(
    f"{episodes} nominal episodes, {len(flat['obs']):,d} states: A {np.sum(seg == 0):,d}, B {np.sum(seg == 1):,d}, "
    f"C {np.sum(seg == 2):,d}"
)

obs = jnp.asarray(flat["obs"])
in_b = seg == 1
lo_r, hi_r = LAYOUT["ref_rel"]
lo_a, hi_a = LAYOUT["prev_action"]
ref_z_cols = [lo_r + 2, lo_r + 5, lo_r + 8]
template = param_template(nets, cfg.ppo.network)

for step in STEPS:
    params, meta = checkpoint.restore(RUN, step, template)
    normalizer, policy_params, value_params = params
    success = meta.get("metrics", {}).get("eval/episode_success_at_done")

    def value(o, normalizer=normalizer, value_params=value_params):
        return nets.value_network.apply(normalizer, value_params, o)

    def policy_mean(o, normalizer=normalizer, policy_params=policy_params):
        logits = nets.policy_network.apply(normalizer, policy_params, o)
        loc, _ = logits if isinstance(logits, tuple) else jnp.split(logits, 2, axis=-1)
        return loc

    v = np.asarray(jax.jit(value)(obs))
    a = jax.jit(policy_mean)(obs)
    vz = np.asarray(jnp.einsum("nij,nj->ni", jnp.asarray(flat["jac"]), scale * jnp.clip(a, -1, 1))[:, 2]) * 1e3
    print(
        f"\n== step {step:,d} (eval success {100 * success:.1f} %)" if success is not None else f"\n== step {step:,d}"
    )
    print("policy mean as upward TCP velocity (mm/s), mean [5th, 95th percentile] over the segment's states:")
    for k, name in enumerate(SEGMENTS):
        x = vz[seg == k]
        print(f"  {name}: {x.mean():+7.1f} [{np.percentile(x, 5):+7.1f}, {np.percentile(x, 95):+7.1f}]")
    a_np = np.asarray(a)
    print(
        f"  policy mean |a| > 1 (outside the action box) in B: {100 * np.mean(np.abs(a_np[in_b]) > 1):.1f} % of entries"
    )

    vb = v[in_b]
    height = (flat["tcp_z"] - flat["ref_z"])[in_b]
    slope = np.polyfit(height, vb, 1)[0]
    higher = obs.at[:, ref_z_cols].add(-0.01)
    dv_high = np.asarray(jax.jit(value)(higher))[in_b] - vb
    print(f"critic V in B: mean {vb.mean():.1f}, std {vb.std():.1f} (scaled return units)")
    print(
        f"  against the TCP's height above its reference: least-squares slope {slope / 100:+.2f} per cm "
        f"(heights {100 * np.percentile(height, 5):+.1f} to {100 * np.percentile(height, 95):+.1f} cm)"
    )
    print(
        f"  TCP 1 cm higher than the reference (ref_rel z -1 cm): dV mean {dv_high.mean():+.2f}, "
        f"{100 * np.mean(dv_high < 0):.0f} % of states lower"
    )
    for fill in (0.5, -0.5):
        moved = obs.at[:, lo_a:hi_a].set(fill)
        base = obs.at[:, lo_a:hi_a].set(0.0)
        dv = np.asarray(jax.jit(value)(moved))[in_b] - np.asarray(jax.jit(value)(base))[in_b]
        print(
            f"  previous-action slot {fill:+.1f} in every joint instead of 0: dV mean {dv.mean():+.2f} "
            f"[{np.percentile(dv, 5):+.2f}, {np.percentile(dv, 95):+.2f}]"
        )
    grad = np.abs(np.asarray(jax.jit(jax.vmap(jax.grad(lambda o: value(o[None])[0])))(obs[in_b])))
    share = grad[:, lo_a:hi_a].sum(1) / grad.sum(1)
    print(
        f"  the previous-action slot's share of |dV/dobs| (raw observation units): {100 * share.mean():.1f} % "
        f"(7 of 78 inputs)"
    )
