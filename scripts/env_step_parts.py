"""Where the env step's time goes beyond MJX physics, at one batch size, in one process.

    python scripts/env_step_parts.py [--batch 256] [--steps 50] [--repeats 3] [--json out.json]

Each row is ``--steps`` control steps (``physics_substeps`` physics steps each) of ``vmap`` over ``--batch``
envs under one ``lax.scan``, compiled ahead, best of ``--repeats`` timed runs, from the same reset states
(episodes of PRNGKey(0)):

* ``physics, shared model``: ``mjx.step`` alone with the nominal model for every env (what
  ``crane_mjx.bench`` calls physics alone), controls held at zero;
* ``physics, episode models``: the same with each env's randomised model (``physics.episode_model``), as the
  env steps it;
* ``env step``: the full ``CraneLiftEnv.step`` (nominal controller, PIDs, physics, kinematics, reward,
  termination, observation);
* ``env step without physics``: the same with the physics step replaced by the identity: what the env adds;
* ``env step, shared model``: the full step with every env on the nominal model (what the randomised model
  costs inside the step).

Prints a table with each row's control steps/s and its time relative to ``physics, shared model``.
"""

from __future__ import annotations

import argparse
import pathlib
import platform
import shlex
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import crane_mjx  # noqa: E402, F401  (XLA flags before JAX)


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
    from crane_mjx.provenance import git_commit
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
    measure("physics, shared model", physics_run(False))
    measure("physics, episode models", physics_run(True))
    measure("env step", env_run(env))
    measure("env step without physics", env_run(env_with(NoPhysics)))
    measure("env step, shared model", env_run(env_with(SharedModel)))
    base = rows["physics, shared model"]["wall_s"]
    print("\n| part | control steps/s | time / physics with the shared model |\n|---|---|---|")
    for name, r in rows.items():
        r["relative_to_physics"] = r["wall_s"] / base
        print(f"| {name} | {r['control_steps_per_s']:,.0f} | {r['relative_to_physics']:.2f} |")
    if args.json:
        dev = jax.devices()[0]
        given = sys.argv[1:] if argv is None else list(argv)
        out = {"command": "python scripts/env_step_parts.py " + shlex.join(given), "git_commit": git_commit(),
               "device": f"{dev.platform}:{getattr(dev, 'device_kind', '')}", "cpu": platform.processor(),
               "jax": jax.__version__, "batch": batch, "steps": steps, "physics_substeps": substeps,
               "rows": rows}
        files.write_json(args.json, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
