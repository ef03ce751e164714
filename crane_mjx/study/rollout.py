"""Run the nominal controller -- or nominal + a trained residual policy -- on randomised episodes.

    python -m crane_mjx.rollout                          # small default: 20 episodes, both sides
    python -m crane_mjx.rollout --episodes 300 --antiswing off --json out.json --plot episode.png
    python -m crane_mjx.rollout --policy runs/smoke_cpu --episodes 300   # residual on (its own variant)

Prints success rate (Wilson 95 % interval), tracking error, swing angle, tube delta, termination
causes and throughput.
"""

from __future__ import annotations

import argparse
import pathlib
import sys

import crane_mjx  # noqa: F401  (sets XLA flags before JAX initialises)
from crane_mjx import _xla, cli, files
from crane_mjx.errors import ConfigError, UserError
from crane_mjx.fields import replace
from crane_mjx.provenance import command_line, environment_info
from crane_mjx.sim.config import EnvConfig, validate


def parse_args(argv=None) -> argparse.Namespace:
    p = cli.ArgumentParser(
        prog="python -m crane_mjx.rollout", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--episodes", type=int, default=20, help="number of episodes (default 20)")
    p.add_argument("--batch-size", type=int, default=None, help="envs simulated at once (default: all)")
    p.add_argument("--antiswing", choices=("on", "off"), default="on", help="anti-swing term (default on)")
    p.add_argument(
        "--side",
        choices=("left", "right", "both"),
        default="both",
        help="container side; 'both' = first half left, second half right (default)",
    )
    p.add_argument(
        "--scale-range",
        type=float,
        nargs=2,
        default=(0.5, 1.5),
        metavar=("LO", "HI"),
        help="domain-randomisation scale range (default 0.5 1.5)",
    )
    p.add_argument("--no-randomization", action="store_true", help="nominal parameters in every episode")
    p.add_argument("--episode-steps", type=int, default=None, help="time limit in control steps")
    p.add_argument(
        "--policy",
        type=pathlib.Path,
        default=None,
        help="trained run directory or checkpoint: adds its residual; the env config (anti-swing, "
        "task, episode length) is the policy's own; --scale-range, --side and --backend still apply",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", type=pathlib.Path, default=None, help="write the summary here")
    p.add_argument("--plot", type=pathlib.Path, default=None, help="plot the first episode to this PNG")
    p.add_argument("--backend", choices=cli.BACKEND_CHOICES, default="auto", help=cli.BACKEND_HELP)
    p.add_argument("--no-progress", action="store_true")
    return p.parse_args(argv)


def build_config(args, base: EnvConfig | None = None) -> EnvConfig:
    changes = {
        "randomization.scale_range": tuple(args.scale_range),
        "randomization.enabled": not args.no_randomization,
        "backend": args.backend,
    }
    if base is None:  # nominal controller: anti-swing from the flag, no residual
        base = EnvConfig()
        changes["antiswing.enabled"] = args.antiswing == "on"
    if args.episode_steps is not None:
        changes["termination.episode_steps"] = args.episode_steps
    return validate(replace(base, **changes))


def check_args(args) -> None:
    if args.episodes < 1:
        raise ConfigError(f"--episodes must be >= 1, got {args.episodes}")
    if args.batch_size is not None and args.batch_size < 1:
        raise ConfigError(f"--batch-size must be >= 1, got {args.batch_size}")
    for path in (args.json, args.plot):
        if path is not None and not path.parent.exists():
            raise ConfigError(f"output folder does not exist: {path.parent}")


def main(argv=None) -> int:
    args = parse_args(argv)
    policy = None
    try:
        check_args(args)
        args.backend = cli.resolve_backend(args.backend)  # the engine used, as the summary records it
        if args.policy is not None:
            from crane_mjx.learn import policy as policy_lib

            policy = policy_lib.load(args.policy)
        cfg = build_config(args, None if policy is None else policy.env_config)
    except UserError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    _xla.enable_compilation_cache()
    cli.note_engine(cfg.backend)
    from crane_mjx.sim.env import CraneLiftEnv
    from crane_mjx.study.runner import run_episodes, summarize

    env = CraneLiftEnv(cfg)
    antiswing = "on" if cfg.antiswing.enabled else "off"
    desc = f"rollout antiswing={antiswing}" + ("" if policy is None else f" policy step {policy.step}")
    batch = run_episodes(
        env,
        args.seed,
        args.episodes,
        side=args.side,
        batch_size=args.batch_size,
        policy=None if policy is None else policy.fn,
        progress=not args.no_progress,
        desc=desc,
    )
    summary = summarize(batch)
    batch_size = args.batch_size or args.episodes
    summary["batch_size"] = batch_size
    summary["physics_steps_per_s"] = summary["control_steps_per_s"] * cfg.physics_substeps
    summary.update(
        {
            "backend": cfg.backend,
            "antiswing": cfg.antiswing.enabled,
            "residual": cfg.residual.enabled,
            "policy": None if policy is None else {"path": str(policy.path), "step": policy.step},
            "side": args.side,
            "seed": args.seed,
            "scale_range": list(cfg.randomization.scale_range),
            "randomization": cfg.randomization.enabled,
            "episode_steps": cfg.termination.episode_steps,
            "command": command_line("crane_mjx.rollout", argv),
            "environment": environment_info(),
        }
    )
    lo, hi = summary["success_ci95"]
    print(
        f"success rate        {100 * summary['success_rate']:.1f} %  (95 % CI {100 * lo:.1f}-{100 * hi:.1f} %, "
        f"left {100 * (summary['success_left'] or 0):.1f} %, right {100 * (summary['success_right'] or 0):.1f} %)"
    )
    print(f"tracking error      {summary['tracking_error_mean_m']:.4f} m (mean over alive steps)")
    print(
        f"swing angle         {summary['swing_mean_deg']:.2f} deg mean, "
        f"{summary['swing_max_deg_mean']:.2f} deg mean of per-episode max"
    )
    print(f"tube delta          {summary['tube_delta_mean_m']:.4f} m")
    print(f"terminations        {summary['termination_causes']}")
    if summary["residual_tcp_vz_mean_mps"] is not None:
        print(
            f"residual            acts on {100 * summary['residual_steps_share']:.1f} % of the steps; mean upward "
            f"TCP velocity there {1000 * summary['residual_tcp_vz_mean_mps']:+.2f} mm/s"
        )
    print(
        f"throughput          {summary['control_steps_per_s']:.0f} control steps/s = "
        f"{summary['physics_steps_per_s']:.0f} physics steps/s at batch {batch_size} "
        f"(compile {summary['compile_time_s']:.1f} s, simulation {summary['wall_time_s']:.1f} s)"
    )
    if args.json:
        files.write_json(args.json, summary)
        print(f"wrote {args.json}")
    if args.plot:
        from crane_mjx.study.plotting import plot_episode

        plot_episode(
            batch,
            0,
            args.plot,
            title=f"episode 0, antiswing {antiswing}, seed {args.seed}"
            + ("" if policy is None else f", residual policy step {policy.step}"),
        )
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
