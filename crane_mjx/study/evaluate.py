"""Evaluate one configuration the way the paper does (its Tables 3/4), write JSON and optional traces.

    python -m crane_mjx.evaluate                                   # nominal tracking + anti-swing, 300 episodes
    python -m crane_mjx.evaluate --antiswing off --episodes 60
    python -m crane_mjx.evaluate --policy experiments/policies/tracking_antiswing_rrl --scale-range 0.1 0.49 \\
        --json out.json --traces out.npz

Every configuration runs on the *paper's* task (``EnvConfig`` defaults: full 1300-step episodes, the
paper's workspace and tolerances) whatever task a policy was trained on, so that RRL and the nominal
controller are compared on identical episodes: episode i of seed s has the same container pose, TCP start
and randomised parameters (as uniform draws mapped into the scale range) in every configuration. With a
policy, anti-swing and the residual settings (scale, blend mode) are the policy's own; ``--antiswing`` must
agree with it. Metrics and their aggregation: ``crane_mjx.study.metrics``.
"""

from __future__ import annotations

import argparse
import io
import pathlib
import sys
import time

import crane_mjx  # noqa: F401  (sets XLA flags before JAX initialises)
from crane_mjx import _xla, cli, files
from crane_mjx.errors import ConfigError, UserError
from crane_mjx.fields import parse_set
from crane_mjx.learn.policy import MIRROR_MODES, with_mirror
from crane_mjx.provenance import command_line, git_commit
from crane_mjx.sim.config import EnvConfig
from crane_mjx.study.conditions import (
    check_episodes,
    configuration_name,
    eval_env_config,
    load_onnx_policy,
    load_policy,
)

# per-step traces kept in --traces files (the figures' inputs)
TRACE_KEYS = ("tcp", "ref", "tracking_error", "tube_delta", "swing_angle", "container_height", "segment")


def parse_args(argv=None) -> argparse.Namespace:
    p = cli.ArgumentParser(
        prog="python -m crane_mjx.evaluate", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    cli.add_episode_flags(
        p,
        episodes_help="episodes, half left, half right (default 300)",
        antiswing_help="anti-swing term (default: on, or the policy's variant)",
    )
    p.add_argument(
        "--batch-size",
        type=int,
        default=None,
        help="envs simulated at once (default: the episodes in the fewest batches of at most 150)",
    )
    p.add_argument(
        "--policy-onnx",
        type=pathlib.Path,
        default=None,
        help="an exported ONNX policy folder (crane_mjx.export --format onnx): the residual computed by "
        "onnxruntime in the loop, its config from policy_io.json (instead of --policy)",
    )
    p.add_argument(
        "--sample-actions",
        action="store_true",
        help="draw the residual from the policy's distribution, as its training did (the exploring policy PPO "
        "improves), instead of its mean; each episode's draws from its own key (with --policy)",
    )
    p.add_argument(
        "--mirror",
        choices=MIRROR_MODES,
        default="off",
        help="the policy through the task's left/right mirror: 'mirrored' acts on each episode as the policy acts "
        "on its mirror image (the sides' behaviours swapped), 'averaged' the mean of both (a policy that acts "
        "alike on both sides); default off (with --policy)",
    )
    p.add_argument("--json", type=pathlib.Path, default=None, help="write the result here")
    p.add_argument(
        "--traces",
        type=pathlib.Path,
        default=None,
        help="write per-step traces of the first 3 left and first 3 right episodes here (.npz)",
    )
    p.add_argument("--no-progress", action="store_true")
    return p.parse_args(argv)


def parse_overrides(items) -> dict:
    """``--set`` items as {dotted key: value}; ConfigError naming a bad item."""
    return dict(parse_set(item) for item in items)


def evaluate(
    cfg: EnvConfig,
    policy=None,
    episodes: int = 300,
    seed: int = 0,
    side: str = "both",
    batch_size: int | None = None,
    progress: bool = True,
    desc: str | None = None,
    command: str | None = None,
    env=None,
):
    """Run the episodes and return (result dict, EpisodeBatch).

    ``env`` (optional) is a ``CraneLiftEnv`` of the same configuration at any scale range: passing the
    same one to several calls reuses its compiled functions (the scale range is a runtime input)."""
    _xla.enable_compilation_cache()
    from crane_mjx.provenance import environment_info
    from crane_mjx.sim.env import CraneLiftEnv
    from crane_mjx.study.metrics import batch_metrics
    from crane_mjx.study.runner import run_episodes, summarize

    batch_size = check_episodes(episodes, batch_size)
    name = configuration_name(cfg)
    t0 = time.perf_counter()
    if env is None:
        env = CraneLiftEnv(cfg)
    elif (
        configuration_name(env.cfg) != name or env.cfg.termination != cfg.termination or env.cfg.backend != cfg.backend
    ):
        raise ValueError(
            f"env of {configuration_name(env.cfg)} ({env.cfg.backend}) passed for a {name} ({cfg.backend}) evaluation"
        )
    sampled = policy is not None and policy.sampled
    batch = run_episodes(
        env,
        seed,
        episodes,
        side=side,
        batch_size=batch_size,
        policy=None if policy is None else policy.fn,
        sampled_policy=sampled,
        progress=progress,
        desc=desc or f"{name} {cfg.randomization.scale_range}",
        scale_range=cfg.randomization.scale_range,
    )
    summary = summarize(batch)
    result = {
        "configuration": name,
        "antiswing": cfg.antiswing.enabled,
        "residual": cfg.residual.enabled,
        "policy": None
        if policy is None
        else {
            "path": str(policy.path),
            "step": policy.step,
            "variant": policy.train_config.variant,
            "runtime": "jax" if policy.params is not None else "onnxruntime",
            "actions": "sampled" if sampled else "mean",
            **({"mirror": policy.mirror} if policy.mirror != "off" else {}),
        },
        "backend": cfg.backend,
        "actuator": cfg.actuator.model,
        "perception": cfg.perception.enabled,
        "scale_range": list(cfg.randomization.scale_range),
        "episodes": episodes,
        "side": side,
        "seed": seed,
        "episode_steps": cfg.termination.episode_steps,
        "metrics": batch_metrics(batch),
        "termination_causes": summary["termination_causes"],
        "reached_lift_share": summary["reached_lift_share"],
        "success": [bool(s) for s in batch.success],  # per episode, for paired comparisons between configs
        "timing": {
            "wall_time_s": time.perf_counter() - t0,
            "simulation_s": summary["wall_time_s"],
            "compile_s": summary["compile_time_s"],
            "batch_size": batch_size,
            "control_steps_per_s": summary["control_steps_per_s"],
        },
        "command": command,
        "git_commit": git_commit(),
        "environment": environment_info(),
    }
    return result, batch


def representative_episodes(batch, per_side: int = 3) -> list[int]:
    """Indices of the first ``per_side`` left and first ``per_side`` right episodes."""
    import numpy as np

    left = np.nonzero(batch.side > 0)[0][:per_side]
    right = np.nonzero(batch.side < 0)[0][:per_side]
    return [int(i) for i in np.concatenate([left, right])]


def save_traces(batch, path: pathlib.Path, indices: list[int] | None = None) -> None:
    """Per-step traces of the chosen episodes (default: representative_episodes) as compressed npz."""
    import numpy as np

    idx = np.asarray(representative_episodes(batch) if indices is None else indices, int)
    arrays = {k: np.asarray(batch.traces[k][:, idx], np.float32) for k in TRACE_KEYS}
    arrays.update(
        alive=batch.alive[:, idx],
        success=batch.success[idx],
        side=batch.side[idx],
        lift_step=np.asarray(batch.lift_step)[idx],
        episode=idx,
    )
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    files.write_bytes(path, buffer.getvalue())  # atomic: the sweep takes an existing file as finished


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        check_episodes(args.episodes, args.batch_size)
        for path in (args.json, args.traces):
            if path is not None and not path.parent.exists():
                raise ConfigError(f"output folder does not exist: {path.parent}")
        _xla.enable_compilation_cache()  # before anything compiles (JAX decides once whether to use it)
        antiswing = None if args.antiswing is None else args.antiswing == "on"
        if args.policy is not None and args.policy_onnx is not None:
            raise ConfigError("--policy and --policy-onnx: give one of them")
        if args.sample_actions and args.policy is None:
            raise ConfigError("--sample-actions draws a trained policy's actions: give --policy")
        if args.mirror != "off" and args.policy is None and args.policy_onnx is None:
            raise ConfigError("--mirror acts on a trained policy: give --policy or --policy-onnx")
        if args.policy_onnx is not None:
            policy = load_onnx_policy(args.policy_onnx, antiswing)
        else:
            policy = (
                None
                if args.policy is None
                else load_policy(args.policy, args.checkpoint, antiswing, sampled=args.sample_actions)
            )
        if policy is not None:
            policy = with_mirror(policy, args.mirror)
        overrides = parse_overrides(args.set)
        args.backend = cli.resolve_backend(args.backend)  # the engine used, as the result records it
        cfg = eval_env_config(policy, antiswing, args.scale_range, args.episode_steps, args.backend, overrides)
    except UserError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    cli.note_engine(args.backend)
    result, batch = evaluate(
        cfg,
        policy,
        args.episodes,
        args.seed,
        args.side,
        args.batch_size,
        progress=not args.no_progress,
        command=command_line("crane_mjx.evaluate", argv),
    )
    result["env_overrides"] = overrides
    print(format_result(result))
    if args.json:
        files.write_json(args.json, result)
        print(f"wrote {args.json}")
    if args.traces:
        save_traces(batch, args.traces)
        print(f"wrote {args.traces}")
    return 0


def format_result(result: dict) -> str:
    m = result["metrics"]
    te, td, sw = m["tracking_error_m"], m["tube_delta_m"], m["swing_angle_deg"]
    lo, hi = m["success_ci95"]

    def f(x, nd=3):
        return "n/a" if x is None else f"{x:.{nd}f}"

    return "\n".join(
        [
            f"{result['configuration']}  scale {result['scale_range']}  {result.get('backend', 'mjx')} physics  "
            f"{result.get('actuator', 'pid')} actuators  perception {'on' if result.get('perception') else 'off'}  "
            f"{m['episodes']} episodes "
            f"({m['episodes_left']} left / {m['episodes_right']} right), seed {result['seed']}",
            f"  success         {100 * m['success_rate']:.1f} %  (95 % CI {100 * lo:.1f}-{100 * hi:.1f} %)",
            f"  tracking error  mean {f(te['mean'])}  std {f(te['std'])}  [700,1200) {f(te['mean_window'])} "
            f"± {f(te['std_window'])} m",
            f"  swing angle     @lift {f(sw['mean_at_lift'])} ± {f(sw['std_at_lift'])}  [700,1200) "
            f"{f(sw['mean_window'])} ± {f(sw['std_window'])} deg",
            f"  tube delta      mean {f(td['mean'])}  std {f(td['std'])}  [700,1200) {f(td['mean_window'])} "
            f"± {f(td['std_window'])} m",
            f"  terminations    {result['termination_causes']}",
            f"  time            {result['timing']['wall_time_s']:.0f} s "
            f"({result['timing']['compile_s']:.0f} s compile)",
        ]
    )


if __name__ == "__main__":
    sys.exit(main())
