"""The study's episodes beyond the paper: under hydraulic actuation, and under perception noise of several levels.

    python -m crane_mjx.beyond_paper [--levels 0 0.5 1 2 4] [--episodes 300] [--backend auto]
        [--policies experiments/policies] [--policy NAME=RUN ...] [--configurations NAME ...]
        [--conditions paper hydraulic perception hydraulic-effects] [--out experiments/beyond_paper] [--resume]

For every configuration (the nominal controller with and without anti-swing, each residual policy found
under ``--policies`` (trained with ideal actuators and the exact pose) and each ``--policy NAME=RUN`` (a run or
exported policy folder, e.g. one trained under hydraulics); ``--configurations`` keeps only the named ones) the
study's episodes (seed 0, training scale range, half left / half right) are run under each condition group:

* ``paper``: ideal joint actuators, the exact container pose (the reference of the pairs; always run);
* ``hydraulic``: ``actuator.model=hydraulic`` (``crane_mjx.sim.hydraulics``, its documented defaults and ranges);
* ``perception``: perception on at each ``--levels`` value: every standard deviation of ``PerceptionConfig``
  (bias and per-step noise of position, height, yaw) multiplied by the level, the latency at its default
  0.1 s. Level 1 is the documented default; level 0 leaves only the latency and the re-planning;
* ``hydraulic-effects``: the hydraulic model with one effect removed ("hydraulic without delay", ...) and with
  only one effect left ("hydraulic: delay only", ...) (``EFFECT_OFF``), to see which effect costs.

Every condition sets both the actuators and the perception, so a policy trained under hydraulics is run under
each condition too. Each row: success with its Wilson interval and, against the same configuration in the
paper's conditions, the episodes lost and gained with the exact McNemar p; a policy's row is also paired with
its nominal controller (the one its variant wraps) under the same condition. Writes ``study.json``, ``study.md``
and ``perception_curve.png`` (when perception levels ran) into ``--out``; the commit recorded is the one the run
started from. ``python scripts/beyond_paper_study.py``, the command the committed studies record, runs this module.
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import sys
import time

import crane_mjx  # noqa: F401  (XLA flags before JAX)
from crane_mjx import cli
from crane_mjx.provenance import command_line
from crane_mjx.sim.config import REPO_ROOT as ROOT
from crane_mjx.study.plan import NOMINAL_OF

STD_FIELDS = (
    "position_bias_std",
    "height_bias_std",
    "yaw_bias_std",
    "position_noise_std",
    "height_noise_std",
    "yaw_noise_std",
)


def level_overrides(level: float) -> dict:
    from crane_mjx.sim.config import PerceptionConfig

    default = PerceptionConfig()
    out = {"actuator.model": "pid", "perception.enabled": True}
    out.update({f"perception.{name}": level * getattr(default, name) for name in STD_FIELDS})
    return out


# Config overrides (dotted keys) that remove one effect of the hydraulic model (crane_mjx.sim.hydraulics) each:
# the hydraulic model with all five removed passes the command through unchanged (tests/test_hydraulics.py).
EFFECT_OFF: dict[str, dict] = {
    "delay": {"actuator.delay_steps": 0},
    # 1 - exp(-dt / T) is exactly 1 in float32 for T <= 1e-6 s (x 1.5 at most) and a control step of 1e-4 s or more
    "spool lag": {"actuator.spool_time_constant": 1e-6},
    "deadband": {"actuator.deadband": 0.0, "actuator.deadband_range": (0.0, 0.0)},
    "load drop": {"actuator.load_dependent_speed": False},
    "flow sharing": {"actuator.pump_flow": 1e9, "actuator.pump_flow_range": (1e9, 1e9)},  # no demand reaches it
}


def effect_overrides(without: tuple[str, ...] = (), only: str | None = None) -> dict:
    """Overrides for ``actuator.model = "hydraulic"`` with the effects in ``without`` removed, or with every
    effect but ``only`` removed."""
    names = tuple(EFFECT_OFF) if only is None else tuple(e for e in EFFECT_OFF if e != only)
    removed = without if only is None else names
    unknown = sorted(set(removed) - set(EFFECT_OFF)) + ([only] if only is not None and only not in EFFECT_OFF else [])
    if unknown:
        raise ValueError(f"unknown hydraulic effect(s) {unknown}; known: {list(EFFECT_OFF)}")
    out = {"actuator.model": "hydraulic"}
    for effect in removed:
        out.update(EFFECT_OFF[effect])
    return out


CONDITION_GROUPS = ("paper", "hydraulic", "perception", "hydraulic-effects")
IDEAL = {"actuator.model": "pid", "perception.enabled": False}


def conditions_for(groups, levels) -> list[tuple[str, float | None, dict]]:
    """(name, perception level or None, overrides) of every condition of the groups; "paper" first."""
    out = [("paper", None, dict(IDEAL))]
    if "hydraulic" in groups:
        out.append(("hydraulic", None, {**IDEAL, **effect_overrides()}))
    if "hydraulic-effects" in groups:
        for effect in EFFECT_OFF:
            out.append((f"hydraulic without {effect}", None, {**IDEAL, **effect_overrides(without=(effect,))}))
        for effect in EFFECT_OFF:
            out.append((f"hydraulic: {effect} only", None, {**IDEAL, **effect_overrides(only=effect)}))
    if "perception" in groups:
        out += [(f"perception level {level:g}", level, level_overrides(level)) for level in levels]
    return out


def same_code(a: str | None, b: str | None) -> bool:
    """Whether two commits (``-dirty`` refused) run the same code: no change to the package, the models, the
    scripts or the pins between them (committed results, policies and prose may differ)."""
    import subprocess

    if not a or not b or a.endswith("-dirty") or b.endswith("-dirty"):
        return False
    if a == b:
        return True
    diff = subprocess.run(
        [
            "git",
            "diff",
            "--quiet",
            a,
            b,
            "--",
            "crane_mjx",
            "models",
            "scripts",
            "pyproject.toml",
            "constraints-cpu.txt",
        ],
        cwd=ROOT,
        capture_output=True,
    )
    return diff.returncode == 0


def parse_policy(item: str) -> tuple[str, pathlib.Path]:
    name, sep, path = item.partition("=")
    if not sep or not name or not path:
        raise ValueError(f"--policy needs NAME=RUN, got {item!r}")
    return name, pathlib.Path(path)


def main(argv=None) -> int:
    p = cli.ArgumentParser(
        prog="python -m crane_mjx.beyond_paper",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--levels", type=float, nargs="+", default=[0.0, 0.5, 1.0, 2.0, 4.0])
    p.add_argument("--episodes", type=int, default=300)
    p.add_argument("--backend", choices=cli.BACKEND_CHOICES, default="auto", help=cli.BACKEND_HELP)
    p.add_argument("--policies", type=pathlib.Path, default=ROOT / "experiments" / "policies")
    p.add_argument(
        "--policy",
        action="append",
        default=[],
        metavar="NAME=RUN",
        help="one more residual policy (a run or exported folder) under the name NAME; repeatable",
    )
    p.add_argument(
        "--configurations", nargs="+", default=None, metavar="NAME", help="run only these configurations (default: all)"
    )
    p.add_argument("--conditions", nargs="+", choices=CONDITION_GROUPS, default=["paper", "hydraulic", "perception"])
    p.add_argument("--out", type=pathlib.Path, default=ROOT / "experiments" / "beyond_paper")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue a killed study in --out (same code and settings): skip the rows it has",
    )
    p.add_argument(
        "--retabulate",
        action="store_true",
        help="rewrite study.md and the figure from an existing --out/study.json (no simulation)",
    )
    args = p.parse_args(argv)
    if args.retabulate:
        import json

        study = json.loads((args.out / "study.json").read_text())
        rows = study["rows"]
        from crane_mjx import files

        files.write_text(args.out / "study.md", header(study) + table(rows))
        figure(rows, args.out / "perception_curve.png")
        print(f"wrote {args.out}/study.md and the figure, if any")
        return 0
    try:
        extra = [parse_policy(item) for item in args.policy]
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if any(level < 0 for level in args.levels) or args.episodes < 2:
        print("error: --levels must be >= 0 and --episodes >= 2", file=sys.stderr)
        return 2
    missing = [str(path) for _, path in extra if not path.exists()]
    if missing:
        print(f"error: --policy: no such run or policy folder: {', '.join(missing)}", file=sys.stderr)
        return 2
    from crane_mjx import files
    from crane_mjx.errors import UserError

    try:
        lock = files.FolderLock(args.out, "study").acquire()  # one writer per study folder  # noqa: F841
    except UserError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    args.backend = cli.resolve_backend(args.backend)  # the engine used, as the study records it

    from crane_mjx import files
    from crane_mjx.provenance import git_commit

    commit = git_commit()  # the code that runs (a commit made while the study runs does not change it)
    from crane_mjx.provenance import environment_info
    from crane_mjx.study.conditions import eval_env_config, load_policy
    from crane_mjx.study.evaluate import evaluate
    from crane_mjx.study.metrics import mcnemar_exact

    controllers = [("tracking_antiswing", None, True), ("tracking", None, False)]
    for name in ("tracking_antiswing_rrl", "tracking_rrl"):
        if (args.policies / name).is_dir():
            controllers.append((name, args.policies / name, None))
    controllers += [(name, path, None) for name, path in extra]
    if args.configurations is not None:
        unknown = sorted(set(args.configurations) - {c[0] for c in controllers})
        if unknown:
            print(f"error: --configurations: unknown {unknown}; known: {[c[0] for c in controllers]}", file=sys.stderr)
            return 2
        controllers = [c for c in controllers if c[0] in args.configurations]
    conditions = conditions_for(args.conditions, args.levels)
    from crane_mjx.sim.config import ActuatorConfig, PerceptionConfig

    t0 = time.perf_counter()
    command = command_line("crane_mjx.beyond_paper", argv)
    setting = {
        "git_commit": commit,
        "backend": args.backend,
        "episodes": args.episodes,
        "levels": args.levels,
        "conditions": args.conditions,
    }
    rows, wall_before = [], 0.0
    previous = args.out / "study.json"
    if args.resume and previous.exists():
        import json

        old = json.loads(previous.read_text())
        if (
            old.get("complete", True)
            or any(old.get(k) != v for k, v in setting.items() if k != "git_commit")
            or not same_code(old.get("git_commit"), commit)
        ):
            print(
                f"error: --resume: {previous} is complete, or its settings or code differ from this run's",
                file=sys.stderr,
            )
            return 2
        rows, wall_before = old["rows"], old["wall_s"]
        setting["resumed_at"] = [*old.get("resumed_at", []), commit]
        setting["git_commit"] = old["git_commit"]  # the code of every row (same_code checked that)
        print(f"resuming {previous}: {len(rows)} rows done", flush=True)
    done = {(r["configuration"], r["condition"]) for r in rows}

    def record(rows, complete: bool) -> dict:
        # study.json after every row (atomic): a killed study keeps its rows and continues with --resume
        out = {
            "command": command,
            **setting,
            "environment": environment_info(),
            "perception_level_1": dataclasses.asdict(PerceptionConfig()),
            "hydraulic": dataclasses.asdict(ActuatorConfig(model="hydraulic")),
            "rows": rows,
            "wall_s": wall_before + time.perf_counter() - t0,
            "date": time.strftime("%Y-%m-%d", time.gmtime()),
            "complete": complete,
        }
        files.write_json(args.out / "study.json", out)
        return out

    for name, path, antiswing in controllers:
        policy = None if path is None else load_policy(path)
        nominal = None
        if policy is not None:
            nominal = "tracking_antiswing" if policy.env_config.antiswing.enabled else "tracking"
        paper = next((r["success"] for r in rows if r["configuration"] == name and r["condition"] == "paper"), None)
        for condition, level, overrides in conditions:
            if (name, condition) in done:
                continue
            cfg = eval_env_config(policy, antiswing, (0.5, 1.5), None, args.backend, overrides)
            result, _ = evaluate(cfg, policy, args.episodes, seed=0, progress=False)
            m = result["metrics"]
            row = {
                "configuration": name,
                "policy": None if path is None else _relative(path),
                "nominal": nominal,
                "trained_under": None
                if policy is None
                else {"actuator": policy.env_config.actuator.model, "perception": policy.env_config.perception.enabled},
                "condition": condition,
                "level": level,
                "overrides": overrides,
                "success_rate": m["success_rate"],
                "success_ci95": m["success_ci95"],
                "termination_causes": result["termination_causes"],
                "success": result["success"],
                "wall_s": result["timing"]["wall_time_s"],
            }
            if paper is None:
                paper = result["success"]
            else:
                pair = mcnemar_exact(paper, result["success"])
                row.update(lost=pair["a_only"], gained=pair["b_only"], p_value=pair["p_value"])
            rows.append(row)
            record(rows, False)
            extra = (
                "" if "lost" not in row else f"  lost {row['lost']:3d} gained {row['gained']:3d} p {row['p_value']:.2g}"
            )
            print(
                f"{name:24s} {condition:22s} success {100 * row['success_rate']:5.1f} % "
                f"({100 * m['success_ci95'][0]:.1f}-{100 * m['success_ci95'][1]:.1f}){extra}",
                flush=True,
            )
    out = record(rows, True)
    files.write_text(args.out / "study.md", header(out) + table(rows))
    figure(rows, args.out / "perception_curve.png")
    print(f"wrote {args.out}/study.json, study.md and the figure, if any ({out['wall_s'] / 60:.1f} min)")
    return 0


def _relative(path: pathlib.Path) -> str:
    path = path.resolve()
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def header(study: dict) -> str:
    env = study.get("environment", {})
    return (
        f"`{study['command']}` at commit `{str(study['git_commit'])[:7]}`, {study.get('date', '')}, "
        f"{env.get('cpu', '')} ({env.get('cpu_count', '')} cores), {study['backend']} physics, "
        f"{study['episodes']} episodes per row, {study['wall_s'] / 60:.0f} min"
        + ("" if study.get("complete", True) else f"; stopped after {len(study['rows'])} rows (continue with --resume)")
        + ".\n\n"
    )


def table(rows) -> str:
    """Markdown table; a policy's row also pairs it with its nominal controller under the same condition."""
    from crane_mjx.study.metrics import mcnemar_exact

    by_key = {(r["configuration"], r["condition"]): r for r in rows}
    lines = [
        "| configuration | condition | success (95 % CI) | vs the paper's conditions: lost / gained (McNemar p) "
        "| policy vs its nominal controller, same condition: gained / lost (McNemar p) |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        lo, hi = r["success_ci95"]
        pair = "" if "lost" not in r else f"{r['lost']} / {r['gained']} ({r['p_value']:.2g})"
        against = ""
        nominal = by_key.get((r.get("nominal") or NOMINAL_OF.get(r["configuration"]), r["condition"]))
        if nominal is not None:
            m = mcnemar_exact(nominal["success"], r["success"])
            against = f"{m['b_only']} / {m['a_only']} ({m['p_value']:.2g})"
        lines.append(
            f"| {r['configuration']} | {r['condition']} | {100 * r['success_rate']:.1f} % "
            f"({100 * lo:.1f}–{100 * hi:.1f}) | {pair} | {against} |"
        )
    return "\n".join(lines) + "\n"


def figure(rows, path: pathlib.Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not any(r["level"] is not None for r in rows):
        return
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for name in dict.fromkeys(r["configuration"] for r in rows):
        mine = [r for r in rows if r["configuration"] == name and r["level"] is not None]
        x = [r["level"] for r in mine]
        y = [100 * r["success_rate"] for r in mine]
        err = [
            [100 * (r["success_rate"] - r["success_ci95"][0]) for r in mine],
            [100 * (r["success_ci95"][1] - r["success_rate"]) for r in mine],
        ]
        line = ax.errorbar(x, y, yerr=err, marker="o", capsize=3, label=name)
        paper = next(r for r in rows if r["configuration"] == name and r["condition"] == "paper")
        ax.axhline(100 * paper["success_rate"], color=line[0].get_color(), ls=":", lw=1)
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
