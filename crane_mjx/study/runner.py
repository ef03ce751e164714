"""Batched episode runner: vmapped reset, jitted chunks of lax.scan'ed steps, progress bar, summaries.

Every env runs the full ``episode_steps``; steps after an env's first ``done`` are masked out of
every statistic (``alive``), and its success is frozen at that instant.
"""

from __future__ import annotations

import collections
import dataclasses
import time
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from crane_mjx.sim import terminations
from crane_mjx.sim.env import CraneLiftEnv
from crane_mjx.study.metrics import success_summary

# per-step metrics kept as (T, B) traces; reward, tcp, ref and hook are added beside them
RECORDED = (
    "tracking_error",
    "tube_delta",
    "swing_angle",
    "container_height",
    "container_tilt",
    "segment",
    "residual_applied",
    "residual_tcp_vz",
)

PolicyFn = Callable[[jax.Array], jax.Array]  # obs (B, 78) -> action (B, 7); sampled: (obs, keys (B,)) -> action
NOISE_STREAM = 0x5A  # the policy's action noise of episode i at step t: fold_in(fold_in(episode key, this), t)


@dataclasses.dataclass
class EpisodeBatch:
    """Per-step traces (T, B) and per-episode summaries (B,) as numpy arrays."""

    traces: dict[str, np.ndarray]
    alive: np.ndarray  # (T, B) bool: step t belongs to the episode (before or at its first done)
    success: np.ndarray  # (B,) bool
    length: np.ndarray  # (B,) control steps until done (or the time limit)
    cause: np.ndarray  # (B,) index into terminations.TERMS (time_limit if it ran out)
    side: np.ndarray  # (B,) +1 left, -1 right
    lift_step: np.ndarray  # (B,) first step of segment C, -1 if never reached
    wall_time: float  # seconds simulating (resets + steps), compilation excluded
    compile_time: float  # seconds of ahead-of-time compilation of reset and step chunk

    @property
    def cause_names(self) -> list[str]:
        names = list(terminations.TERMS)
        return [names[i] for i in self.cause]


def split_sides(num_episodes: int, side: str) -> np.ndarray:
    """Side per episode: 'left' / 'right', or 'both' = first half left, second half right."""
    if side == "left":
        return np.ones(num_episodes, np.float32)
    if side == "right":
        return -np.ones(num_episodes, np.float32)
    half = num_episodes // 2
    return np.concatenate([np.ones(half), -np.ones(num_episodes - half)]).astype(np.float32)


def _build_chunk(
    env: CraneLiftEnv, policy: PolicyFn | None, chunk: int, record_qpos: bool = False, sampled: bool = False
):
    v_step = jax.vmap(env.step)
    names = list(terminations.TERMS)

    def act(state, noise_keys):
        if policy is None:
            return jnp.zeros((state.obs.shape[0], env.action_size))
        if sampled:  # each episode's own noise at each of its steps, whatever the batch
            return policy(state.obs, jax.vmap(jax.random.fold_in)(noise_keys, state.task.step))
        return policy(state.obs)

    def one(carry, _):
        state, alive, success, length, cause, noise_keys = carry
        action = act(state, noise_keys)
        state = v_step(state, action)
        rec = {k: state.metrics[k] for k in RECORDED}
        rec["reward"] = state.reward
        rec["tcp"] = state.task.kin.tcp
        rec["hook"] = state.task.kin.hook
        rec["lifted"] = state.metrics["success"] > 0  # sticky; at an episode's first done its success
        if record_qpos:  # the physics state, for replaying the episode into an MjData (crane_mjx.viz)
            rec["qpos"] = state.data.qpos
        active = jnp.minimum(state.task.reached + 1, env.num_points)
        rec["ref"] = jax.vmap(lambda p, a: p[a])(state.task.points, active)
        first_done = alive & state.done
        flags = jnp.stack([state.metrics[f"termination/{k}"] for k in names], axis=1)
        cause = jnp.where(first_done, jnp.argmax(flags, axis=1), cause)
        success = jnp.where(alive, state.metrics["success"] > 0, success)
        length = jnp.where(alive, state.task.step, length)
        rec["alive"] = alive
        alive = alive & ~state.done
        return (state, alive, success, length, cause, noise_keys), rec

    @jax.jit
    def run_chunk(carry):
        return jax.lax.scan(one, carry, None, length=chunk)

    return run_chunk


# compiled (reset, chunk) per (env, policy, batch, chunk), most recently used last: a sweep reuses them across
# scale groups; bounded, so that a notebook that builds env after env does not keep every executable alive.
# A policy's parameters are constants of its program, so each policy compiles its own: passed as arguments
# instead (one program per network), XLA's other arithmetic flipped a borderline episode (1 of 300 soft-group
# episodes of two full-system policies), and a study would no longer repeat its earlier runs episode by episode.
_COMPILED: collections.OrderedDict = collections.OrderedDict()
_COMPILED_MAX = 16


def _recall(key):
    """The cached entry for ``key``, now the most recently used one, or None."""
    if key not in _COMPILED:
        return None
    _COMPILED.move_to_end(key)
    return _COMPILED[key]


def _remember(key, value) -> None:
    _COMPILED[key] = value
    _COMPILED.move_to_end(key)
    while len(_COMPILED) > _COMPILED_MAX:
        _COMPILED.popitem(last=False)


def run_episodes(
    env: CraneLiftEnv,
    seed: int,
    num_episodes: int,
    side: str = "both",
    policy: PolicyFn | None = None,
    batch_size: int | None = None,
    chunk: int = 50,
    progress: bool = True,
    desc: str = "episodes",
    scale_range: tuple[float, float] | None = None,
    episodes=None,
    record_qpos: bool = False,
    sampled_policy: bool = False,
) -> EpisodeBatch:
    """Run ``num_episodes`` episodes from ``seed``; episode i gets key fold_in(seed, i), whatever the batch.

    ``episodes`` (optional) runs only these indices of the ``num_episodes`` (their sides are the ones they have
    among all ``num_episodes``): episode i is then the same episode as in a run of all of them. The batch holds
    them in the given order. ``record_qpos`` adds the physics state ``qpos`` (T, B, nq) to the traces.
    ``sampled_policy``: ``policy`` takes (obs, keys) and draws its action (``learn.policy.load(sampled=True)``);
    episode i's draws come from its own key, so they too are the same whatever the batch.

    ``batch_size`` need not divide ``num_episodes``: the last batch is filled up with repeats of its last
    episode, which are simulated and dropped (every batch has the same shape, so one compiled program
    serves them all, and an episode's result does not depend on the batch it ran in).
    ``scale_range`` overrides the env's randomisation range without recompiling (the same env and
    policy objects reuse their compiled functions across calls)."""
    all_sides = split_sides(num_episodes, side)
    index = np.arange(num_episodes) if episodes is None else np.asarray(episodes, int).reshape(-1)
    if index.size == 0 or index.min() < 0 or index.max() >= num_episodes:
        raise ValueError(f"episodes must be indices in [0, {num_episodes}), got {index.tolist()}")
    sides = all_sides[index]
    n = index.size
    batch_size = min(batch_size or n, n)
    if batch_size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
    n_batches = -(-n // batch_size)
    padded = index[np.minimum(np.arange(n_batches * batch_size), n - 1)]  # episode index of every env slot
    steps = env.cfg.termination.episode_steps
    n_chunks = -(-steps // chunk)
    scale = jnp.asarray(env.cfg.randomization.scale_range if scale_range is None else scale_range, jnp.float32)
    base = jax.random.PRNGKey(seed)
    keys = jax.vmap(lambda i: jax.random.fold_in(base, i))(jnp.asarray(padded))
    noise_keys = jax.vmap(lambda k: jax.random.fold_in(k, NOISE_STREAM))(keys)
    slot_sides = jnp.asarray(all_sides[padded])

    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(
            total=n_batches * batch_size * n_chunks * chunk,
            desc=desc,
            unit="step",
            unit_scale=True,
            smoothing=0.1,
            mininterval=5.0,
        )
        bar.set_postfix_str("compiling the episode programs (minutes under MJX on a CPU)", refresh=True)
    out = []
    memo_key = (id(env), id(policy), batch_size, chunk, record_qpos, sampled_policy)
    # the env and policy are kept in the value so that their ids cannot be reused while cached
    v_reset, compiled, _, _ = _recall(memo_key) or (None, None, env, policy)
    compile_time = 0.0
    if v_reset is None:  # ahead-of-time compile reset and chunk, so compile time stands on its own
        tc = time.perf_counter()
        v_reset = (
            jax.jit(jax.vmap(env.reset_side, in_axes=(0, 0, None)))
            .lower(keys[:batch_size], slot_sides[:batch_size], scale)
            .compile()
        )
        compile_time = time.perf_counter() - tc
    t0 = time.perf_counter()
    for b in range(n_batches):
        sl = slice(b * batch_size, (b + 1) * batch_size)
        state = v_reset(keys[sl], slot_sides[sl], scale)
        zeros_i = jnp.zeros(batch_size, jnp.int32)
        carry = (state, jnp.ones(batch_size, bool), jnp.zeros(batch_size, bool), zeros_i, zeros_i, noise_keys[sl])
        if compiled is None:
            tc = time.perf_counter()
            compiled = _build_chunk(env, policy, chunk, record_qpos, sampled_policy).lower(carry).compile()
            compile_time += time.perf_counter() - tc
            t0 += time.perf_counter() - tc
            _remember(memo_key, (v_reset, compiled, env, policy))
        if bar is not None and b == 0:
            bar.reset(total=bar.total)  # rate and ETA from here on: the compilation is not simulation
        recs = []
        for _ in range(n_chunks):
            carry, rec = compiled(carry)
            recs.append(jax.device_get(rec))
            if bar is not None:
                succ = float(np.mean(jax.device_get(carry[2])))
                bar.update(batch_size * chunk)
                bar.set_postfix(batch=f"{b + 1}/{n_batches}", success=f"{succ:.2f}")
        state, alive, success, length, cause, _ = jax.device_get(carry)
        time_limit = list(terminations.TERMS).index("time_limit")
        cause = np.where(alive, time_limit, cause)  # still alive after the last step: time limit
        traces = {k: np.concatenate([r[k] for r in recs], axis=0)[:steps] for k in recs[0]}
        out.append((traces, success, length, cause, np.asarray(state.task.lift_step)))
    if bar is not None:
        bar.close()
    wall = time.perf_counter() - t0  # simulation only (compilation excluded)
    # [:n] drops the filler slots of the last batch
    traces = {k: np.concatenate([o[0][k] for o in out], axis=1)[:, :n] for k in out[0][0]}
    alive = traces.pop("alive").astype(bool)
    return EpisodeBatch(
        traces=traces,
        alive=alive,
        success=np.concatenate([o[1] for o in out])[:n].astype(bool),
        length=np.concatenate([o[2] for o in out])[:n],
        cause=np.concatenate([o[3] for o in out])[:n],
        side=sides,
        lift_step=np.concatenate([o[4] for o in out])[:n],
        wall_time=wall,
        compile_time=compile_time,
    )


def summarize(batch: EpisodeBatch) -> dict:
    """Success rate (with Wilson 95 % interval), per-side success, means over alive steps, causes."""
    alive = batch.alive

    def masked_mean(x):
        return float(np.sum(np.where(alive, x, 0.0)) / max(np.sum(alive), 1))

    n = len(batch.success)
    success = success_summary(batch.success, batch.side)
    causes = {name: int(np.sum(np.asarray(batch.cause_names) == name)) for name in terminations.TERMS}
    swing = batch.traces["swing_angle"]
    max_swing = np.max(np.where(alive, swing, 0.0), axis=0)
    # what the residual did where it acted: its mean vertical TCP velocity (scripted.lift_bias: +0.03 m/s)
    acted = alive & (batch.traces["residual_applied"] > 0)
    vz = float(np.sum(np.where(acted, batch.traces["residual_tcp_vz"], 0.0)) / np.sum(acted)) if acted.any() else None
    return {
        "episodes": n,
        **{key: success[key] for key in ("success_rate", "success_ci95", "success_left", "success_right")},
        "tracking_error_mean_m": masked_mean(batch.traces["tracking_error"]),
        "tube_delta_mean_m": masked_mean(batch.traces["tube_delta"]),
        "swing_mean_deg": float(np.degrees(masked_mean(swing))),
        "swing_max_deg_mean": float(np.degrees(max_swing.mean())),
        "episode_length_mean": float(batch.length.mean()),
        "termination_causes": causes,
        "reached_lift_share": float(np.mean(batch.lift_step >= 0)),
        "residual_steps_share": float(np.sum(acted) / max(np.sum(alive), 1)),
        "residual_tcp_vz_mean_mps": vz,
        "wall_time_s": batch.wall_time,
        "compile_time_s": batch.compile_time,
        # every env runs every step (masked after done): all of them count as simulated control steps
        "control_steps_per_s": float(alive.size / max(batch.wall_time, 1e-9)),
    }
