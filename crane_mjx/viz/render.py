"""Render episodes to MP4 or GIF: the nominal controller, a trained residual policy, or both side by side.

    python -m crane_mjx.render                                   # episode 0 of the study, nominal, runs/render/
    python -m crane_mjx.render --policy experiments/policies/tracking_antiswing_rrl --episode 17
    python -m crane_mjx.render --policy experiments/policies/tracking_antiswing_rrl --compare --episode gained \\
        --out runs/render/gained.mp4                             # the first episode RRL lifts and nominal does not
    python -m crane_mjx.render --view wide --width 320 --height 240 --fps 10 --start 8 --end 22 --out clip.gif

Episode i is episode i of ``crane_mjx.evaluate`` with the same ``--seed``, ``--episodes``, ``--side`` and
``--scale-range`` (the same container pose, start and randomised parameters): ``--compare`` therefore shows
the two controllers of one paired study episode. ``--episode gained`` / ``lost`` first runs both controllers
on all ``--episodes`` episodes and takes the first that only the policy (gained) or only the nominal controller
(lost) lifts. The episode is simulated first (MJX or native, batched like the study), then its recorded states
are drawn with ``mujoco.Renderer`` off-screen: rendering does not touch the simulation.

Needs an OpenGL library of the system (EGL from Mesa by default: ``apt-get install libegl1 libegl-mesa0
libgl1-mesa-dri``; ``MUJOCO_GL=osmesa`` uses ``libosmesa6``) and the ``render`` extra (imageio, imageio-ffmpeg).
Besides the video, ``<out>.json`` records the command, commit, episode, outcome, frame count, rendering speed
and file size.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import crane_mjx  # noqa: F401  (sets XLA flags before JAX initialises)
from crane_mjx import cli, files
from crane_mjx.errors import UserError

PICKS = ("gained", "lost")
MAX_SIZE = 4096


def parse_args(argv=None) -> argparse.Namespace:
    p = cli.ArgumentParser(
        prog="python -m crane_mjx.render", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    cli.add_episode_flags(
        p,
        episodes_help="episodes of the study the index refers to: sets the side of each (default 300)",
        antiswing_help="anti-swing of the nominal controller (default: on, or the policy's variant)",
    )
    p.add_argument(
        "--compare",
        action="store_true",
        help="the policy's nominal controller (top) and the policy (bottom) on the same episode, under "
        "the same conditions",
    )
    p.add_argument(
        "--episode", default="0", help="episode index of the study (default 0), or 'gained' / 'lost' with --compare"
    )
    p.add_argument(
        "--view",
        choices=("wide", "close", "both"),
        default="both",
        help="wide camera, close camera on hooks and rings, or both side by side (default)",
    )
    p.add_argument("--width", type=int, default=480, help="pixels per view (default 480)")
    p.add_argument("--height", type=int, default=360, help="pixels per view (default 360)")
    p.add_argument(
        "--fps",
        type=int,
        default=25,
        help="frames per second of simulated time (default 25; must divide the 50 Hz control rate)",
    )
    p.add_argument("--start", type=float, default=0.0, help="first second of the episode to show (default 0)")
    p.add_argument("--end", type=float, default=None, help="last second to show (default: the episode's end)")
    p.add_argument(
        "--out",
        type=pathlib.Path,
        default=None,
        help="video file, .mp4 or .gif (default runs/render/episode<i>[_compare].mp4)",
    )
    p.add_argument("--no-progress", action="store_true")
    return p.parse_args(argv)


def check_args(args) -> None:
    """Every flag's value, before anything is imported or compiled (one line naming the flag)."""
    from crane_mjx.viz import video

    if args.episodes < 1:
        raise UserError(f"--episodes must be >= 1, got {args.episodes}")
    if args.episode in PICKS:
        if not args.compare:
            raise UserError(f"--episode {args.episode} needs --compare (and --policy): it picks from both controllers")
    else:
        try:
            index = int(args.episode)
        except ValueError:
            raise UserError(f"--episode must be an index or one of {', '.join(PICKS)}, got {args.episode!r}") from None
        if not 0 <= index < args.episodes:
            raise UserError(f"--episode must be in [0, {args.episodes}) (--episodes), got {index}")
    if args.compare and args.policy is None:
        raise UserError("--compare needs --policy (the nominal controller is shown beside that policy)")
    for flag in ("width", "height"):
        value = getattr(args, flag)
        if not 64 <= value <= MAX_SIZE or value % 2:
            raise UserError(f"--{flag} must be an even number of pixels in [64, {MAX_SIZE}], got {value}")
    if args.fps < 1 or 50 % args.fps:
        raise UserError(f"--fps must divide the 50 Hz control rate (50, 25, 10, 5, 2 or 1), got {args.fps}")
    if args.start < 0:
        raise UserError(f"--start must be >= 0 s, got {args.start}")
    if args.end is not None and args.end <= args.start:
        raise UserError(f"--end must be after --start ({args.start} s), got {args.end}")
    if args.episode_steps is not None and args.episode_steps < 1:
        raise UserError(f"--episode-steps must be >= 1, got {args.episode_steps}")
    if args.out is not None:
        video.check_path(args.out)
    lo, hi = args.scale_range
    if not 0 < lo <= hi:
        raise UserError(f"--scale-range must be 0 < LO <= HI, got {lo} {hi}")
    env_overrides(args)  # a malformed --set item: one line before anything is imported


def env_overrides(args) -> dict:
    """``--set`` items as {dotted key: value} (ConfigError naming a bad one; imports neither mujoco nor jax)."""
    from crane_mjx.fields import parse_set

    return dict(parse_set(item) for item in args.set)


def default_out(args) -> pathlib.Path:
    name = f"episode{args.episode}" + ("_compare" if args.compare else "")
    return pathlib.Path("runs/render") / f"{name}.mp4"


def pick_episode(rows, args, progress: bool) -> tuple[int, dict]:
    """The first study episode that only the policy (gained) or only the nominal controller (lost) lifts."""
    import numpy as np

    from crane_mjx.study.runner import run_episodes

    success = []
    for row in rows:
        batch = run_episodes(
            row["env"],
            args.seed,
            args.episodes,
            side=args.side,
            policy=row["fn"],
            batch_size=min(args.episodes, 150),
            progress=progress,
            desc=f"search {row['name']}",
            scale_range=tuple(args.scale_range),
        )
        success.append(batch.success)
    nominal, policy = success
    wanted = (~nominal & policy) if args.episode == "gained" else (nominal & ~policy)
    found = np.nonzero(wanted)[0]
    counts = {
        "gained": int(np.sum(~nominal & policy)),
        "lost": int(np.sum(nominal & ~policy)),
        "nominal_success": int(nominal.sum()),
        "policy_success": int(policy.sum()),
        "episodes": args.episodes,
    }
    if found.size == 0:
        raise UserError(
            f"--episode {args.episode}: no such episode among the {args.episodes} (gained "
            f"{counts['gained']}, lost {counts['lost']})"
        )
    return int(found[0]), counts


def build_rows(args, policy) -> list[dict]:
    """One row per controller shown: its env (the paper's task, like evaluate), its policy function, its title."""
    from crane_mjx.sim.config import PRESETS
    from crane_mjx.sim.env import CraneLiftEnv
    from crane_mjx.study.conditions import conditions_of, eval_env_config

    antiswing = None if args.antiswing is None else args.antiswing == "on"
    overrides = env_overrides(args)
    rows = []
    if policy is None or args.compare:
        nominal_overrides = overrides
        if policy is not None:
            antiswing = PRESETS[policy.train_config.variant]().antiswing.enabled
            nominal_overrides = {**conditions_of(policy.env_config), **overrides}  # the policy's conditions
        cfg = eval_env_config(
            None, antiswing, tuple(args.scale_range), args.episode_steps, args.backend, nominal_overrides
        )
        rows.append(
            {
                "name": "nominal",
                "env": CraneLiftEnv(cfg),
                "fn": None,
                "title": "nominal: tracking" + (" + anti-swing" if cfg.antiswing.enabled else ""),
            }
        )
    if policy is not None:
        cfg = eval_env_config(policy, antiswing, tuple(args.scale_range), args.episode_steps, args.backend, overrides)
        rows.append(
            {
                "name": "policy",
                "env": CraneLiftEnv(cfg),
                "fn": policy.fn,
                "title": "RRL: tracking" + (" + anti-swing" if cfg.antiswing.enabled else "") + " + residual",
            }
        )
    return rows


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        check_args(args)
        from crane_mjx.viz import gl, video

        out = args.out or default_out(args)
        lock = files.FolderLock(out.parent, "render folder").acquire()  # one writer per folder  # noqa: F841
        video.check_writer_installed(out)
        gl_backend = gl.prepare()  # before the first import of mujoco
        from crane_mjx import _xla
        from crane_mjx.study.conditions import load_policy

        _xla.enable_compilation_cache()
        args.backend = cli.resolve_backend(args.backend)  # the engine used, as the record names it
        antiswing = None if args.antiswing is None else args.antiswing == "on"
        policy = None if args.policy is None else load_policy(args.policy, args.checkpoint, antiswing)
        rows = build_rows(args, policy)
        # the renderer opens before any compilation: a missing GL library fails in seconds
        from crane_mjx.viz.scene import EpisodeRenderer, render_model

        env0 = rows[0]["env"]
        views = ("wide", "close") if args.view == "both" else (args.view,)
        renderer = EpisodeRenderer(
            render_model(env0.cfg.model_path), env0.model.container_qpos, args.width, args.height, views, gl_backend
        )
    except UserError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    cli.note_engine(args.backend)
    try:
        return _render(args, rows, renderer, out, policy, argv)
    except UserError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    finally:
        renderer.close()


def _render(args, rows, renderer, out: pathlib.Path, policy, argv) -> int:
    import numpy as np

    from crane_mjx import files
    from crane_mjx.provenance import command_line, environment_info, git_commit
    from crane_mjx.sim import terminations
    from crane_mjx.study.runner import run_episodes, split_sides
    from crane_mjx.viz import scene, video

    progress = not args.no_progress
    search = None
    if args.episode in PICKS:
        episode, search = pick_episode(rows, args, progress)
        print(
            f"episode {episode}: the first of {args.episodes} that only the "
            f"{'policy' if args.episode == 'gained' else 'nominal controller'} lifts "
            f"(gained {search['gained']}, lost {search['lost']})"
        )
    else:
        episode = int(args.episode)
    for row in rows:
        row["batch"] = run_episodes(
            row["env"],
            args.seed,
            args.episodes,
            side=args.side,
            policy=row["fn"],
            progress=progress,
            desc=f"simulate {row['name']}",
            episodes=[episode],
            record_qpos=True,
            scale_range=tuple(args.scale_range),
        )
    control_dt = rows[0]["env"].cfg.control_dt
    stride = round(1.0 / (args.fps * control_dt))
    lengths = [int(row["batch"].length[0]) for row in rows]
    first = min(int(round(args.start / control_dt)), max(lengths) - 1)
    last = max(lengths) if args.end is None else min(max(lengths), int(round(args.end / control_dt)))
    steps = list(range(first, last, stride)) or [first]
    side = "left" if split_sides(args.episodes, args.side)[episode] > 0 else "right"
    causes = list(terminations.TERMS)
    qpos0 = rows[0]["batch"].traces["qpos"][0, 0]
    container_start, yaw_start = scene.container_pose(qpos0, renderer.container_qpos)

    writer = video.VideoWriter(out, args.fps)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(steps), desc=f"render {out.name}", unit="frame", mininterval=2.0)
    t0 = time.perf_counter()
    try:
        for k in steps:
            tiles = []
            for row, length in zip(rows, lengths):
                batch = row["batch"]
                t = min(k, length - 1)
                values = scene.overlay_values(batch.traces, 0, t, control_dt)
                done = None
                if k >= length - 1:
                    cause = causes[int(batch.cause[0])]
                    done = (
                        f"lifted at {values['time_s']:.1f} s"
                        if batch.success[0]
                        else f"not lifted: {cause.replace('_', ' ')} at {values['time_s']:.1f} s"
                    )
                images = renderer.frame(batch.traces["qpos"][t, 0], container_start, yaw_start)
                images[0] = scene.draw_text(
                    images[0], scene.overlay_lines(values, row["title"], done, f"episode {episode}, {side}")
                )
                if len(images) > 1:
                    images[1] = scene.draw_text(images[1], [("close-up: hooks and rings", scene.TEXT)])
                tiles.append(np.concatenate(images, axis=1))
            writer.append(np.concatenate(tiles, axis=0))
            if bar is not None:
                bar.update(1)
        seconds = time.perf_counter() - t0
        size = writer.close()
    except BaseException:
        writer.abort()
        raise
    finally:
        if bar is not None:
            bar.close()
    outcome = {
        row["name"]: {
            "success": bool(row["batch"].success[0]),
            "length_steps": length,
            "termination": causes[int(row["batch"].cause[0])],
            "lift_step": int(row["batch"].lift_step[0]),
        }
        for row, length in zip(rows, lengths)
    }
    record = {
        "video": out.name,
        "episode": episode,
        "side": side,
        "seed": args.seed,
        "episodes": args.episodes,
        "scale_range": list(args.scale_range),
        "backend": args.backend,
        "env_overrides": env_overrides(args),
        "actuator": rows[-1]["env"].cfg.actuator.model,
        "perception": rows[-1]["env"].cfg.perception.enabled,
        "policy": None if policy is None else {"path": str(policy.path), "step": policy.step},
        "outcome": outcome,
        "search": search,
        "frames": len(steps),
        "fps": args.fps,
        "view": args.view,
        "frame_size": [args.height * len(rows), args.width * (2 if args.view == "both" else 1)],
        "render_s": seconds,
        "frames_per_s": len(steps) / max(seconds, 1e-9),
        "images_per_s": len(steps) * len(rows) * len(renderer.views) / max(seconds, 1e-9),
        "bytes": size,
        "command": command_line("crane_mjx.render", argv),
        "git_commit": git_commit(),
        "environment": environment_info(),
    }
    files.write_json(out.with_name(out.name + ".json"), record)
    summary = ", ".join(f"{name} {'lifted' if o['success'] else 'not lifted'}" for name, o in outcome.items())
    print(f"episode {episode} ({side}): {summary}")
    print(
        f"wrote {out} ({size / 1e6:.2f} MB, {len(steps)} frames at {args.fps} fps; rendered at "
        f"{record['frames_per_s']:.1f} frames/s) and {out.name}.json"
    )
    return 0
