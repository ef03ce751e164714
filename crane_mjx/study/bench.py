"""Throughput of the jitted env and of MJX physics, against native MuJoCo C on the same MJCF.

    python -m crane_mjx.bench                                        # batch 1..256 here, native on all threads
    python -m crane_mjx.bench --batch-sizes 1 256 2048 8192 --json experiments/bench/h100.json   # on a GPU

For each batch size B it measures, after compiling (compile time reported on its own):

* env: ``--steps`` control steps of ``vmap(env.step)`` under one ``lax.scan`` (nominal controller +
  ``physics_substeps`` physics steps + reward + termination): control steps/s and physics steps/s (x substeps),
  once per physics back-end of ``--backends`` (MJX, and MuJoCo C through the native back-end's callback);
* train: the same, through the training wrapper (``wrappers.ResamplingAutoReset``: auto-reset with
  fresh draws, episode sums) -- what Brax PPO steps; and ``reset``: one batched ``env.reset``;
* physics: ``--steps * physics_substeps`` MJX steps of ``vmap(mjx.step)`` alone (same model, same start
  state, actuators holding the gravity torques of that state): physics steps/s;
* physics on the env's states: MJX physics replayed from the env row's own recorded states, controls and
  randomised models (``bench_physics_on_env_states``), and the env row's time over it (``env_over_physics``):
  what the env adds to its physics;
* solver (``--solver-iterations``): the env row again, at the smallest batch size, with MJX's Newton solver
  capped at each given iteration count instead of the model's 8; and with ``--solver-episodes N`` the
  other side of that trade, N nominal episodes at each count: success rate and how many episodes end
  otherwise (success, termination cause) than with 8;
* memory: the GPU's peak bytes in use per env when JAX reports it, else the env state's bytes per env.

The reference a user would otherwise pick: ``mujoco.rollout`` (MuJoCo C, ``--threads``, default all
CPU threads) stepping the same MJCF from the same state with the same controls, ``--native-batch``
rollouts at once. Everything is float32 on the device, as JAX runs it by default. Writes JSON with the
device, CPU, versions and command.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys
import time

import crane_mjx  # noqa: F401  (sets XLA flags before JAX initialises)
from crane_mjx import _xla, cli, files
from crane_mjx.errors import ConfigError, UserError
from crane_mjx.fields import replace


def parse_args(argv=None) -> argparse.Namespace:
    p = cli.ArgumentParser(
        prog="python -m crane_mjx.bench", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--batch-sizes", type=int, nargs="+", default=[1, 16, 64, 256])
    p.add_argument(
        "--backends",
        nargs="+",
        choices=cli.BACKEND_CHOICES,
        default=["auto"],
        help="physics back-ends of the env and training-wrapper rows: auto (default: MuJoCo C where JAX's "
        "default device is a CPU, MJX on a GPU), mjx, native, or both",
    )
    p.add_argument("--steps", type=int, default=100, help="control steps per timed run (default 100)")
    p.add_argument("--repeats", type=int, default=2, help="timed runs per measurement, best kept (default 2)")
    p.add_argument("--native-batch", type=int, default=256, help="rollouts of the native run (0 = skip)")
    p.add_argument("--threads", type=int, default=None, help="native MuJoCo threads (default: all CPUs)")
    p.add_argument("--no-physics-only", action="store_true", help="skip the physics-only MJX measurement")
    p.add_argument("--no-train-step", action="store_true", help="skip the training-wrapper and reset measurement")
    p.add_argument(
        "--solver-iterations",
        type=int,
        nargs="*",
        default=[],
        help="also time the env step (first batch size) with the Newton solver capped at each of these "
        "iteration counts (the model's own: 8); a speed probe, the physics changes below it",
    )
    p.add_argument(
        "--solver-episodes",
        type=int,
        default=0,
        help="with --solver-iterations: also run this many nominal episodes (seed 0, the study's "
        "randomisation) at each iteration count and at the model's own, and compare the outcomes "
        "episode by episode (default 0 = skip)",
    )
    p.add_argument("--json", type=pathlib.Path, default=None)
    return p.parse_args(argv)


def check_args(args) -> None:
    if not args.batch_sizes or any(b < 1 for b in args.batch_sizes):
        raise ConfigError(f"--batch-sizes must be positive, got {args.batch_sizes}")
    for name in ("steps", "repeats"):
        if getattr(args, name) < 1:
            raise ConfigError(f"--{name} must be >= 1, got {getattr(args, name)}")
    if args.native_batch < 0 or (args.threads is not None and args.threads < 1):
        raise ConfigError("--native-batch must be >= 0 and --threads >= 1")
    if any(n < 1 for n in args.solver_iterations):
        raise ConfigError(f"--solver-iterations must be >= 1, got {args.solver_iterations}")
    if args.solver_episodes < 0 or (args.solver_episodes and not args.solver_iterations):
        raise ConfigError("--solver-episodes must be >= 0 and needs --solver-iterations")
    if args.json is not None and not args.json.parent.exists():
        raise ConfigError(f"output folder does not exist: {args.json.parent}")
    if args.solver_iterations and "mjx" not in args.backends:
        raise ConfigError("--solver-iterations probes MJX's solver: it needs mjx in --backends")


def _best_time(fn, repeats: int) -> float:
    import jax

    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        best = min(best, time.perf_counter() - t0)
    return best


def _compile_and_time(fn, arg, repeats: int) -> tuple[float, float]:
    """(compile seconds, best wall seconds of ``repeats`` runs after one warm-up) of jit(fn)(arg)."""
    import jax

    t0 = time.perf_counter()
    compiled = jax.jit(fn).lower(arg).compile()
    compile_s = time.perf_counter() - t0
    jax.block_until_ready(compiled(arg))  # warm-up
    return compile_s, _best_time(lambda: compiled(arg), repeats)


def _peak_bytes():
    import jax

    stats = jax.devices()[0].memory_stats() or {}
    return stats.get("peak_bytes_in_use")


def holding_controls(env, data) -> np.ndarray:  # noqa: F821
    """Actuator controls equal to the gravity/bias torques of ``data`` (clipped to the ctrl ranges)."""
    import mujoco
    import numpy as np

    mj = env.model.mj_model
    d = mujoco.MjData(mj)
    d.qpos[:], d.qvel[:] = np.asarray(data.qpos), np.asarray(data.qvel)
    mujoco.mj_forward(mj, d)
    dof = mj.jnt_dofadr[mj.actuator_trnid[:, 0]]
    ctrl = d.qfrc_bias[dof] / mj.actuator_gear[:, 0]
    return np.clip(ctrl, mj.actuator_ctrlrange[:, 0], mj.actuator_ctrlrange[:, 1])


def start_states(env, batch: int):
    """The batched reset of the env timings: ``batch`` episodes from PRNGKey(0)."""
    import jax

    return jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), batch))


def bench_env(env, batch: int, steps: int, repeats: int, state=None) -> dict:
    """``steps`` env steps of ``batch`` envs from ``state`` (default: ``start_states``; the solver probe gets
    the base env's, the same episodes, and compiles no reset of its own)."""
    import jax
    import jax.numpy as jnp

    state = start_states(env, batch) if state is None else state
    actions = jnp.zeros((batch, env.action_size))
    v_step = jax.vmap(env.step)

    def run(s):
        return jax.lax.scan(lambda c, _: (v_step(c, actions), None), s, None, length=steps)[0]

    compile_s, wall = _compile_and_time(run, state, repeats)
    leaves = jax.tree.leaves(state)
    state_bytes = sum(int(getattr(x, "nbytes", 0)) for x in leaves) / batch
    cps = batch * steps / wall
    return {
        "batch": batch,
        "compile_s": compile_s,
        "wall_s": wall,
        "control_steps_per_s": cps,
        "physics_steps_per_s": cps * env.cfg.physics_substeps,
        "state_bytes_per_env": state_bytes,
        "peak_device_bytes": _peak_bytes(),
    }


def bench_train_step(env, batch: int, steps: int, repeats: int) -> dict:
    """The training wrapper's step (auto-reset included) and one batched reset."""
    import jax
    import jax.numpy as jnp

    from crane_mjx.learn.wrappers import ResamplingAutoReset

    wrapped = ResamplingAutoReset(env)
    keys = jax.random.split(jax.random.PRNGKey(0), batch)
    state = jax.jit(wrapped.reset)(keys)
    actions = jnp.zeros((batch, env.action_size))

    def run(s):
        return jax.lax.scan(lambda c, _: (wrapped.step(c, actions), None), s, None, length=steps)[0]

    compile_s, wall = _compile_and_time(run, state, repeats)
    _, reset_wall = _compile_and_time(jax.vmap(env.reset), keys, repeats)
    return {
        "batch": batch,
        "compile_s": compile_s,
        "wall_s": wall,
        "control_steps_per_s": batch * steps / wall,
        "reset_s": reset_wall,
    }


def bench_physics(env, start, ctrl, batch: int, nstep: int, repeats: int) -> dict:
    """``start``: one env's mjx.Data at reset; ``ctrl``: its holding controls (see ``holding_controls``)."""
    import jax
    import jax.numpy as jnp
    from mujoco import mjx

    held = start.replace(ctrl=jnp.asarray(ctrl, jnp.float32))
    data = jax.tree.map(lambda x: jnp.broadcast_to(x, (batch,) + jnp.shape(x)), held)
    model = env.mjx_model
    v_step = jax.vmap(lambda d: mjx.step(model, d))

    def run(d):
        return jax.lax.scan(lambda c, _: (v_step(c), None), d, None, length=nstep)[0]

    compile_s, wall = _compile_and_time(run, data, repeats)
    return {"batch": batch, "compile_s": compile_s, "wall_s": wall, "physics_steps_per_s": batch * nstep / wall}


def bench_physics_on_env_states(env, state, batch: int, steps: int, repeats: int) -> dict:
    """MJX physics alone on the env's own states: the env's trajectory from ``state`` is recorded first (each
    control step's start state and the controls of its last substep), then from every recorded state
    ``physics_substeps`` ``mjx.step`` calls with those controls held and the episode's randomised model: the
    physics work inside the env row, without the env (MJX's cost depends on the state: its Newton solver stops
    when it converges, so the held crane of the ``physics`` row costs less per step than a moving one)."""
    import jax
    import jax.numpy as jnp
    from mujoco import mjx

    substeps = env.cfg.physics_substeps
    actions = jnp.zeros((batch, env.action_size))
    v_env_step = jax.vmap(env.step)

    def record(s):
        def body(c, _):
            nxt = v_env_step(c, actions)
            return nxt, (c.data.qpos, c.data.qvel, c.data.qacc_warmstart, nxt.data.ctrl)

        return jax.lax.scan(body, s, None, length=steps)[1]

    recorded = jax.jit(record)(state)
    models = jax.jit(jax.vmap(env.physics.episode_model))(state.task.params)
    v_step = jax.vmap(lambda model_ep, d: mjx.step(model_ep, d))

    def replay(rec):
        def body(total, r):
            qpos, qvel, warm, ctrl = r
            d = state.data.replace(qpos=qpos, qvel=qvel, qacc_warmstart=warm, ctrl=ctrl)
            d = jax.lax.scan(lambda x, _: (v_step(models, x), None), d, None, length=substeps)[0]
            return total + jnp.sum(d.qpos[:, 0]), None  # the sum keeps every replayed step live

        return jax.lax.scan(body, jnp.float32(0.0), rec)[0]

    compile_s, wall = _compile_and_time(replay, recorded, repeats)
    return {
        "batch": batch,
        "compile_s": compile_s,
        "wall_s": wall,
        "control_steps_per_s": batch * steps / wall,
        "physics_steps_per_s": batch * steps * substeps / wall,
    }


def with_solver_iterations(env, iterations: int):
    """A fresh env of the same config whose MJX model caps the Newton solver at ``iterations``."""
    from mujoco import mjx

    probe = type(env)(env.cfg)
    probe.model.mj_model.opt.iterations = iterations
    probe.mjx_model = probe.model.mjx_model = mjx.put_model(probe.model.mj_model)
    return probe


def solver_fidelity(env, iterations: list[int], episodes: int) -> list[dict]:
    """Nominal episodes (seed 0) at the model's own iteration count and at each of ``iterations``: success
    rate, and how many episodes end otherwise (success or termination cause) than with the model's own."""
    import numpy as np

    from crane_mjx.study.runner import run_episodes

    own = int(env.model.mj_model.opt.iterations)
    reference = run_episodes(env, 0, episodes, progress=False)
    rows = []
    for n in [own, *iterations]:
        batch = reference if n == own else run_episodes(with_solver_iterations(env, n), 0, episodes, progress=False)
        rows.append(
            {
                "iterations": n,
                "episodes": episodes,
                "success_rate": float(batch.success.mean()),
                "success_differs": int(np.sum(batch.success != reference.success)),
                "cause_differs": int(np.sum(batch.cause != reference.cause)),
                "wall_s": batch.wall_time,
                "compile_s": batch.compile_time,
            }
        )
    return rows


def bench_native(env, start, ctrl, batch: int, nstep: int, threads: int, repeats: int) -> dict:
    """The same start state and controls as ``bench_physics``, stepped by MuJoCo C."""
    import mujoco
    import numpy as np
    from mujoco import rollout

    mj = env.model.mj_model
    d = mujoco.MjData(mj)
    d.qpos[:], d.qvel[:] = np.asarray(start.qpos), np.asarray(start.qvel)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    init = np.empty(mujoco.mj_stateSize(mj, spec))
    mujoco.mj_getState(mj, d, init, spec)
    init = np.tile(init, (batch, 1))
    control = np.tile(ctrl, (batch, nstep, 1))
    datas = [mujoco.MjData(mj) for _ in range(threads)]
    best = float("inf")
    with rollout.Rollout(nthread=threads) as runner:
        runner.rollout(mj, datas, init, control, nstep=nstep)  # warm-up (thread pool start)
        for _ in range(repeats):
            t0 = time.perf_counter()
            runner.rollout(mj, datas, init, control, nstep=nstep)
            best = min(best, time.perf_counter() - t0)
    return {"batch": batch, "threads": threads, "wall_s": best, "physics_steps_per_s": batch * nstep / best}


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        args.backends = list(dict.fromkeys(cli.resolve_backend(b) for b in args.backends))  # as recorded
        check_args(args)
    except UserError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    _xla.enable_compilation_cache()
    import jax

    from crane_mjx.provenance import command_line, environment_info, git_commit
    from crane_mjx.sim.env import CraneLiftEnv

    env = CraneLiftEnv()  # MJX: the physics-only and native-reference rows start from its reset state
    envs = {name: env if name == "mjx" else CraneLiftEnv(replace(env.cfg, backend=name)) for name in args.backends}
    substeps = env.cfg.physics_substeps
    # one start state and its holding controls, shared by the MJX-physics and native measurements
    start = ctrl = None
    if not args.no_physics_only or args.native_batch:
        start = jax.jit(env.reset)(jax.random.PRNGKey(0)).data
        ctrl = holding_controls(env, start)
    out = {
        "command": command_line("crane_mjx.bench", argv),
        "git_commit": git_commit(),
        "environment": environment_info(),
        "steps": args.steps,
        "physics_substeps": substeps,
        "dtype": "float32",
        "solver_iterations": int(env.model.mj_model.opt.iterations),
        "env": [],
        "train": [],
        "physics": [],
        "physics_env_states": [],
        "solver": [],
        "native": None,
    }
    starts = {}  # batch -> start states of the MJX env, shared by its env row and the solver probe's rows
    for b in sorted(set(args.batch_sizes)):
        for name, e in envs.items():
            state = starts.setdefault(b, start_states(e, b)) if name == "mjx" else None
            row = {"backend": name, **bench_env(e, b, args.steps, args.repeats, state=state)}
            out["env"].append(row)
            line = (
                f"batch {b:>6d}  {name:>6s} env {row['control_steps_per_s']:>11,.0f} control steps/s = "
                f"{row['physics_steps_per_s']:>11,.0f} physics steps/s  (compile {row['compile_s']:.1f} s)"
            )
            if not args.no_train_step:
                tr = {"backend": name, **bench_train_step(e, b, args.steps, args.repeats)}
                out["train"].append(tr)
                line += (
                    f"  | training wrapper {tr['control_steps_per_s']:>11,.0f} control steps/s, "
                    f"one reset {1e3 * tr['reset_s']:.1f} ms"
                )
            print(line, flush=True)
        if not args.no_physics_only:
            phys = bench_physics(env, start, ctrl, b, args.steps * substeps, args.repeats)
            out["physics"].append(phys)
            print(
                f"batch {b:>6d}  MJX physics only {phys['physics_steps_per_s']:>11,.0f} steps/s (crane held at reset)",
                flush=True,
            )
            if "mjx" in envs:
                replay = bench_physics_on_env_states(env, starts[b], b, args.steps, args.repeats)
                mjx_env = next(r for r in out["env"] if r["backend"] == "mjx" and r["batch"] == b)
                replay["env_over_physics"] = mjx_env["wall_s"] / replay["wall_s"]
                out["physics_env_states"].append(replay)
                print(
                    f"batch {b:>6d}  MJX physics only {replay['physics_steps_per_s']:>11,.0f} steps/s on the env's "
                    f"own states: the env step takes {replay['env_over_physics']:.2f}x its physics",
                    flush=True,
                )
    for n in args.solver_iterations:
        b = min(args.batch_sizes)
        row = {
            "iterations": n,
            **bench_env(with_solver_iterations(env, n), b, args.steps, args.repeats, state=starts[b]),
        }
        out["solver"].append(row)
        print(
            f"solver iterations {n:>2d}: batch {b}  env {row['control_steps_per_s']:>11,.0f} control steps/s",
            flush=True,
        )
    if args.solver_episodes:
        out["solver_fidelity"] = solver_fidelity(env, args.solver_iterations, args.solver_episodes)
        for r in out["solver_fidelity"]:
            print(
                f"solver iterations {r['iterations']:>2d}: {r['episodes']} nominal episodes, success "
                f"{100 * r['success_rate']:.1f} %, {r['success_differs']} end otherwise than with "
                f"{out['solver_iterations']} ({r['cause_differs']} by cause), {r['wall_s']:.0f} s",
                flush=True,
            )
    if args.native_batch:
        threads = args.threads or os.cpu_count() or 1
        nat = bench_native(env, start, ctrl, args.native_batch, args.steps * substeps, threads, args.repeats)
        out["native"] = nat
        print(
            f"native MuJoCo (mujoco.rollout, {threads} threads, {args.native_batch} rollouts): "
            f"{nat['physics_steps_per_s']:,.0f} physics steps/s",
            flush=True,
        )
    if args.json:
        files.write_json(args.json, out)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
