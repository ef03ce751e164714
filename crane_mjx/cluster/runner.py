"""The grid on Ray: start a local Ray (or join a cluster), submit the tasks, report progress, keep the table.

Each training run is one Ray task with the grid's ``train_cpus``/``train_gpus``; each evaluation one task
with ``study_cpus``/``study_gpus`` that Ray starts once the run it evaluates has finished (the training
task's result is its argument).  Ray retries a task whose worker died (``max_retries``) and one whose process
failed other than by refusing its input; the retried task resumes its run from the last checkpoint
(``tasks``).  This module is the only one of the package that imports Ray.
"""

from __future__ import annotations

import os
import pathlib
import sys
import time

from crane_mjx.cluster import summary, tasks
from crane_mjx.cluster.spec import Grid

LOCAL_OBJECT_STORE_BYTES = 256 * 1024**2  # the tasks pass small dicts; Ray's default takes 30 % of the RAM
PACKAGE_ROOT = pathlib.Path(__file__).resolve().parent.parent.parent


def import_ray():
    try:
        import ray
    except ImportError:
        from crane_mjx.errors import UserError

        raise UserError("python -m crane_mjx.grid needs Ray: pip install -e '.[grid]'") from None
    return ray


def _start_ray(ray, address: str | None, num_cpus: int | None) -> None:
    if address is None:
        # a local Ray's workers inherit this environment: they import this checkout of the package
        path = os.environ.get("PYTHONPATH", "")
        os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (str(PACKAGE_ROOT), path) if p)
        ray.init(
            num_cpus=num_cpus,
            include_dashboard=False,
            log_to_driver=False,
            object_store_memory=LOCAL_OBJECT_STORE_BYTES,
        )
    else:
        ray.init(address=address, log_to_driver=False)


class Progress:
    """The grid's state as the driver sees it, and its status line."""

    def __init__(self, grid: Grid, started: float):
        self.grid, self.started = grid, started  # wall clock (the pid files' mtimes)
        self.t0 = time.monotonic()
        self.done: set[str] = set()
        self.failed: dict[str, str] = {}
        self.train_names = {j.name for j in grid.trains}

    def train_states(self) -> dict[str, str]:
        states = {}
        for job in self.grid.trains:
            if job.name in self.failed:
                states[job.name] = "failed"
            elif job.name not in self.done:
                pid = tasks.pid_path(self.grid.out, job.name)
                running = pid.is_file() and pid.stat().st_mtime >= self.started
                states[job.name] = "running" if running else "queued"
        return states

    def line(self) -> str:
        states = self.train_states()
        trains = len(self.grid.trains)
        trained = sum(1 for n in self.done if n in self.train_names)
        studied = sum(1 for n in self.done if n not in self.train_names)
        running = [n for n, s in states.items() if s == "running"]
        failed = sum(1 for s in states.values() if s == "failed")
        studies_failed = len(self.failed) - failed
        minutes = (time.monotonic() - self.t0) / 60
        head = (
            f"[grid {minutes:5.1f} min] runs {trained}/{trains} done, {len(running)} running, {failed} failed; "
            f"evaluations {studied}/{len(self.grid.studies)} done"
            + (f", {studies_failed} failed" if studies_failed else "")
        )
        evals = [f"{n}: {tasks.last_eval_line(self.grid.out, n) or 'compiling'}" for n in running]
        return "\n".join([head, *("  " + e for e in evals)])


def run(grid: Grid, address: str | None = None, num_cpus: int | None = None, status_every_s: float = 30.0) -> int:
    """Run what the grid still lacks; 0 when every task succeeded, 1 when some failed, 130 on Ctrl-C."""
    ray = import_ray()
    from crane_mjx.errors import UserError

    finished = [j.name for j in grid.trains if tasks.train_state(j) == "finished"]
    current = [s.name for s in grid.studies if tasks.study_current(s)]
    summary.write(grid)
    print(
        f"grid {grid.path}: {len(grid.trains)} training runs ({len(finished)} finished, skipped), "
        f"{len(grid.studies)} evaluations ({len(current)} current, skipped); folders in {grid.out}",
        flush=True,
    )
    started = time.time()
    progress = Progress(grid, started)
    progress.done.update(finished + current)
    if len(progress.done) == len(grid.trains) + len(grid.studies):
        print("nothing to do", flush=True)
        return 0
    try:
        _start_ray(ray, address, num_cpus)
    except Exception as err:  # Ray's connection errors have no common base
        raise UserError(f"--address {address or '(local)'}: cannot start or join Ray: {err}") from None
    retry = {"max_retries": grid.max_retries, "retry_exceptions": [tasks.TaskFailed]}
    train_task = ray.remote(tasks.train).options(**grid.train_resources, **retry)
    study_task = ray.remote(tasks.study).options(**grid.study_resources, **retry)
    pending: dict = {}
    train_refs: dict = {}
    for job in grid.trains:
        if job.name not in progress.done:
            ref = train_task.remote(job, grid.out, grid.train_resources["num_gpus"])
            train_refs[job.name] = ref
            pending[ref] = job.name
    for job in grid.studies:
        if job.name not in progress.done:
            dependency = train_refs.get(job.run) if job.run is not None else None
            ref = study_task.remote(job, grid.out, grid.study_resources["num_gpus"], dependency)
            pending[ref] = job.name
    last_line, last_print = "", 0.0
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=min(5.0, status_every_s))
            for ref in ready:
                name = pending.pop(ref)
                try:
                    ray.get(ref)
                    progress.done.add(name)
                    print(f"done: {name}", flush=True)
                except Exception as err:  # a task's error (retries spent) or a lost worker
                    cause = getattr(err, "cause", None) or err
                    progress.failed[name] = " ".join(str(cause).split())[-300:]
                    print(f"failed: {name}: {progress.failed[name]}", flush=True)
            if ready:
                summary.write(grid, progress.train_states())
            line = progress.line()
            if ready or (line != last_line and time.monotonic() - last_print >= status_every_s):
                print(line, flush=True)
                last_line, last_print = line, time.monotonic()
    except KeyboardInterrupt:
        for ref in pending:
            ray.cancel(ref, force=True)
        summary.write(grid, progress.train_states())
        ray.shutdown()
        print("interrupted: the runs' checkpoints stay; the same command resumes the grid", file=sys.stderr, flush=True)
        return 130
    summary.record_invocation(
        grid,
        {
            "started": time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(started)),
            "wall_time_s": time.time() - started,
            "address": address,
            "num_cpus": num_cpus,
            "tasks_run": sorted(n for n in progress.done if n not in finished + current),
            "failed": sorted(progress.failed),
        },
    )
    table = summary.write(grid, progress.train_states())
    ray.shutdown()
    print(progress.line(), flush=True)
    print(f"wrote {grid.out / 'summary.md'} ({len(table)} runs)", flush=True)
    if progress.failed:
        print(f"{len(progress.failed)} tasks failed: {', '.join(progress.failed)}", file=sys.stderr, flush=True)
        return 1
    return 0
