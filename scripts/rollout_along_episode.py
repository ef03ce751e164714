"""What one control step of the training env costs along a whole episode, at given batch sizes.

    python scripts/rollout_along_episode.py [--batch 4096 256] [--chunk 100] [--steps 1300] [--backend mjx]
        [--preset paper] [--variant tracking_antiswing_rrl] [--max-seconds S] [--json out.json]

For each batch: the training env (``learn.wrappers.ResamplingAutoReset`` with the preset's networks' inputs,
as ``crane_mjx.train`` builds it) reset from PRNGKey(0), then stepped with the zero residual (the nominal
controller) in jitted chunks of ``--chunk`` control steps (``lax.scan``), compiled ahead and timed one by one
up to ``--steps``. Each chunk's line: its steps, seconds, env control steps/s, the share of envs in
segments A / B / C at its end, the episodes ended in it, and MJX's mean solver iterations at its end. MJX's
cost per step depends on the state (its Newton solver stops when it converges; the hooks' contacts begin in
segment B), so a rate measured over the first steps from the reset (segment A) can be far from a training
rollout's. Lines are printed as they are measured, so a run cut short still reports.
"""

from __future__ import annotations

import argparse
import pathlib
import shlex
import sys
import time

import crane_mjx  # noqa: F401  (XLA flags before JAX)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--batch", type=int, nargs="+", default=[4096, 256])
    p.add_argument("--chunk", type=int, default=100)
    p.add_argument("--steps", type=int, default=1300)
    p.add_argument("--max-seconds", type=float, default=None, help="per batch: stop after the chunk that passes it")
    p.add_argument("--backend", default="mjx", choices=("mjx", "native"))
    p.add_argument("--preset", default="paper")
    p.add_argument("--variant", default="tracking_antiswing_rrl")
    p.add_argument("--json", type=pathlib.Path, default=None)
    args = p.parse_args(argv)
    if min(args.batch) < 1 or args.chunk < 1 or args.steps < args.chunk:
        print("error: --batch and --chunk must be >= 1, --steps >= --chunk", file=sys.stderr)
        return 2

    import jax
    import jax.numpy as jnp

    from crane_mjx.fields import replace
    from crane_mjx.learn.ppo_config import TRAIN_PRESETS
    from crane_mjx.learn.wrappers import wrap_for_brax_training
    from crane_mjx.sim.env import CraneLiftEnv

    cfg = TRAIN_PRESETS[args.preset](args.variant)
    env_cfg = replace(cfg.env, backend=args.backend)
    env = CraneLiftEnv(env_cfg)
    wrapped = wrap_for_brax_training(
        env, env_cfg.termination.episode_steps, env_cfg.residual.hold_steps, network=cfg.ppo.network
    )
    print(f"{args.preset} / {args.variant} / {args.backend} on {jax.devices()[0].device_kind}", flush=True)
    results = []
    for n in args.batch:
        zeros = jnp.zeros((n, env.action_size))

        def run(state, zeros=zeros):
            def f(s, _):
                s = wrapped.step(s, zeros)
                return s, s.done

            s, done = jax.lax.scan(f, state, None, length=args.chunk)
            return s, done.sum()

        t = time.perf_counter()
        state = jax.block_until_ready(jax.jit(wrapped.reset)(jax.random.split(jax.random.PRNGKey(0), n)))
        reset_s = time.perf_counter() - t
        t = time.perf_counter()
        chunk = jax.jit(run).lower(state).compile()
        compile_s = time.perf_counter() - t
        print(f"batch {n}: reset {reset_s:.1f} s (with its compile), chunk compile {compile_s:.1f} s", flush=True)
        rows = []
        for start in range(0, args.steps - args.chunk + 1, args.chunk):
            if args.max_seconds is not None and sum(r["seconds"] for r in rows) > args.max_seconds:
                print(f"  stopped: --max-seconds {args.max_seconds:g} passed", flush=True)
                break
            t = time.perf_counter()
            state, ended = chunk(state)
            ended = int(jax.block_until_ready(ended))
            s = time.perf_counter() - t
            seg = jnp.asarray(state.metrics["segment"])
            shares = [float(jnp.mean(seg == k)) for k in range(3)]
            niter = getattr(state.data, "solver_niter", None)
            niter = None if niter is None else float(jnp.mean(niter))
            row = dict(
                steps=[start, start + args.chunk],
                seconds=s,
                steps_per_s=n * args.chunk / s,
                segments=shares,
                ended=ended,
                solver_niter=niter,
            )
            rows.append(row)
            print(
                f"  steps {start:5d}-{start + args.chunk:5d}: {s:7.3f} s  {row['steps_per_s']:11,.0f} steps/s  "
                f"A/B/C {shares[0]:.2f}/{shares[1]:.2f}/{shares[2]:.2f}  ended {ended:5d}  "
                f"solver iterations {niter if niter is None else round(niter, 2)}",
                flush=True,
            )
        total = sum(r["seconds"] for r in rows)
        steps = n * args.chunk * len(rows)
        print(f"batch {n}: {steps:,d} steps in {total:.1f} s = {steps / total:,.0f} control steps/s", flush=True)
        results.append(dict(batch=n, reset_s=reset_s, compile_s=compile_s, chunks=rows, steps_per_s=steps / total))
    if args.json:
        from crane_mjx import files
        from crane_mjx.provenance import environment_info, git_commit

        files.write_json(
            args.json,
            dict(
                command="python scripts/rollout_along_episode.py " + shlex.join(sys.argv[1:] if argv is None else argv),
                git_commit=git_commit(),
                environment=environment_info(),
                date=time.strftime("%Y-%m-%d", time.gmtime()),
                results=results,
            ),
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
