"""Do the training episodes' statistics measure the policy that the evaluations measure?

The training log's "training episodes" (Brax's EpisodeMetricsLogger: the last 100 episodes that finished in the
training envs) stayed high in runs whose every evaluation collapsed (e13s0 at 20.48M: 76 % against 31.2 %).
This replays one checkpoint outside Brax in the training's own wrapper (``wrap_for_brax_training``: the pooled
auto-reset, the gated policy's observation), with Brax's policy drawn as in training (``deterministic=False``,
one key per step for the batch) and, for comparison, its mean, for ``steps`` control steps of ``envs`` envs,
and splits the finished episodes by their order in their env (first, later) and by how they ended:

    python scripts/diagnostics/training_episode_stats.py RUN STEP [ENVS] [STEPS]   # default 256 envs, 3,900 steps

"later" counts only episodes that began at least one episode length before the end, so every one of them has
finished (no bias towards short episodes); "finished in the last W steps" and "the last 100 to finish" are what a
logger of recently finished episodes sees (rate-weighted: a short episode is counted more often per unit time; and
with every env started at step 0, the episodes that run to the time limit end together, in waves).  Physics: the
run's env config under native MuJoCo C.  Output (stdout): committed as
experiments/diagnostics/training_episode_stats.txt.
"""

import crane_mjx  # noqa: F401  (XLA flags before JAX)

# isort: split
import pathlib
import shlex
import sys

import jax
import numpy as np

from crane_mjx.fields import replace
from crane_mjx.learn import checkpoint
from crane_mjx.learn._brax import ppo_networks
from crane_mjx.learn.policy import build_networks, param_template
from crane_mjx.learn.wrappers import wrap_for_brax_training
from crane_mjx.provenance import environment_info, git_commit
from crane_mjx.sim.env import CraneLiftEnv

if len(sys.argv) < 3:
    sys.exit("usage: training_episode_stats.py RUN STEP [ENVS] [STEPS]")
run, step = pathlib.Path(sys.argv[1]), int(sys.argv[2])
num_envs = int(sys.argv[3]) if len(sys.argv) > 3 else 256
steps = int(sys.argv[4]) if len(sys.argv) > 4 else 3900
CHUNK = 100
steps = -(-steps // CHUNK) * CHUNK

cfg = checkpoint.read_config(run)
env_cfg = replace(cfg.env, backend="native")
episode_steps = env_cfg.termination.episode_steps
nets = build_networks(cfg)
params, _ = checkpoint.restore(run, step, param_template(nets, cfg.ppo.network))
env = wrap_for_brax_training(CraneLiftEnv(env_cfg), network=cfg.ppo.network)
make_policy = ppo_networks.make_inference_fn(nets)
print(f"`python {shlex.join(sys.argv)}` at commit {git_commit()}")
print(environment_info())
print(
    f"run {run}, step {step:,d} ({cfg.variant}); training wrapper, {num_envs} envs x {steps:,d} control steps "
    f"(an episode is at most {episode_steps:,d})"
)


def replay(deterministic: bool, seed: int = 0) -> dict:
    policy = make_policy((params[0], params[1]), deterministic=deterministic)

    @jax.jit
    def chunk(state, key):
        def one(s, k):
            action, _ = policy(s.obs, k)
            s = env.step(s, action)
            em = s.info["episode_metrics"]
            out = {
                "done": s.info["episode_done"],
                "success": em["success_at_done"],
                "length": em["length"],
                "vz": em["residual_tcp_vz"],
                "applied": em["residual_applied"],
                "failure": 1.0 - s.info["truncation"],
            }
            return s, out

        return jax.lax.scan(one, state, jax.random.split(key, CHUNK))

    key = jax.random.PRNGKey(seed)
    state = env.reset(jax.random.split(jax.random.fold_in(key, 1), num_envs))
    outs = []
    for i in range(steps // CHUNK):
        state, out = chunk(state, jax.random.fold_in(key, 100 + i))
        outs.append(jax.device_get(out))
    return {k: np.concatenate([o[k] for o in outs]) for k in outs[0]}  # (steps, envs)


def episodes(rec: dict) -> dict:
    """Per finished episode: env, order in its env, end step, start step, success, length, vz, early end."""
    t, e = np.nonzero(rec["done"] > 0.5)
    order = np.argsort(e * steps + t, kind="stable")
    t, e = t[order], e[order]
    k = np.zeros_like(t)
    for i in range(1, len(t)):
        k[i] = k[i - 1] + 1 if e[i] == e[i - 1] else 0
    length = rec["length"][t, e]
    applied = rec["applied"][t, e]
    return {
        "env": e,
        "k": k,
        "end": t,
        "start": t + 1 - length,
        "success": rec["success"][t, e],
        "length": length,
        "vz": 1000 * rec["vz"][t, e] / np.maximum(applied, 1.0),
        "early": (length < episode_steps) & (rec["failure"][t, e] > 0.5),
    }


def last_finished(ep: dict, t: int, n: int = 100) -> np.ndarray:
    """Mask of the last ``n`` episodes to finish at or before step ``t`` (what a buffer of the last finished
    episodes holds then; ties in the order of their envs, as Brax flattens a batch)."""
    before = np.nonzero(ep["end"] < t)[0]
    pick = before[np.lexsort((ep["env"][before], ep["end"][before]))][-n:]
    mask = np.zeros(len(ep["end"]), bool)
    mask[pick] = True
    return mask


def line(name: str, ep: dict, mask: np.ndarray) -> str:
    n = int(mask.sum())
    if n == 0:
        return f"  {name:<44s} none"
    s = ep["success"][mask]
    return (
        f"  {name:<44s} n {n:5d}  success {100 * s.mean():5.1f} %  length {ep['length'][mask].mean():6.0f}  "
        f"ended early {100 * ep['early'][mask].mean():5.1f} %  vz {ep['vz'][mask].mean():+6.1f} mm/s"
    )


for deterministic in (False, True):
    ep = episodes(replay(deterministic))
    print(f"\n{'mean (deterministic)' if deterministic else 'sampled, as in training'}:")
    print(line("first episode of each env", ep, ep["k"] == 0))
    complete = (ep["k"] >= 1) & (ep["start"] <= steps - episode_steps - 1)
    print(line("later episodes (all finished)", ep, complete))
    for w in (80, 400):
        print(line(f"finished in the last {w} steps", ep, ep["end"] >= steps - w))
    print(line("the last 100 to finish", ep, last_finished(ep, steps)))
    series = []
    for t in range(episode_steps, steps + 1, 100):
        m = last_finished(ep, t)
        series.append(f"{t}: {100 * ep['success'][m].mean():.0f}" if m.any() else f"{t}: -")
    print("  the last 100 to finish by step t (t: success %): " + ", ".join(series))
    print(line("later episodes that ended early (failures)", ep, complete & ep["early"]))
    print(line("later episodes that ran to the time limit", ep, complete & ~ep["early"]))
