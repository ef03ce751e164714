"""What one training evaluation costs under each physics engine, in one process: the evaluation a training run
does (Brax's ``acting.Evaluator``, the preset's fixed evaluation episodes, the policy network at its initial
parameters: the zero residual, so step 0's success), on MJX and on MuJoCo C (``--eval-backend``'s choices).

    python scripts/eval_engine_cost.py [--preset paper] [--variant tracking_antiswing_rrl] \\
        [--backends native mjx] [--num-eval-envs 256] [--episode-steps N] [--repeats 2] [--json out.json]

For each engine: the first evaluation (compilation included) and ``--repeats`` more, each timed to its
result on the host, and the success rate of each (the same episodes and policy: the engines differ only in
their numerics).  The JSON is rewritten after every engine, so a run stopped midway keeps what it measured.
On a GPU the native evaluation's policy, observation and reward run on the device and its physics on the
host's cores (``jax.pure_callback``); MJX's runs all on the device.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import crane_mjx  # noqa: F401  (XLA flags before JAX)


def main(argv=None) -> int:
    from crane_mjx.learn.ppo_config import TRAIN_PRESETS, eval_env_config

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--preset", default="paper", choices=sorted(TRAIN_PRESETS))
    p.add_argument("--variant", default="tracking_antiswing_rrl")
    p.add_argument("--backends", nargs="+", default=["native", "mjx"], choices=("native", "mjx"))
    p.add_argument("--num-eval-envs", type=int, default=None, help="episodes (default: the preset's)")
    p.add_argument("--episode-steps", type=int, default=None, help="steps per episode (default: the preset's)")
    p.add_argument("--repeats", type=int, default=2, help="evaluations after the first (which compiles)")
    p.add_argument("--json", type=pathlib.Path, default=None)
    args = p.parse_args(argv)
    for name in ("num_eval_envs", "episode_steps"):
        if getattr(args, name) is not None and getattr(args, name) < 1:
            print(f"error: --{name.replace('_', '-')} must be >= 1", file=sys.stderr)
            return 2
    if args.repeats < 1:
        print("error: --repeats must be >= 1", file=sys.stderr)
        return 2

    import dataclasses

    from crane_mjx import _xla, files
    from crane_mjx.fields import replace
    from crane_mjx.provenance import environment_info, git_commit

    _xla.enable_compilation_cache()
    import jax

    from crane_mjx.learn._brax import acting, ppo_networks
    from crane_mjx.learn.policy import build_networks, param_template
    from crane_mjx.learn.progress import SUCCESS_KEY
    from crane_mjx.learn.wrappers import FixedEpisodes, wrap_for_brax_training
    from crane_mjx.sim.env import CraneLiftEnv

    cfg = TRAIN_PRESETS[args.preset](args.variant)
    env_changes = {} if args.episode_steps is None else {"termination.episode_steps": args.episode_steps}
    ppo_changes = {} if args.num_eval_envs is None else {"num_eval_envs": args.num_eval_envs}
    cfg = dataclasses.replace(cfg, env=replace(cfg.env, **env_changes), ppo=replace(cfg.ppo, **ppo_changes))
    networks = build_networks(cfg)
    params = param_template(networks, cfg.ppo.network)
    make_policy = ppo_networks.make_inference_fn(networks)
    result = {
        "command": "python scripts/eval_engine_cost.py " + " ".join(sys.argv[1:] if argv is None else argv),
        "preset": args.preset,
        "variant": args.variant,
        "num_eval_envs": cfg.ppo.num_eval_envs,
        "episode_steps": cfg.env.termination.episode_steps,
        "engines": {},
        "git_commit": git_commit(),
        "environment": environment_info(),
        "date": time.strftime("%Y-%m-%d", time.gmtime()),
    }
    for backend in args.backends:
        env_cfg = eval_env_config(dataclasses.replace(cfg, ppo=replace(cfg.ppo, eval_backend=backend)))
        episode_length, hold = env_cfg.termination.episode_steps, env_cfg.residual.hold_steps
        # as brax.training.agents.ppo.train builds its evaluator from crane_mjx.train's arguments
        env = wrap_for_brax_training(
            FixedEpisodes(CraneLiftEnv(env_cfg), cfg.ppo.eval_seed), episode_length, hold, network=cfg.ppo.network
        )
        evaluator = acting.Evaluator(
            env,
            lambda par: make_policy(par, deterministic=True),
            num_eval_envs=cfg.ppo.num_eval_envs,
            episode_length=episode_length,
            action_repeat=hold,
            key=jax.random.PRNGKey(cfg.ppo.eval_seed),
        )
        seconds, success = [], []
        for _ in range(1 + args.repeats):
            t = time.perf_counter()
            metrics = evaluator.run_evaluation(params, training_metrics={})  # its values reach the host
            seconds.append(time.perf_counter() - t)
            success.append(float(metrics[SUCCESS_KEY]))
        steady = min(seconds[1:])
        steps = cfg.ppo.num_eval_envs * episode_length
        result["engines"][backend] = {
            "first_s": seconds[0],
            "seconds": seconds,
            "steady_s": steady,
            "control_steps_per_s": steps / steady,
            "success": success,
        }
        print(
            f"{backend:6s}: first evaluation {seconds[0]:.2f} s (compilation included), then "
            f"{', '.join(f'{s:.2f}' for s in seconds[1:])} s; {steps / steady:,.0f} control steps/s; "
            f"success {100 * success[-1]:.1f} %",
            flush=True,
        )
        if args.json:
            files.write_json(args.json, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
