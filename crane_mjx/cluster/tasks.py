"""What one grid task does on a worker: one ``crane_mjx.train`` or ``crane_mjx.evaluate`` process.

A task runs the command line a user would type, as a child process, so that a grid's run folder is exactly
the folder that ``crane_mjx.train`` writes (same files, same provenance) and every run gets its own JAX and
XLA settings.  A training task that finds its folder started (``config.json``) continues it with ``--resume``
from the last complete checkpoint: a retry after a dead worker, or a restarted grid, never starts a run from
zero.  A finished run or an evaluation whose JSON is current is not run again.

The child is killed with its worker (Linux: ``PR_SET_PDEATHSIG``, set before it execs the command), so a
worker that Ray loses or a grid stopped with Ctrl-C leaves no training behind to race the retried one over the
same folder.  No Ray here: ``runner`` wraps these functions as Ray tasks.
"""

from __future__ import annotations

import json
import os
import pathlib
import platform
import subprocess
import sys
import time

from crane_mjx import files
from crane_mjx.cluster.spec import StudyJob, TrainJob
from crane_mjx.provenance import cpu_model, git_commit

TRAIN_SUMMARY = "train_summary.json"
REFUSED = 2  # the exit code of a command that refused its input (crane_mjx.errors): retrying cannot help


class TaskFailed(RuntimeError):
    """The process failed in a way a retry can mend (killed, out of memory, a crash): Ray retries it."""


class TaskRefused(RuntimeError):
    """The process refused its input (exit 2): not retried."""


def log_path(out: pathlib.Path, name: str) -> pathlib.Path:
    return out / "logs" / f"{name}.log"


def pid_path(out: pathlib.Path, name: str) -> pathlib.Path:
    """``<worker pid> <child pid>`` of the attempt now running (for a user, or a test, to find the processes)."""
    return out / "logs" / f"{name}.pid"


# Run as ``python -c _WITH_PARENT <worker pid> <command...>``: asks the kernel for SIGKILL when the worker dies
# (PR_SET_PDEATHSIG, kept across exec), checks the worker did not die before that, then becomes the command.
# A separate step rather than Popen's preexec_fn, which is unsafe in a multithreaded process such as a Ray worker.
_WITH_PARENT = (
    "import ctypes, os, signal, sys; ctypes.CDLL(None).prctl(1, signal.SIGKILL); "
    "os.getppid() == int(sys.argv[1]) or os._exit(137); os.execvp(sys.argv[2], sys.argv[2:])"
)


def _dies_with_worker(cmd: list[str]) -> list[str]:
    if not sys.platform.startswith("linux"):
        return cmd  # no PR_SET_PDEATHSIG: a lost worker's child runs to its end (or until killed)
    return [sys.executable, "-c", _WITH_PARENT, str(os.getpid()), *cmd]


def read_json(path: pathlib.Path) -> dict | None:
    """The JSON object in ``path``, or None if it is missing, damaged or not an object (a file being made)."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def train_state(job: TrainJob) -> str:
    """'finished' (trained to its budget, not stopped early), 'started' (a folder to resume) or 'new'."""
    summary = read_json(job.logdir / TRAIN_SUMMARY)
    if summary and summary.get("stopped_early") is None and summary.get("env_steps", 0) >= job.num_timesteps:
        return "finished"
    return "started" if (job.logdir / "config.json").is_file() else "new"


def train_command(job: TrainJob) -> list[str]:
    """The command of this attempt: the run's own flags for a new run, ``--resume`` for a started one."""
    if train_state(job) == "started":
        args = ["--logdir", str(job.logdir), "--resume", "--num-timesteps", str(job.num_timesteps)]
    else:
        args = [*job.args, "--logdir", str(job.logdir)]
    return [sys.executable, "-m", "crane_mjx.train", *args, "--no-progress"]


def grid_args(job: StudyJob) -> list[str]:
    """The evaluation's arguments as its JSON records them: the grid's folder written ``<out>``, so that a
    grid moved or cloned elsewhere still recognises its results."""
    out = str(job.json.parent.parent)  # <out>/studies/<name>.json
    return [a.replace(out, "<out>", 1) if a.startswith(out) else a for a in job.args]


def study_current(job: StudyJob) -> bool:
    """The evaluation's JSON exists and was made with this job's arguments and, for a policy, of the run's
    best checkpoint as it is now (a run trained further since gets evaluated again)."""
    result = read_json(job.json)
    if result is None or result.get("grid_args") != grid_args(job):
        return False
    if job.run is None:
        return True
    logdir = pathlib.Path(job.args[job.args.index("--policy") + 1])
    best = read_json(logdir / "checkpoints" / "best.json") or {}
    return (result.get("policy") or {}).get("step") == best.get("step")


def study_command(job: StudyJob, json_path: pathlib.Path) -> list[str]:
    return [sys.executable, "-m", "crane_mjx.evaluate", *job.args, "--json", str(json_path), "--no-progress"]


def run_process(cmd: list[str], out: pathlib.Path, name: str, env: dict | None = None) -> None:
    """Run ``cmd`` with its output appended to the task's log; ``TaskFailed``/``TaskRefused`` if it fails."""
    log = log_path(out, name)
    log.parent.mkdir(parents=True, exist_ok=True)
    child_env = {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}
    with open(log, "a", buffering=1) as f:
        host = f"{platform.node()} ({cpu_model()}, {os.cpu_count()} CPUs)"
        f.write(
            f"== {time.strftime('%Y-%m-%d %H:%M:%S')} worker {os.getpid()} on {host} at commit {git_commit()}: "
            f"{' '.join(cmd[1:])}\n"
        )
        proc = subprocess.Popen(_dies_with_worker(cmd), stdout=f, stderr=subprocess.STDOUT, env=child_env)
        pid_path(out, name).write_text(f"{os.getpid()} {proc.pid}\n")
        try:
            rc = proc.wait()
        except BaseException:  # the task cancelled (KeyboardInterrupt in the worker): take the child along
            proc.kill()
            proc.wait()
            raise
        f.write(f"== exit {rc}\n")
    if rc == REFUSED:
        raise TaskRefused(f"{name}: refused its input (exit 2), see {log}")
    if rc != 0:
        raise TaskFailed(f"{name}: exit {rc}, see {log}")


def gpu_env(gpus: float) -> dict:
    """A fraction of a GPU: JAX would preallocate 75 % of its memory in every process sharing it."""
    return {"XLA_PYTHON_CLIENT_MEM_FRACTION": f"{0.9 * gpus:.2f}"} if 0 < gpus < 1 else {}


def train(job: TrainJob, out: pathlib.Path, gpus: float = 0) -> dict:
    """Train (or resume, or skip) one run; the run's train_summary.json."""
    if train_state(job) != "finished":
        run_process(train_command(job), out, job.name, gpu_env(gpus))
    summary = read_json(job.logdir / TRAIN_SUMMARY)
    if summary is None or train_state(job) != "finished":
        raise TaskFailed(f"{job.name}: the training exited 0 without finishing its {job.num_timesteps:,d} steps")
    return summary


def study(job: StudyJob, out: pathlib.Path, gpus: float = 0, _trained: dict | None = None) -> dict:
    """Evaluate (or skip) one configuration; the evaluation's JSON, with the grid's arguments recorded.
    ``_trained`` is the training task's result: Ray starts this task once the run it evaluates is done."""
    if not study_current(job):
        job.json.parent.mkdir(parents=True, exist_ok=True)
        partial = job.json.with_name(f".{job.json.name}.partial")
        run_process(study_command(job, partial), out, job.name, gpu_env(gpus))
        result = read_json(partial)
        if result is None:
            raise TaskFailed(f"{job.name}: the evaluation wrote no result")
        result["grid_args"] = grid_args(job)
        files.write_json(job.json, result)
        partial.unlink(missing_ok=True)
    return read_json(job.json)


def last_eval_line(out: pathlib.Path, name: str) -> str | None:
    """The last evaluation line a run's log holds ('step 400/800 ... eval success 12.5 % ...')."""
    try:
        with open(log_path(out, name), "rb") as f:
            f.seek(0, os.SEEK_END)
            f.seek(max(0, f.tell() - 16384))
            tail = f.read().decode("utf-8", "replace").splitlines()
    except OSError:
        return None
    lines = [line for line in tail if line.startswith("step ") and "eval success" in line]
    return " ".join(lines[-1].split()) if lines else None
