"""Where the env step's time goes beyond MJX physics, at one batch size, in one process.

    python scripts/env_step_parts.py [--batch 256] [--steps 50] [--repeats 3] [--json out.json]

Each row is ``--steps`` control steps (``physics_substeps`` physics steps each) of ``vmap`` over ``--batch``
envs under one ``lax.scan``, compiled ahead, best of ``--repeats`` timed runs, from the same reset states
(episodes of PRNGKey(0)).  MJX's cost per step depends on the state (its Newton solver stops early when it
converges), so physics alone is first timed on the env's own states:

* ``physics on the env's states``: the env's trajectory recorded first (each control step's start state and
  controls); then from each recorded state ``physics_substeps`` ``mjx.step`` calls with the episode's model
  and those controls: the physics work inside the env rows, without the env.  The reference of the ratios;
* ``physics, shared model``: ``mjx.step`` chained from the reset states with the nominal model for every
  env and zero controls (the crane sags under its weight: other states than the env's);
* ``physics, episode models``: the same with each env's randomised model (``physics.episode_model``), as the
  env steps it;
* ``env step``: the full ``CraneLiftEnv.step`` (nominal controller, PIDs, physics, kinematics, reward,
  termination, observation);
* ``env step without physics``: the same with the physics step replaced by the identity: what the env adds;
* ``env step, shared model``: the full step with every env on the nominal model (what the randomised model
  costs inside the step);
* ``env step, whole-Data select``: the full step keeping a failed step's previous state by a ``jnp.where``
  over every field of ``mjx.Data`` (the env before 2026-12-17) instead of over the integration state only.

Prints a table with each row's control steps/s and its time relative to ``physics on the env's states``.
"""

from __future__ import annotations

import argparse
import pathlib
import shlex
import sys
import time

import crane_mjx  # noqa: F401  (XLA flags before JAX)

ROOT = pathlib.Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--steps", type=int, default=50)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--json", type=pathlib.Path, default=None)
    args = p.parse_args(argv)
    if args.batch < 1 or args.steps < 1 or args.repeats < 1:
        print("error: --batch, --steps and --repeats must be >= 1", file=sys.stderr)
        return 2

    import jax
    import jax.numpy as jnp

    from crane_mjx import files
    from crane_mjx.provenance import environment_info, git_commit
    from crane_mjx.sim import physics
    from crane_mjx.sim._mjx import mjx
    from crane_mjx.sim.env import CraneLiftEnv

    env = CraneLiftEnv()
    batch, steps, substeps = args.batch, args.steps, env.cfg.physics_substeps
    keys = jax.random.split(jax.random.PRNGKey(0), batch)
    start = jax.jit(jax.vmap(env.reset))(keys)
    actions = jnp.zeros((batch, env.action_size))

    class NoPhysics(physics.MjxPhysics):
        def step(self, model_ep, data, ctrl):
            return data.replace(ctrl=ctrl)

    class WholeDataSelect(physics.MjxPhysics):  # how the env kept the state of a failed step before 2026-12-17
        def keep_state(self, keep, old, new):
            return jax.tree.map(lambda o, n: jnp.where(keep, o, n), old, new)

    class SharedModel(physics.MjxPhysics):
        def episode_model(self, params):
            return self.model.mjx_model

    def env_with(physics_cls):
        variant = CraneLiftEnv(env.cfg)
        variant.physics = physics_cls(variant.model)
        return variant

    def env_run(e):
        v_step = jax.vmap(e.step)
        return lambda s: jax.lax.scan(lambda c, _: (v_step(c, actions), None), s, None, length=steps)[0]

    def physics_run(per_episode: bool):
        def one(model_ep, d):
            return mjx.step(model_ep, d)

        def run(s):
            data = s.data.replace(ctrl=jnp.zeros_like(s.data.ctrl))
            if per_episode:
                models = jax.vmap(env.physics.episode_model)(s.task.params)
                v_step = jax.vmap(one)
                body = lambda d, _: (v_step(models, d), None)  # noqa: E731
            else:
                v_step = jax.vmap(lambda d: one(env.mjx_model, d))
                body = lambda d, _: (v_step(d), None)  # noqa: E731
            return jax.lax.scan(body, data, None, length=steps * substeps)[0]

        return run

    def record_env_states(s):
        """The env's own trajectory: per control step the state it starts from and the controls of its last
        physics substep (the PID changes them between substeps by little: a few per cent of a step's torque)."""
        v_step = jax.vmap(env.step)

        def body(c, _):
            nxt = v_step(c, actions)
            return nxt, (c.data.qpos, c.data.qvel, c.data.qacc_warmstart, nxt.data.ctrl)

        return jax.lax.scan(body, s, None, length=steps)[1]

    recorded = jax.jit(record_env_states)(start)

    def replay_run(s):
        """MJX physics alone on the env's own states: from each recorded state, physics_substeps steps with
        that step's controls held, each env with its episode model -- the physics work of the env rows."""
        models = jax.vmap(env.physics.episode_model)(s.task.params)
        v_step = jax.vmap(lambda model_ep, d: mjx.step(model_ep, d))

        def body(carry, rec):
            qpos, qvel, warm, ctrl = rec
            d = s.data.replace(qpos=qpos, qvel=qvel, qacc_warmstart=warm, ctrl=ctrl)
            d = jax.lax.scan(lambda x, _: (v_step(models, x), None), d, None, length=substeps)[0]
            return carry + jnp.sum(d.qpos[:, 0]), None  # the reduction keeps every step's physics live

        return jax.lax.scan(body, jnp.float32(0.0), recorded)[0]

    rows = {}

    def measure(name, fn):
        t0 = time.perf_counter()
        compiled = jax.jit(fn).lower(start).compile()
        compile_s = time.perf_counter() - t0
        jax.block_until_ready(compiled(start))
        best = float("inf")
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            jax.block_until_ready(compiled(start))
            best = min(best, time.perf_counter() - t0)
        rows[name] = {"wall_s": best, "compile_s": compile_s, "control_steps_per_s": batch * steps / best}
        print(f"  {name:32s} {batch * steps / best:10.0f} control steps/s  (compile {compile_s:.0f} s)", flush=True)

    print(f"batch {batch}, {steps} control steps x {substeps} physics steps, best of {args.repeats}", flush=True)
    measure("physics on the env's states", replay_run)
    measure("physics, shared model", physics_run(False))
    measure("physics, episode models", physics_run(True))
    measure("env step", env_run(env))
    measure("env step without physics", env_run(env_with(NoPhysics)))
    measure("env step, shared model", env_run(env_with(SharedModel)))
    measure("env step, whole-Data select", env_run(env_with(WholeDataSelect)))
    base = rows["physics on the env's states"]["wall_s"]
    print("\n| part | control steps/s | time / physics on the env's states |\n|---|---|---|")
    for name, r in rows.items():
        r["relative_to_physics"] = r["wall_s"] / base
        print(f"| {name} | {r['control_steps_per_s']:,.0f} | {r['relative_to_physics']:.2f} |")
    if args.json:
        given = sys.argv[1:] if argv is None else list(argv)
        out = {
            "command": "python scripts/env_step_parts.py " + shlex.join(given),
            "git_commit": git_commit(),
            "environment": environment_info(),
            "batch": batch,
            "steps": steps,
            "physics_substeps": substeps,
            "rows": rows,
        }
        files.write_json(args.json, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
