"""Time-to-train from a training history: when did eval success reach a fraction of its plateau.

    python -m crane_mjx.curves experiments/policies/tracking_antiswing_rrl experiments/policies/tracking_rrl

A run's history is the list of evaluation rows in its ``train_summary.json`` (step, cumulative wall-clock
across resumes, eval success on the fixed evaluation episodes).  Definitions, stated because the numbers
depend on them:

* **plateau**: the mean eval success of the last ``window`` share of the evaluations (at least
  ``MIN_WINDOW`` of them; 20 % by default) -- a mean, because one 64-episode evaluation has a binomial
  s.d. of ~5 points;
* **time to a fraction f of the plateau** (the time-to-train measure, f = 0.9): the wall-clock of the first
  evaluation whose success is >= f x plateau;
* **time to a fraction f of the gain** (the measure that suits a residual policy, which starts from the
  nominal controller's success s0 rather than from zero): the first evaluation with success
  >= s0 + f (plateau - s0).

Wall-clock includes compilation and the evaluations themselves, as the user waits for them.  Whether the
run had plateaued is the reader's call: ``plateau_sd`` (s.d. over the window) and the curve help.
"""

from __future__ import annotations

import argparse
import math
import pathlib
import sys

from crane_mjx import cli, files
from crane_mjx.provenance import machine_name

MIN_WINDOW = 3


def plateau(history: list[dict], window: float = 0.2) -> tuple[float, float, int]:
    """(mean, s.d., count) of the eval success over the last ``window`` share of the evaluations."""
    values = [h["success"] for h in history if h.get("success") is not None]
    if not values:
        raise ValueError("history holds no evaluation with a success value")
    n = min(len(values), max(MIN_WINDOW, math.ceil(window * len(values))))
    tail = values[-n:]
    mean = sum(tail) / n
    sd = math.sqrt(sum((v - mean) ** 2 for v in tail) / n)
    return mean, sd, n


def first_reaching(history: list[dict], threshold: float) -> dict | None:
    """The first evaluation row whose success is >= threshold (None if none)."""
    for h in history:
        if h.get("success") is not None and h["success"] >= threshold - 1e-12:
            return h
    return None


# the absolute level the project's time-to-train goals name (docs/performance.md): the first evaluation at or above
SUCCESS_GOAL = 0.95


def time_to_train(history: list[dict], fraction: float = 0.9, window: float = 0.2) -> dict:
    """The first evaluations reaching ``fraction`` of the plateau, of the gain over the start, and the absolute
    ``SUCCESS_GOAL`` (``to_goal``; step and wall-clock None where no evaluation reached it)."""
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"fraction must be in (0, 1], got {fraction}")
    if not 0.0 < window <= 1.0:
        raise ValueError(f"window must be in (0, 1], got {window}")
    rows = [h for h in history if h.get("success") is not None]
    level, sd, n = plateau(rows, window)
    start = rows[0]["success"]
    out = {
        "fraction": fraction,
        "evaluations": len(rows),
        "initial_success": start,
        "plateau": level,
        "plateau_sd": sd,
        "plateau_evaluations": n,
        "final_step": rows[-1]["step"],
        "final_wall_time_s": rows[-1]["wall_time_s"],
        # a plateau needs evaluations before its window: with fewer, "time to plateau" means little
        "enough_evaluations": len(rows) >= 2 * n,
    }
    levels = (("of_plateau", fraction * level), ("of_gain", start + fraction * (level - start)))
    for name, threshold in (*levels, ("to_goal", SUCCESS_GOAL)):
        row = first_reaching(rows, threshold)
        out[name] = {
            "threshold": threshold,
            "step": row and row["step"],
            "wall_time_s": row and row["wall_time_s"],
            "success": row and row["success"],
        }
    return out


def read_history(run: pathlib.Path) -> tuple[dict, list[dict]]:
    path = run / "train_summary.json"
    if not path.is_file():
        raise FileNotFoundError(f"{run}: no train_summary.json (a run directory or an exported policy folder)")
    summary = files.read_json_dict(path, "training summary")
    return summary, summary.get("history", [])


def _minutes(seconds: float | None) -> str:
    return "never" if seconds is None else f"{seconds / 60:.1f}"


def device_name(summary: dict) -> str:
    """The machine a run's (last) process trained on: the GPU's name, or the CPU's model and core count."""
    env = summary.get("environment") or {}
    return machine_name({**env, "device": summary.get("device") or env.get("device")})


def format_table(rows: list[tuple[str, dict, dict]]) -> str:
    lines = [
        "| run | device | evals | initial | plateau (s.d.) | min to 90 % of plateau (step) | "
        f"min to 90 % of gain (step) | min to {100 * SUCCESS_GOAL:.0f} % (step) | min in all |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, summary, t in rows:
        p, g, goal = t["of_plateau"], t["of_gain"], t["to_goal"]
        lines.append(
            f"| {name} | {device_name(summary)} | {t['evaluations']} | {100 * t['initial_success']:.1f} % | "
            f"{100 * t['plateau']:.1f} % ({100 * t['plateau_sd']:.1f}, last {t['plateau_evaluations']})"
            f"{'' if t['enough_evaluations'] else ' (too few evaluations)'} | "
            f"{_minutes(p['wall_time_s'])} ({p['step'] or 0:,d}) | "
            f"{_minutes(g['wall_time_s'])} ({g['step'] or 0:,d}) | "
            f"{_minutes(goal['wall_time_s'])} ({goal['step'] or 0:,d}) | "
            f"{_minutes(t['final_wall_time_s'])} |"
        )
    if rows and any(t["fraction"] != 0.9 for _, _, t in rows):
        lines[0] = lines[0].replace("90 %", f"{100 * rows[0][2]['fraction']:.0f} %")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = cli.ArgumentParser(
        prog="python -m crane_mjx.curves", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("runs", type=pathlib.Path, nargs="+", help="run directories or exported policy folders")
    p.add_argument("--fraction", type=float, default=0.9, help="fraction of the plateau / gain (default 0.9)")
    p.add_argument(
        "--window",
        type=float,
        default=0.2,
        help=f"share of the last evaluations averaged as the plateau (default 0.2, at least {MIN_WINDOW})",
    )
    p.add_argument("--json", type=pathlib.Path, default=None)
    args = p.parse_args(argv)
    rows = []
    try:
        for run in args.runs:
            summary, history = read_history(run)
            rows.append((str(run), summary, time_to_train(history, args.fraction, args.window)))
    except (FileNotFoundError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(format_table(rows))
    if args.json:
        from crane_mjx.provenance import command_line, git_commit

        # the hardware is each run's (its JAX device here; the run's POLICY.md or README says more)
        runs = {name: {"device": device_name(s), "jax": s.get("jax"), **t} for name, s, t in rows}
        files.write_json(
            args.json, {"command": command_line("crane_mjx.curves", argv), "git_commit": git_commit(), "runs": runs}
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
