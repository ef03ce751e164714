"""Why episodes fail, per randomisation group: each episode's outcome in one category, with what the traces say
about it (the TCP's sag against its reference in segment B, the swing, the container's height and tilt).

    python -m crane_mjx.study.failures [--policies experiments/policies_paper] [--lift-bias 0.03] \\
        [--episodes 300] [--backend native] [--out experiments/diagnostics/failures]

For the nominal controller (tracking + anti-swing), every full-system policy of ``--policies``
(``tracking_antiswing_rrl`` and ``tracking_antiswing_rrl__<tag>``) and a hand-written residual per
``--lift-bias`` speed (``sim.scripted.lift_bias``: the joint velocities that move the TCP straight up at v m/s,
acting where the policy's residual acts, segment B), on the study's episodes of each scale group (the same
seed and episodes as ``crane_mjx.sweep``, so an episode's outcome here is its outcome there). Writes
``failures.json`` (counts, per-category means, every episode's category), ``failures.md`` and ``failures.png``.

Categories (``CATEGORIES``), in the order an episode goes through the task:
  lifted            -- the container above 0.5 m and level (the study's success);
  ended_in_a        -- terminated (or ran out of time) before segment B, the approach;
  ended_in_b        -- before segment C: the hooks never finished the horizontal insertion;
  rings_missed      -- segment C reached, the container never rose 5 cm: the hooks were not in the rings;
  lifted_unlevel    -- the container rose but was never above 0.5 m and within 10 degrees of level at once
                       (one ring caught, or it slipped off).
The termination cause (``sim.terminations``) is given beside each.
"""

from __future__ import annotations

import argparse
import pathlib
import sys

import numpy as np

import crane_mjx  # noqa: F401  (XLA flags before JAX)
from crane_mjx import cli, files
from crane_mjx.errors import UserError
from crane_mjx.study.figures import CONTROL_DT, _plt
from crane_mjx.study.plan import GROUPS, group_label

CATEGORIES = ("lifted", "ended_in_a", "ended_in_b", "rings_missed", "lifted_unlevel")
ROSE_M = 0.05  # container height (m) above which it counts as having left the ground


def episode_features(batch) -> dict[str, np.ndarray]:
    """Per episode (B,): the category index into CATEGORIES and the traces' summaries, from an ``EpisodeBatch``
    with the runner's full traces (``study.runner.run_episodes``)."""
    from crane_mjx.sim.trajectory import SEGMENT_A, SEGMENT_B

    alive = batch.alive
    tr = batch.traces
    segment = np.where(alive, tr["segment"], -1).astype(int)
    in_b = alive & (segment == SEGMENT_B)
    z_error = tr["tcp"][..., 2] - tr["ref"][..., 2]  # (T, B): < 0 where the TCP hangs below its reference
    xy_error = np.linalg.norm(tr["tcp"][..., :2] - tr["ref"][..., :2], axis=-1)
    last = np.maximum(alive.sum(axis=0) - 1, 0)  # the index of each episode's last step
    columns = np.arange(alive.shape[1])
    end_segment = segment[last, columns]
    height_alive = np.where(alive, tr["container_height"], -np.inf)
    highest = height_alive.argmax(axis=0)  # each episode's step of greatest container height
    height = height_alive[highest, columns]
    category = np.select(
        [
            batch.success,
            end_segment == SEGMENT_A,
            end_segment == SEGMENT_B,
            height < ROSE_M,
        ],
        [0, 1, 2, 3],
        default=4,
    )
    b_steps = in_b.sum(axis=0)

    def mean_in_b(x):
        return np.where(b_steps > 0, np.where(in_b, x, 0.0).sum(axis=0) / np.maximum(b_steps, 1), np.nan)

    # the sag at the end of segment B: where the hooks are when the lift begins
    last_b = np.where(b_steps > 0, np.where(in_b, np.arange(alive.shape[0])[:, None], -1).max(axis=0), 0)
    return {
        "category": category.astype(int),
        "cause": np.asarray(batch.cause_names),
        "success": batch.success.astype(bool),
        "side": batch.side,
        "length_s": batch.length * CONTROL_DT,
        "sag_b_mean_m": mean_in_b(z_error),
        "sag_end_of_b_m": np.where(b_steps > 0, z_error[last_b, columns], np.nan),
        "xy_error_b_mean_m": mean_in_b(xy_error),
        "swing_max_deg": np.degrees(np.where(alive, tr["swing_angle"], 0.0).max(axis=0)),
        "container_height_max_m": height,
        "container_tilt_at_max_height_deg": np.degrees(tr["container_tilt"][highest, columns]),
    }


def summarize(features: dict[str, np.ndarray]) -> dict:
    """Counts per category (with the termination causes inside each) and each summary's mean per category."""
    out = {"episodes": int(features["category"].size), "categories": {}}
    numeric = [k for k, v in features.items() if k not in ("category", "cause", "success", "side")]
    for index, name in enumerate(CATEGORIES):
        mask = features["category"] == index
        causes, counts = np.unique(features["cause"][mask], return_counts=True)
        entry = {
            "count": int(mask.sum()),
            "left": int((mask & (features["side"] > 0)).sum()),
            "right": int((mask & (features["side"] < 0)).sum()),
            "causes": {str(c): int(n) for c, n in zip(causes, counts, strict=True)},
        }
        for key in numeric:
            values = features[key][mask]
            values = values[np.isfinite(values)]
            entry[key] = float(values.mean()) if values.size else None
        out["categories"][name] = entry
    return out


def markdown(results: list[dict]) -> str:
    """One row per controller and group: the episodes of each category (their causes), the mean sag."""
    head = ["controller", "group", *CATEGORIES, "sag end of B, lifted / not (mm)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in results:
        cats = r["summary"]["categories"]
        cells = []
        for name in CATEGORIES:
            c = cats[name]
            causes = ", ".join(f"{k} {v}" for k, v in sorted(c["causes"].items()) if k != "time_limit")
            cells.append(f"{c['count']}" + (f" ({causes})" if causes and name != "lifted" else ""))
        sag = r["sag_end_of_b_mm"]
        sag_text = " / ".join("–" if v is None else f"{v:+.0f}" for v in (sag["lifted"], sag["not_lifted"]))
        lines.append("| " + " | ".join([r["controller"], group_label(r["group"]), *cells, sag_text]) + " |")
    return "\n".join(lines) + "\n"


def _sag_by_outcome(features) -> dict:
    sag = features["sag_end_of_b_m"]
    out = {}
    for name, mask in (("lifted", features["success"]), ("not_lifted", ~features["success"])):
        values = sag[mask & np.isfinite(sag)]
        out[name] = float(values.mean() * 1000) if values.size else None
    return out


def figure(results: list[dict], features: dict, path=None):
    """(left) each controller's episodes per category and group, stacked; (right) the TCP's height against its
    reference at the end of segment B per group, lifted and failed episodes apart, nominal controller and
    the first policy."""
    plt = _plt()
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(13, 5.2), gridspec_kw={"width_ratios": [1.4, 1]})
    labels = [f"{r['controller']}\n{group_label(r['group'])}" for r in results]
    bottom = np.zeros(len(results))
    for index, name in enumerate(CATEGORIES):
        counts = np.array([r["summary"]["categories"][name]["count"] for r in results], float)
        ax.barh(labels, counts, left=bottom, color=f"C{index}", label=name.replace("_", " "))
        bottom += counts
    ax.invert_yaxis()
    ax.set_xlabel("episodes")
    ax.tick_params(axis="y", labelsize=7)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("outcome of every episode")
    shown = [r for r in results if r["controller"] in {results[0]["controller"], _first_policy(results)}]
    positions, data, colors = [], [], []
    for k, r in enumerate(shown):
        f = features[(r["controller"], r["group"])]
        for j, (mask, color) in enumerate(((f["success"], "C0"), (~f["success"], "C3"))):
            values = f["sag_end_of_b_m"][mask]
            values = values[np.isfinite(values)] * 1000
            if values.size:
                positions.append(3 * k + j)
                data.append(values)
                colors.append(color)
    if data:
        parts = ax2.violinplot(data, positions=positions, showmedians=True, widths=0.9)
        for body, color in zip(parts["bodies"], colors, strict=True):
            body.set_facecolor(color)
    ax2.set_xticks([3 * k + 0.5 for k in range(len(shown))])
    ax2.set_xticklabels([f"{r['controller']}\n{group_label(r['group'])}" for r in shown], fontsize=6, rotation=30)
    ax2.axhline(0.0, color="k", lw=0.6)
    ax2.set_ylabel("TCP z − reference z at the end of segment B (mm)")
    ax2.set_title("sag at the insertion (blue: lifted, red: not)")
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=110)
        plt.close(fig)
    return fig


def _first_policy(results) -> str | None:
    return next((r["controller"] for r in results if r["kind"] == "policy"), None)


def parse_args(argv=None) -> argparse.Namespace:
    p = cli.ArgumentParser(
        prog="python -m crane_mjx.study.failures",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--policies", type=pathlib.Path, default=pathlib.Path("experiments/policies_paper"))
    p.add_argument(
        "--lift-bias",
        type=float,
        nargs="*",
        default=[0.03],
        help="upward TCP speeds (m/s) of the hand-written residual in segment B, one controller each (default 0.03)",
    )
    p.add_argument("--episodes", type=int, default=300, help="episodes per group, half left, half right (default 300)")
    p.add_argument("--seed", type=int, default=0, help="the study's episode seed (default 0, as the sweep's)")
    p.add_argument("--episode-steps", type=int, default=None, help="time limit (default: the paper's 1300)")
    p.add_argument("--groups", nargs="+", default=list(GROUPS), choices=list(GROUPS))
    p.add_argument("--backend", choices=cli.BACKEND_CHOICES, default="native", help="physics engine (default native)")
    p.add_argument("--out", type=pathlib.Path, default=pathlib.Path("experiments/diagnostics/failures"))
    p.add_argument("--no-progress", action="store_true")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    from crane_mjx.provenance import command_line, environment_info, git_commit
    from crane_mjx.sim.config import SCALE_GROUPS
    from crane_mjx.study.conditions import check_episodes, eval_env_config, load_policy

    try:
        batch_size = check_episodes(args.episodes, None)
        if args.episode_steps is not None and args.episode_steps < 1:
            raise UserError(f"--episode-steps must be >= 1, got {args.episode_steps}")
        if any(v < 0 for v in args.lift_bias):
            raise UserError(f"--lift-bias speeds must be >= 0 m/s, got {args.lift_bias}")
        paths = sorted(args.policies.glob("tracking_antiswing_rrl*")) if args.policies.is_dir() else []
        if not paths:
            raise UserError(f"--policies {args.policies} holds no tracking_antiswing_rrl* policy")
        policies = [(p.name, load_policy(p)) for p in paths]
    except UserError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    cli.note_engine(args.backend)
    import jax

    from crane_mjx.fields import replace
    from crane_mjx.sim.env import CraneLiftEnv
    from crane_mjx.sim.scripted import lift_bias
    from crane_mjx.study.runner import run_episodes

    controllers = [("tracking_antiswing (nominal)", "nominal", None)]
    controllers += [(name, "policy", policy) for name, policy in policies]
    controllers += [(f"lift bias {v * 1000:.0f} mm/s", "scripted", v) for v in args.lift_bias]
    steps = args.episode_steps
    # the hand-written residual acts as the policies' does (their residual config: scale, segment B)
    residual_env = eval_env_config(policies[0][1], episode_steps=steps, backend=args.backend)
    envs, scripted, results, features = {}, {}, [], {}
    for controller, kind, what in controllers:
        for group in args.groups:
            scale = SCALE_GROUPS[group]
            if kind == "policy":
                cfg = eval_env_config(what, scale_range=scale, episode_steps=steps, backend=args.backend)
            elif kind == "scripted":
                cfg = replace(residual_env, **{"randomization.scale_range": tuple(scale)})
            else:
                cfg = eval_env_config(
                    None, antiswing=True, scale_range=scale, episode_steps=steps, backend=args.backend
                )
            key = (kind, cfg.residual)  # one env per controller kind: its compiled programs serve every group
            if key not in envs:
                envs[key] = CraneLiftEnv(cfg)
            env = envs[key]
            if kind == "scripted" and what not in scripted:
                scripted[what] = jax.jit(jax.vmap(lift_bias(env, what)))
            fn = what.fn if kind == "policy" else scripted.get(what)
            batch = run_episodes(
                env,
                args.seed,
                args.episodes,
                policy=fn,
                batch_size=batch_size,
                progress=not args.no_progress,
                desc=f"{controller} {group}",
                scale_range=scale,
            )
            f = episode_features(batch)
            features[(controller, group)] = f
            results.append(
                {
                    "controller": controller,
                    "kind": kind,
                    "group": group,
                    "scale_range": list(scale),
                    **({"policy": {"path": str(what.path), "step": what.step}} if kind == "policy" else {}),
                    **({"lift_bias_m_per_s": what} if kind == "scripted" else {}),
                    "success_rate": float(f["success"].mean()),
                    "summary": summarize(f),
                    "sag_end_of_b_mm": _sag_by_outcome(f),
                    "episode_category": [CATEGORIES[i] for i in f["category"]],
                    "simulation_s": batch.wall_time,
                }
            )
            print(
                f"{controller:32s} {group:15s} lifted {f['success'].mean():6.1%}  "
                + ", ".join(f"{name} {results[-1]['summary']['categories'][name]['count']}" for name in CATEGORIES[1:]),
                flush=True,
            )
    args.out.mkdir(parents=True, exist_ok=True)
    files.write_json(
        args.out / "failures.json",
        {
            "command": command_line("crane_mjx.study.failures", argv),
            "git_commit": git_commit(),
            "environment": environment_info(),
            "backend": args.backend,
            "episodes": args.episodes,
            "seed": args.seed,
            "categories": list(CATEGORIES),
            "results": results,
        },
    )
    files.write_text(args.out / "failures.md", markdown(results))
    figure(results, features, args.out / "failures.png")
    print(f"wrote {args.out / 'failures.json'}, failures.md, failures.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
