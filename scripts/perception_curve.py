"""Success against the perception noise level: the study's episodes under a perceived container pose.

    python scripts/perception_curve.py [--levels 0 0.5 1 2 4] [--episodes 300] [--backend native]
        [--policies experiments/policies] [--out experiments/perception]

For every configuration (the nominal controller with and without anti-swing, and each residual policy found
under ``--policies``) the study's episodes (seed 0, training scale range, half left / half right) are run with
perception off (the exact pose, the paper's case) and with perception on at each level: every standard
deviation of ``PerceptionConfig`` (bias and per-step noise, position, height, yaw) multiplied by the level,
the latency kept at its default (0.1 s). Level 1 is the documented default. Each row: success with its
Wilson interval, and the paired comparison against the same configuration with the exact pose (episodes
lost / gained, exact McNemar p). Writes ``curve.json``, ``curve.png`` and ``curve.md`` into ``--out``.
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import shlex
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import crane_mjx  # noqa: E402, F401  (XLA flags before JAX)

STD_FIELDS = ("position_bias_std", "height_bias_std", "yaw_bias_std", "position_noise_std", "height_noise_std",
              "yaw_noise_std")


def level_overrides(level: float) -> dict:
    from crane_mjx.sim.config import PerceptionConfig

    default = PerceptionConfig()
    out = {"perception.enabled": True}
    out.update({f"perception.{name}": level * getattr(default, name) for name in STD_FIELDS})
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--levels", type=float, nargs="+", default=[0.0, 0.5, 1.0, 2.0, 4.0])
    p.add_argument("--episodes", type=int, default=300)
    p.add_argument("--backend", choices=("mjx", "native"), default="native")
    p.add_argument("--policies", type=pathlib.Path, default=ROOT / "experiments" / "policies")
    p.add_argument("--out", type=pathlib.Path, default=ROOT / "experiments" / "perception")
    args = p.parse_args(argv)
    if any(level < 0 for level in args.levels) or args.episodes < 2:
        print("error: --levels must be >= 0 and --episodes >= 2", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)

    from crane_mjx import files
    from crane_mjx.provenance import git_commit
    from crane_mjx.study.evaluate import eval_env_config, evaluate, load_policy
    from crane_mjx.study.metrics import mcnemar_exact
    from crane_mjx.study.rollout import environment_info

    controllers = [("tracking_antiswing", None, True), ("tracking", None, False)]
    for name in ("tracking_antiswing_rrl", "tracking_rrl"):
        if (args.policies / name).is_dir():
            controllers.append((name, args.policies / name, None))
    rows = []
    t0 = time.perf_counter()
    for name, path, antiswing in controllers:
        policy = None if path is None else load_policy(path)
        exact = None
        for level in [None, *args.levels]:
            overrides = {} if level is None else level_overrides(level)
            cfg = eval_env_config(policy, antiswing, (0.5, 1.5), None, args.backend, overrides)
            result, _ = evaluate(cfg, policy, args.episodes, seed=0, progress=False)
            m = result["metrics"]
            row = {"configuration": name, "policy": None if path is None else str(path.relative_to(ROOT)),
                   "perception": "exact pose" if level is None else f"level {level:g}", "level": level,
                   "success_rate": m["success_rate"], "success_ci95": m["success_ci95"],
                   "termination_causes": result["termination_causes"], "success": result["success"],
                   "wall_s": result["timing"]["wall_time_s"]}
            if level is None:
                exact = result["success"]
            else:
                pair = mcnemar_exact(exact, result["success"])
                row.update(lost=pair["a_only"], gained=pair["b_only"], p_value=pair["p_value"])
            rows.append(row)
            extra = "" if level is None else f"  lost {row['lost']:3d} gained {row['gained']:3d} p {row['p_value']:.2g}"
            print(f"{name:24s} {row['perception']:12s} success {100 * row['success_rate']:5.1f} % "
                  f"({100 * m['success_ci95'][0]:.1f}-{100 * m['success_ci95'][1]:.1f}){extra}", flush=True)
    from crane_mjx.sim.config import PerceptionConfig

    default = dataclasses.asdict(PerceptionConfig())
    out = {"command": "python scripts/perception_curve.py " + shlex.join(sys.argv[1:] if argv is None else argv),
           "git_commit": git_commit(), "environment": environment_info(), "backend": args.backend,
           "episodes": args.episodes, "levels": args.levels, "level_1": default, "rows": rows,
           "wall_s": time.perf_counter() - t0, "date": time.strftime("%Y-%m-%d", time.gmtime())}
    files.write_json(args.out / "curve.json", out)
    files.write_text(args.out / "curve.md", table(rows))
    figure(rows, args.out / "curve.png")
    print(f"wrote {args.out}/curve.json, curve.md, curve.png ({out['wall_s'] / 60:.1f} min)")
    return 0


def table(rows) -> str:
    lines = ["| configuration | perception | success (95 % CI) | vs exact pose: lost / gained (McNemar p) |",
             "|---|---|---|---|"]
    for r in rows:
        lo, hi = r["success_ci95"]
        pair = "" if r["level"] is None else f"{r['lost']} / {r['gained']} ({r['p_value']:.2g})"
        lines.append(f"| {r['configuration']} | {r['perception']} | {100 * r['success_rate']:.1f} % "
                     f"({100 * lo:.1f}–{100 * hi:.1f}) | {pair} |")
    return "\n".join(lines) + "\n"


def figure(rows, path: pathlib.Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for name in dict.fromkeys(r["configuration"] for r in rows):
        mine = [r for r in rows if r["configuration"] == name and r["level"] is not None]
        x = [r["level"] for r in mine]
        y = [100 * r["success_rate"] for r in mine]
        err = [[100 * (r["success_rate"] - r["success_ci95"][0]) for r in mine],
               [100 * (r["success_ci95"][1] - r["success_rate"]) for r in mine]]
        line = ax.errorbar(x, y, yerr=err, marker="o", capsize=3, label=name)
        exact = next(r for r in rows if r["configuration"] == name and r["level"] is None)
        ax.axhline(100 * exact["success_rate"], color=line[0].get_color(), ls=":", lw=1)
    ax.set_xlabel("perception noise level (x the documented default; dotted: exact pose)")
    ax.set_ylabel("success (%)")
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
