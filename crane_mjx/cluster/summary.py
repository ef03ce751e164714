"""The grid's table, one row per training run, built from what the run folders and evaluation JSONs hold.

Rebuilt from the files (never from the driver's memory) each time a task ends, and written atomically to
``<out>/summary.json`` and ``<out>/summary.md``: a grid killed at any moment leaves a table of what had
finished, and a restarted grid's first table already shows the runs it will skip.
"""

from __future__ import annotations

import os
import time

from crane_mjx import files
from crane_mjx.cluster import tasks
from crane_mjx.cluster.spec import Grid, TrainJob
from crane_mjx.provenance import cpu_model, git_commit
from crane_mjx.study.metrics import mcnemar_exact


def _study_cells(grid: Grid, job: TrainJob) -> dict:
    cells = {}
    conditions = dict.fromkeys(s.condition for s in grid.studies if s.run == job.name)
    for condition in conditions:
        study = grid.study_of(job.name, condition)
        result = tasks.read_json(study.json) if study and tasks.study_current(study) else None
        if result is None:
            cells[condition] = None
            continue
        m = result["metrics"]
        cell = {
            "success": m["success_rate"],
            "ci95": m["success_ci95"],
            "left": m.get("success_left"),
            "right": m.get("success_right"),
            "episodes": m["episodes"],
            "step": (result.get("policy") or {}).get("step"),
            "backend": result.get("backend"),
        }
        nominal = grid.nominal_of(job, condition)
        base = tasks.read_json(nominal.json) if nominal and tasks.study_current(nominal) else None
        if base is not None:
            cell["nominal"] = base["metrics"]["success_rate"]
            cell["mcnemar"] = mcnemar_exact(result["success"], base["success"])
        cells[condition] = cell
    return cells


def rows(grid: Grid, states: dict[str, str] | None = None) -> list[dict]:
    """One row per run: its axes, state (finished, running, failed, pending), steps, time, evaluations, and
    per study condition the success with its 95 % CI, left/right and the paired test against the nominal."""
    states = states or {}
    out = []
    for job in grid.trains:
        summary = tasks.read_json(job.logdir / tasks.TRAIN_SUMMARY) or {}
        history = summary.get("history") or []
        best = summary.get("best") or {}
        state = "finished" if tasks.train_state(job) == "finished" else states.get(job.name, "pending")
        out.append(
            {
                "run": job.name,
                "axes": job.axes,
                "state": state,
                "env_steps": summary.get("env_steps", 0),
                "num_timesteps": job.num_timesteps,
                "wall_time_s": summary.get("wall_time_s_total"),
                "best_eval": best.get("score"),
                "best_step": best.get("step"),
                "last_eval": history[-1]["success"] if history else None,
                "studies": _study_cells(grid, job),
                "logdir": str(job.logdir),
            }
        )
    return out


def _pct(x) -> str:
    return "" if x is None else f"{100 * x:.1f}"


def markdown(grid: Grid, table: list[dict]) -> str:
    conditions = list(dict.fromkeys(s.condition for s in grid.studies if s.run is not None))
    head = ["run", "state", "steps", "time (min)", "best eval % (step)", "last eval %"]
    for c in conditions:
        head += [f"{c}: success % (95 % CI)", f"{c}: left / right %", f"{c}: nominal %, McNemar p"]
    lines = [
        f"<!-- python -m crane_mjx.grid {grid.path}: table rebuilt {time.strftime('%Y-%m-%d %H:%M:%S')} at "
        f"commit {git_commit()} on {cpu_model()} ({os.cpu_count()} CPUs); each task's commit and machine: the "
        "first line of each of its attempts in logs/<task>.log -->",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for r in table:
        best = f"{_pct(r['best_eval'])} ({r['best_step']:,d})" if r["best_eval"] is not None else ""
        minutes = "" if r["wall_time_s"] is None else f"{r['wall_time_s'] / 60:.1f}"
        cells = [r["run"], r["state"], f"{r['env_steps']:,d} / {r['num_timesteps']:,d}", minutes, best]
        cells.append(_pct(r["last_eval"]))
        for c in conditions:
            s = r["studies"].get(c)
            if s is None:
                cells += ["", "", ""]
                continue
            lo, hi = s["ci95"]
            cells.append(f"{_pct(s['success'])} ({_pct(lo)}–{_pct(hi)})")
            cells.append(f"{_pct(s['left'])} / {_pct(s['right'])}")
            test = s.get("mcnemar")
            cells.append(
                ""
                if test is None
                else f"{_pct(s['nominal'])}, p = {test['p_value']:.2g} (+{test['a_only']} / −{test['b_only']})"
            )
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


INVOCATIONS = "invocations.json"


def record_invocation(grid: Grid, entry: dict) -> None:
    """Append one finished invocation of the grid (when, how long, on what, which tasks it ran) to
    ``<out>/invocations.json`` (atomically): the summary's wall times, across restarts."""
    path = grid.out / INVOCATIONS
    history = (tasks.read_json(path) or {}).get("invocations", [])
    entry = {**entry, "git_commit": git_commit(), "driver_cpu": cpu_model(), "driver_cpus": os.cpu_count()}
    files.write_json(path, {"grid": str(grid.path), "invocations": [*history, entry]})


def write(grid: Grid, states: dict[str, str] | None = None) -> list[dict]:
    """Rebuild the table and write summary.json and summary.md into the grid's folder (atomically)."""
    table = rows(grid, states)
    grid.out.mkdir(parents=True, exist_ok=True)
    head = {"grid": str(grid.path), "git_commit": git_commit(), "driver_cpu": cpu_model()}
    head["driver_cpus"] = os.cpu_count()
    head["invocations"] = (tasks.read_json(grid.out / INVOCATIONS) or {}).get("invocations", [])
    files.write_json(grid.out / "summary.json", {**head, "runs": table})
    files.write_text(grid.out / "summary.md", markdown(grid, table))
    return table
