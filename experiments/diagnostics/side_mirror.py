"""Is the simulated task left/right symmetric, and how asymmetric is a trained policy?  No training.

    python scripts/diagnostics/side_mirror.py [--episodes 8] [--policy RUN --checkpoint STEP]

Output (stdout): committed as experiments/diagnostics/side_mirror.txt.

Physics: episodes whose right-side start is the exact mirror of a left-side one (the same key, the TCP start
offset and the container's yaw perturbation set to zero so that ``reset_side`` mirrors every draw; the
randomised parameters are the same draws on both sides), run under native physics with the nominal
controllers (tracking only, tracking + anti-swing) and, with ``--policy``, with the policy.  Per pair: the
largest |obs_right - mirror(obs_left)| over the steps both episodes run, per observation group, at a few
times, and both episodes' outcomes.  If the task is symmetric the streams agree to float rounding until the
chaotic parts (the swinging unit in contact with the container) amplify it; ``crane_mjx.sim.symmetry`` says
which entries the mirror negates.

Policy: on the states of the policy's own left and right episodes, how far its action is from the action its
mirror image would take, |pi(o) - M pi(M o)|, against |pi(o)| (an equivariant policy has 0).
"""

import crane_mjx  # noqa: F401  (XLA flags before JAX)

# isort: split
import argparse
import shlex
import sys

import jax
import jax.numpy as jnp
import numpy as np

from crane_mjx.provenance import environment_info, git_commit
from crane_mjx.sim.env import CraneLiftEnv
from crane_mjx.sim.observations import LAYOUT
from crane_mjx.sim.symmetry import mirror_action, mirror_observation, mirrored_start_config
from crane_mjx.study.conditions import eval_env_config, load_policy

TIMES = (1, 50, 200, 500, 800, 1100, 1299)  # control steps at which the deviation is printed


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=8, help="mirrored pairs per controller (default 8)")
    p.add_argument("--policy", default=None, help="a run folder or export (optional)")
    p.add_argument("--checkpoint", default="best")
    return p.parse_args(argv)


def rollout(env, act, episodes: int):
    """obs (T, 2n, 78) and alive (T, 2n), success and length (2n,): n left episodes, then their n mirrors."""
    keys = jax.vmap(lambda i: jax.random.fold_in(jax.random.PRNGKey(0), i))(jnp.arange(episodes))
    keys = jnp.concatenate([keys, keys])
    sides = jnp.concatenate([jnp.ones(episodes), -jnp.ones(episodes)])
    state = jax.jit(jax.vmap(env.reset_side))(keys, sides)

    @jax.jit
    def run(state):
        def body(carry, _):
            s, alive, success, length = carry
            nxt = jax.vmap(env.step)(s, act(s.obs))
            success = jnp.where(alive, nxt.metrics["success"] > 0, success)  # sticky; frozen at the first done
            length = length + alive
            return (nxt, alive & ~nxt.done.astype(bool), success, length), (s.obs, alive)

        n = sides.shape[0]
        init = (state, jnp.ones(n, bool), jnp.zeros(n, bool), jnp.zeros(n, jnp.int32))
        steps = env.cfg.termination.episode_steps
        (_, _, success, length), (obs, alive_t) = jax.lax.scan(body, init, None, length=steps)
        return obs, alive_t, success, length

    return jax.device_get(run(state))


def report_pairs(name, obs, alive, success, length, n):
    left, right = obs[:, :n], obs[:, n:]
    both = alive[:, :n] & alive[:, n:]
    dev = np.abs(right - np.asarray(mirror_observation(left)))  # (T, n, 78)
    print(f"\n== {name}: {n} mirrored pairs (left episode i, right episode i = its mirror)")
    print("largest |obs_right - mirror(obs_left)| over the pairs still running, per group, at control step t:")
    groups = ("crane_q", "crane_qd", "unit_q", "unit_qd", "ref_rel")
    print(f"{'t':>6} {'pairs':>5} " + " ".join(f"{g:>10}" for g in groups))
    for t in TIMES:
        if t >= obs.shape[0]:
            continue
        on = both[t]
        row = [np.max(dev[t, on, LAYOUT[g][0] : LAYOUT[g][1]]) if on.any() else np.nan for g in groups]
        print(f"{t:>6} {int(on.sum()):>5} " + " ".join(f"{v:10.2e}" for v in row))
    agree = int(np.sum(success[:n] == success[n:]))
    print(
        f"success left {int(success[:n].sum())}/{n}, right {int(success[n:].sum())}/{n}; same outcome in {agree}/{n} "
        f"pairs; episode lengths left {length[:n].tolist()} right {length[n:].tolist()}"
    )


def policy_asymmetry(name, pi, obs, alive, space):
    o = obs[alive]  # every state of the episodes, both sides
    a = np.asarray(pi(jnp.asarray(o)))
    m = np.asarray(mirror_action(pi(mirror_observation(jnp.asarray(o), space)), space))
    gap = np.abs(a - m)
    print(
        f"\n== {name}: |pi(o) - M pi(M o)| on {o.shape[0]:,d} states of its own episodes (per action component; "
        f"an equivariant policy has 0)"
    )
    print("  mean |pi(o)|          " + " ".join(f"{v:6.3f}" for v in np.abs(a).mean(0)))
    print("  mean |pi(o)-M pi(Mo)| " + " ".join(f"{v:6.3f}" for v in gap.mean(0)))


def main(argv=None):
    args = parse_args(argv)
    print(f"`python {shlex.join(sys.argv)}` at commit {git_commit()}\n{environment_info()}")
    n = args.episodes
    zero = lambda obs: jnp.zeros(obs.shape[:-1] + (7,))  # noqa: E731  (the nominal controller: zero residual)
    for antiswing in (False, True):
        cfg = mirrored_start_config(eval_env_config(None, antiswing, backend="native"))
        env = CraneLiftEnv(cfg)
        report_pairs(f"nominal, tracking{' + anti-swing' if antiswing else ' only'}", *rollout(env, zero, n), n)
    if args.policy is not None:
        pi = load_policy(args.policy, args.checkpoint)
        space = pi.env_config.residual.space
        env = CraneLiftEnv(mirrored_start_config(eval_env_config(pi, None, backend="native")))
        obs, alive, success, length = rollout(env, pi.fn, n)
        report_pairs(f"policy {args.policy} at {pi.step:,d}", obs, alive, success, length, n)
        policy_asymmetry(f"policy {args.policy} at {pi.step:,d}", pi.fn, obs, alive, space)
    return 0


if __name__ == "__main__":
    sys.exit(main())
