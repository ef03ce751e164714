"""Where a training run's wall-clock goes: rollout, PPO update, evaluation, host callbacks, compilation.

    python scripts/train_loop_parts.py [--preset cpu_tcp_1s] [--variant tracking_antiswing_rrl] [--backend native]
        [--epochs 3] [--epoch-steps 262144] [--num-envs N] [--json out.json] [-- more crane_mjx.train flags]

One process, one machine: first a real ``python -m crane_mjx.train`` run (in-process, a temporary logdir) of
``--epochs`` training epochs of ``--epoch-steps`` env steps each, with an evaluation before the first and after
every epoch, as every training run has them. Brax reports each epoch's time (``training/walltime``: rollout and
PPO update, fused in one jitted program) and each evaluation's (``eval/walltime``); the package's callbacks
(``Logger.progress_fn``: TensorBoard, checkpoint, summary, curve; and Brax's training-episode metrics, which
reach the host from inside the epoch) are timed around their calls. Then, in the same process, the epoch's
rollout alone: the same number of ``acting.generate_unroll`` calls of the same wrapped env, batch and unroll
length with the policy network (initial parameters: a network's cost does not depend on its values), and once
more with zero actions and no network (the bare training env). PPO update = epoch - rollout - training-episode
callbacks. The first epoch and the first evaluation include their compilation and are reported apart.

Ratios of interest: training env steps/s against the bare env's (a training loop that keeps half the bare
env's rate or more wastes little), and each part's share of a steady-state epoch + evaluation.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import shlex
import sys
import tempfile
import time

import crane_mjx  # noqa: F401  (XLA flags before JAX)

ROOT = pathlib.Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--preset", default="cpu_tcp_1s")
    p.add_argument("--variant", default="tracking_antiswing_rrl")
    p.add_argument("--backend", default="native", choices=("mjx", "native"))
    p.add_argument("--epochs", type=int, default=3)
    p.add_argument("--epoch-steps", type=int, default=262_144)
    p.add_argument("--repeats", type=int, default=2, help="timed rollouts (best of), after one to compile")
    p.add_argument("--num-envs", type=int, default=None, help="training envs (default: the preset's)")
    p.add_argument("train_args", nargs="*", help="after --: more flags of crane_mjx.train (e.g. -- --batch-size 512)")
    p.add_argument("--json", type=pathlib.Path, default=None)
    args = p.parse_args(argv)
    if args.epochs < 2 or args.epoch_steps < 1 or args.repeats < 1:
        print(
            "error: --epochs must be >= 2 (the first one compiles), --epoch-steps and --repeats >= 1", file=sys.stderr
        )
        return 2

    from crane_mjx.learn import progress
    from crane_mjx.learn import train as train_cli

    # --- 1. a real training run, its callbacks timed --------------------------------------------------------
    calls = []  # (kind, seconds, metrics)
    original = progress.Logger.progress_fn

    def timed_progress_fn(self, step, metrics):
        t = time.perf_counter()
        try:
            return original(self, step, metrics)
        finally:
            kind = "evaluation" if any(k.startswith("eval/") for k in metrics) else "training_episodes"
            calls.append(
                (
                    kind,
                    time.perf_counter() - t,
                    {
                        k: float(v)
                        for k, v in metrics.items()
                        if k in ("training/walltime", "eval/walltime", "training/sps", "eval/sps")
                    },
                )
            )

    progress.Logger.progress_fn = timed_progress_fn
    logdir = pathlib.Path(tempfile.mkdtemp(prefix="train_loop_parts_"))
    train_argv = [
        "--preset",
        args.preset,
        "--variant",
        args.variant,
        "--backend",
        args.backend,
        "--logdir",
        str(logdir / "run"),
        "--num-timesteps",
        str(args.epochs * args.epoch_steps),
        "--num-evals",
        str(args.epochs + 1),
        "--no-progress",
    ]
    if args.num_envs is not None:
        train_argv += ["--num-envs", str(args.num_envs)]
    train_argv += args.train_args
    t0 = time.perf_counter()
    code = train_cli.main(train_argv)
    run_wall = time.perf_counter() - t0
    progress.Logger.progress_fn = original
    if code != 0:
        print(f"error: the training run failed (exit {code})", file=sys.stderr)
        return 1
    summary = json.loads((logdir / "run" / "train_summary.json").read_text())
    cfg = train_cli.checkpoint.read_config(logdir / "run")
    evals = [c for c in calls if c[0] == "evaluation"]
    episode_calls = [c for c in calls if c[0] == "training_episodes"]
    train_wall = [c[2].get("training/walltime", 0.0) for c in evals]
    eval_wall = [c[2].get("eval/walltime", 0.0) for c in evals]
    epoch_s = [b - a for a, b in zip(train_wall, train_wall[1:])]
    eval_s = [eval_wall[0]] + [b - a for a, b in zip(eval_wall, eval_wall[1:])]
    callback_s = [c[1] for c in evals]
    env_steps = summary["env_steps"]
    steps_per_epoch = env_steps / args.epochs

    # --- 2. the epoch's rollout alone, same process -------------------------------------------------------
    rollout = time_rollouts(cfg, steps_per_epoch, args.repeats)

    steady = slice(1, None)  # epochs after the first (which compiled the epoch program)
    mean = lambda xs: sum(xs) / len(xs)  # noqa: E731
    epoch_steady = mean(epoch_s[steady])
    eval_steady = mean(eval_s[1:])  # evaluations after the first (which compiled the evaluator)
    callback_steady = mean(callback_s[1:])
    episodes_cb_per_epoch = sum(c[1] for c in episode_calls) / args.epochs
    rollout_epoch = rollout["policy_s_per_epoch"]
    update_epoch = epoch_steady - rollout_epoch - episodes_cb_per_epoch
    cycle = epoch_steady + eval_steady + callback_steady
    parts = {
        "rollout (env + policy inference)": rollout_epoch,
        "PPO update (GAE, losses, gradients, optimiser)": update_epoch,
        "training-episode metrics callbacks (inside the epoch)": episodes_cb_per_epoch,
        "evaluation": eval_steady,
        "evaluation callback (TensorBoard, checkpoint, summary, curve)": callback_steady,
    }
    compile_first = {
        "first epoch - steady epoch": epoch_s[0] - epoch_steady,
        "first evaluation - steady evaluation": eval_s[0] - eval_steady,
    }
    training_sps = steps_per_epoch / epoch_steady
    result = {
        "command": " ".join(
            ["python scripts/train_loop_parts.py", shlex.join(sys.argv[1:] if argv is None else argv)]
        ).strip(),
        "train_command": "python -m crane_mjx.train " + shlex.join(train_argv),
        "config": {
            "preset": args.preset,
            "variant": args.variant,
            "backend": args.backend,
            "num_envs": cfg.ppo.num_envs,
            "num_eval_envs": cfg.ppo.num_eval_envs,
            "episode_steps": cfg.env.termination.episode_steps,
            "hold_steps": cfg.env.residual.hold_steps,
            "unroll_length": cfg.ppo.unroll_length,
            "batch_size": cfg.ppo.batch_size,
            "num_minibatches": cfg.ppo.num_minibatches,
            "num_updates_per_batch": cfg.ppo.num_updates_per_batch,
        },
        "env_steps_per_epoch": steps_per_epoch,
        "epoch_s": epoch_s,
        "evaluation_s": eval_s,
        "evaluation_callback_s": callback_s,
        "training_episode_callbacks": {"calls": len(episode_calls), "total_s": sum(c[1] for c in episode_calls)},
        "rollout": rollout,
        "steady_cycle_s": cycle,
        "parts_s": parts,
        "parts_share": {k: v / cycle for k, v in parts.items()},
        "compile_extra_s": compile_first,
        "run_wall_s": run_wall,
        "training_env_steps_per_s": training_sps,
        "bare_env_steps_per_s": rollout["bare_steps_per_s"],
        "training_over_bare_env": training_sps / rollout["bare_steps_per_s"],
        "wall_env_steps_per_s_with_evaluation": steps_per_epoch / cycle,
    }
    from crane_mjx import files
    from crane_mjx.provenance import environment_info, git_commit

    result.update(
        git_commit=git_commit(), environment=environment_info(), date=time.strftime("%Y-%m-%d", time.gmtime())
    )
    print(
        f"{args.preset} / {args.variant} / {args.backend}: {steps_per_epoch:,.0f} env steps per epoch, "
        f"{cfg.ppo.num_envs} envs, evaluation {cfg.ppo.num_eval_envs} envs x {cfg.env.termination.episode_steps} steps"
    )
    print(f"{'part':62s} {'s per epoch':>11s} {'share':>6s}")
    for k, v in parts.items():
        print(f"{k:62s} {v:11.2f} {100 * v / cycle:5.1f}%")
    print(f"{'one epoch + its evaluation':62s} {cycle:11.2f}")
    print(
        f"training env steps/s {training_sps:,.0f} (epoch only), bare training env {rollout['bare_steps_per_s']:,.0f}: "
        f"{training_sps / rollout['bare_steps_per_s']:.2f}x; "
        f"with evaluation and callbacks {steps_per_epoch / cycle:,.0f}"
    )
    print(
        f"compilation: first epoch +{compile_first['first epoch - steady epoch']:.1f} s, first evaluation "
        f"+{compile_first['first evaluation - steady evaluation']:.1f} s"
    )
    if args.json:
        files.write_json(args.json, result)
        print(f"wrote {args.json}")
    return 0


def time_rollouts(cfg, steps_per_epoch: float, repeats: int) -> dict:
    """Seconds of one epoch's rollouts (brax's training_step unrolls), with the policy network and with zeros."""
    import jax
    import jax.numpy as jnp

    from crane_mjx.learn._brax import acting, ppo_networks
    from crane_mjx.learn.policy import build_networks, param_template
    from crane_mjx.learn.wrappers import wrap_for_brax_training
    from crane_mjx.sim.env import CraneLiftEnv

    p = cfg.ppo
    hold = cfg.env.residual.hold_steps
    env = wrap_for_brax_training(CraneLiftEnv(cfg.env), cfg.env.termination.episode_steps, hold, network=p.network)
    networks = build_networks(cfg)
    params = param_template(networks, p.network)
    make_policy = ppo_networks.make_inference_fn(networks)
    unrolls = p.batch_size * p.num_minibatches // p.num_envs
    steps_per_training_step = unrolls * p.unroll_length * p.num_envs * hold
    extra = ("truncation", "episode_metrics", "episode_done")

    def build(with_policy: bool):
        def zeros(obs, key):
            n = jax.tree_util.tree_leaves(obs)[0].shape[0]
            return jnp.zeros((n, env.action_size)), {}

        policy = make_policy(params) if with_policy else zeros

        @jax.jit
        def run(state, key):
            def f(carry, _):
                s, k = carry
                k, nk = jax.random.split(k)
                s, data = acting.generate_unroll(env, s, policy, k, p.unroll_length, extra_fields=extra)
                return (s, nk), data.reward.sum()

            (s, _), r = jax.lax.scan(f, (state, key), (), length=unrolls)
            return s, r

        return run

    out = {"unrolls_per_training_step": unrolls, "env_steps_per_training_step": steps_per_training_step}
    state0 = jax.jit(env.reset)(jax.random.split(jax.random.PRNGKey(1), p.num_envs))
    for name, with_policy in (("policy", True), ("bare", False)):
        run = build(with_policy)
        state, r = run(state0, jax.random.PRNGKey(2))  # compile + first call
        jax.block_until_ready(r)
        best = float("inf")
        for i in range(repeats):
            t = time.perf_counter()
            state, r = run(state, jax.random.PRNGKey(3 + i))
            jax.block_until_ready(r)
            best = min(best, time.perf_counter() - t)
        out[f"{name}_s_per_training_step"] = best
        out[f"{name}_steps_per_s"] = steps_per_training_step / best
        out[f"{name}_s_per_epoch"] = best * steps_per_epoch / steps_per_training_step
    return out


if __name__ == "__main__":
    sys.exit(main())
