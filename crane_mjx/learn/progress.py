"""What a training shows and leaves while it runs: a line per evaluation (steps, steps/s, ETA, eval success),
status lines between evaluations (also while compiling), TensorBoard scalars, a checkpoint per evaluation,
``train_summary.json`` and ``training_curve.png`` rewritten after every evaluation (so that a killed run keeps
its history and curve up to its last checkpoint)."""

from __future__ import annotations

import io
import pathlib
import sys
import threading
import time

import numpy as np

from crane_mjx import _xla, files, provenance
from crane_mjx.learn import checkpoint, hosts
from crane_mjx.learn.curves import time_to_train
from crane_mjx.learn.interrupt import InterruptFlag, StopRequested
from crane_mjx.learn.ppo_config import TrainConfig, eval_interval

SUCCESS_KEY = "eval/episode_success_at_done"
RETURN_KEY = "eval/episode_reward"
TRAIN_SUCCESS_KEY = "train_episode/success_at_done"
TRAIN_RETURN_KEY = "train_episode/sum_reward"
SUMMARY_FILE = "train_summary.json"
CURVE_FILE = "training_curve.png"


def read_history(logdir: pathlib.Path, up_to_step: int) -> list[dict]:
    """The evaluations of a run's train_summary.json up to ``up_to_step`` (its last complete checkpoint)."""
    path = logdir / SUMMARY_FILE
    if not path.is_file():
        return []
    summary = files.read_json_dict(path, "training summary", required=("history",))
    try:
        return [h for h in summary["history"] if h["step"] <= up_to_step]
    except (TypeError, KeyError) as err:
        raise files.FileContentError(f"{path} (training summary): its history is damaged ({err!r})") from err


class TimeBudgetReached(Exception):
    """Raised from the progress callback (after the checkpoint is written) to stop a run on time."""


class StatusLine:
    """Status lines between evaluations, from a background thread: while the first programs compile (how long,
    how many programs so far), then while an epoch trains (time since the last evaluation).  Brax's
    ``ppo.train`` reports nothing between evaluations, which on 2 CPU cores are minutes apart."""

    def __init__(self, counter: _xla.CompilationCounter, interval_s: float = 30.0, stream=None):
        self.counter, self.interval_s, self.stream = counter, interval_s, stream or sys.stdout
        self.t0 = time.perf_counter()
        self.last_eval_t = None  # perf_counter of the latest evaluation
        self.next_step = None  # the step of the next evaluation
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="crane_mjx-status", daemon=True)

    def start(self):
        print(
            "compiling the training and evaluation programs (on 2 CPU cores this takes minutes; the first "
            "evaluation line follows)",
            file=self.stream,
            flush=True,
        )
        self._thread.start()
        return self

    def line(self) -> str:
        now = time.perf_counter()
        if self.last_eval_t is None:
            return (
                f"  ... compiling and evaluating step 0: {now - self.t0:5.0f} s, {self.counter.lowerings} programs "
                f"traced, {self.counter.backend_compile_s:.0f} s in XLA compiles"
            )
        return (
            f"  ... training towards the evaluation at step {self.next_step:,d}: "
            f"{now - self.last_eval_t:5.0f} s since the last one"
        )

    def evaluated(self, next_step: int | None):
        self.last_eval_t, self.next_step = time.perf_counter(), next_step

    def _run(self):
        while not self._stop.wait(self.interval_s):
            if self.next_step is None and self.last_eval_t is not None:
                continue  # after the last evaluation: nothing to wait for
            print(self.line(), file=self.stream, flush=True)

    def stop(self):
        self._stop.set()


class Logger:
    """Progress line, TensorBoard scalars and checkpoints at every evaluation; status lines between them."""

    def __init__(
        self,
        logdir: pathlib.Path,
        cfg: TrainConfig,
        step_offset: int = 0,
        *,
        progress: bool,
        history: list[dict] | None = None,
        time_budget_s: float | None = None,
        command: str = "",
        writes_files: bool = True,
    ):
        """``cfg`` is the whole run's config (``config.json``), ``step_offset`` the env steps of the earlier
        processes of a resumed run, ``history`` their evaluations (``read_history``)."""
        from tensorboardX import SummaryWriter

        # offset: what Brax's step counter starts from (continue_at moves it); process_offset: this process's
        # first step, from which its steps/s and steps_this_run count
        self.logdir, self.cfg, self.offset, self.process_offset = logdir, cfg, step_offset, step_offset
        self.time_budget_s, self.command, self.writes_files = time_budget_s, command, writes_files
        # the code and the machine of this process, as every other result file records them (a resumed run's
        # summary names those of its last process)
        self.git_commit, self.environment = provenance.git_commit(), provenance.environment_info()
        # a SummaryWriter creates its events file when it is made: only the process that writes the run's
        # files may make one (the other processes of a multi-host run share the logdir)
        self.writer = SummaryWriter(str(logdir / "tb")) if writes_files else _NoWriter()
        self.t0 = time.perf_counter()
        self.history: list[dict] = list(history or [])
        # wall-clock of the earlier processes a resumed run continues
        self.wall_offset_s = self.history[-1]["wall_time_s"] if self.history else 0.0
        self.params = None
        self.train_episodes: dict[str, float] = {}
        self.compilations = _xla.CompilationCounter()
        self._lowerings_seen = 0
        self.total = cfg.ppo.num_timesteps
        self.interval = eval_interval(cfg.ppo)
        self.previous_eval = None  # (step, perf_counter, XLA compile s so far) at the latest evaluation: for the ETA
        self.status = StatusLine(self.compilations).start() if progress else None
        self.interrupt = InterruptFlag()  # train.run arms it around ppo.train

    def policy_params_fn(self, step, make_policy, params):
        self.params = params

    def progress_fn(self, step, metrics):
        if not any(k.startswith("eval/") for k in metrics):
            return self._training_episodes(step, metrics)
        step = int(step) + self.offset  # Brax counts from 0 in each process
        if self.offset and step == self.offset and any(h["step"] == step for h in self.history):
            return  # the initial evaluation of a resumed run repeats the last one: keep that row
        elapsed = time.perf_counter() - self.t0
        scalars = {k: float(v) for k, v in metrics.items() if _is_scalar(v)}
        for k, v in scalars.items():
            self.writer.add_scalar(k, v, step)
        done_steps = step - self.process_offset
        sps = done_steps / elapsed if elapsed > 0 and done_steps > 0 else 0.0
        self.writer.add_scalar("train/sps_wallclock", sps, step)
        self.writer.flush()
        if self.params is not None:
            checkpoint.save(self.logdir, step, self.params, scalars, elapsed)
        # wall_time_s adds up across resumes (the training's total wall-clock); sps is this run's
        row = {
            "step": step,
            "wall_time_s": self.wall_offset_s + elapsed,
            "sps": sps,
            "success": scalars.get(SUCCESS_KEY),
            "return": scalars.get(RETURN_KEY),
            "train_success": self.train_episodes.get(TRAIN_SUCCESS_KEY),
            "train_return": self.train_episodes.get(TRAIN_RETURN_KEY),
            # jit cache misses since the previous evaluation: 0 once the training epoch and the evaluator
            # are compiled (a recompiling loop would pay minutes per evaluation on CPU)
            "compilations": self.compilations.lowerings - self._lowerings_seen,
            "compile_s_total": self.compilations.backend_compile_s,
        }
        self._lowerings_seen = self.compilations.lowerings
        self.writer.add_scalar("train/compilations_since_last_eval", row["compilations"], step)
        self.writer.add_scalar("train/xla_compile_s_total", row["compile_s_total"], step)
        self.history.append(row)
        if self.writes_files:
            self.write_summary()
        now, compile_s = time.perf_counter(), self.compilations.backend_compile_s
        eta = self.eta_text(step, now, compile_s)
        self.previous_eval = (step, now, compile_s)
        line = (
            f"step {step:>11,d}/{self.total:,d}  {sps:8.0f} steps/s  ETA {eta:>9}  "
            f"eval success {100 * (row['success'] or 0):5.1f} %  return {row['return'] or 0:9.2f}"
        )
        if row["train_success"] is not None:
            line += (
                f"  | training episodes: success {100 * row['train_success']:5.1f} %  return {row['train_return']:9.2f}"
            )
        print(line, flush=True)
        if self.status is not None:
            nxt = step + self.interval
            self.status.evaluated(int(min(nxt, self.total)) if step < self.total else None)
        if self.interrupt.is_set() and step < self.total:
            raise StopRequested
        if self.time_budget_s is not None and elapsed > self.time_budget_s and step < self.total:
            raise TimeBudgetReached(
                f"time budget of {self.time_budget_s:.0f} s reached at step {step:,d}; continue with --resume"
            )

    def write_summary(self, stopped: str | None = None) -> dict:
        """train_summary.json and training_curve.png: written after every evaluation (so a killed run keeps its
        history and curve up to its last checkpoint) and once more at the end."""
        import jax

        wall = time.perf_counter() - self.t0
        devices = hosts.local_devices_used(self.cfg.ppo)
        final_step = self.history[-1]["step"] if self.history else self.offset
        summary = {
            "variant": self.cfg.variant,
            "logdir": str(self.logdir),
            "env_steps": final_step,
            "wall_time_s_this_run": wall,
            "steps_this_run": final_step - self.process_offset,
            "wall_time_s_total": self.history[-1]["wall_time_s"] if self.history else None,
            "steps_per_s_this_run": (final_step - self.process_offset) / wall if wall > 0 else None,
            "device": self.environment["device"],
            "devices": devices,
            "processes": jax.process_count(),
            "jax": self.environment["jax"],
            "environment": self.environment,
            "git_commit": self.git_commit,
            "best": _best_or_none(self.logdir),
            "command": self.command,
            "stopped_early": stopped,
            "time_to_train": time_to_train(self.history) if len(self.history) >= 2 else None,
            "history": self.history,
        }
        files.write_json(self.logdir / SUMMARY_FILE, summary)  # atomic: a kill leaves the old summary or the new one
        plot_curve(self.history, self.logdir / CURVE_FILE, f"{self.cfg.variant} ({summary['device']})")
        return summary

    def eta_text(self, step: int, now: float, compile_s: float) -> str:
        """Time left at the rate of the interval since the previous evaluation (training and one evaluation),
        without the XLA compilation in it: the first training epoch compiles after the step-0 evaluation, and
        counting those minutes as training made the first ETA several times too long."""
        if step >= self.total:
            return "0.0 min"
        if self.previous_eval is None:
            return "--"
        prev_step, prev_t, prev_compile_s = self.previous_eval
        busy = (now - prev_t) - (compile_s - prev_compile_s)
        if step <= prev_step or busy <= 0:
            return "--"
        return f"{(self.total - step) * busy / (step - prev_step) / 60:.1f} min"

    def _training_episodes(self, step, metrics):
        """Brax's EpisodeMetricsLogger: means over the last 100 finished *training* episodes (stochastic
        policy, exploration noise on), every ppo.training_metrics_steps; its step counts this run only.  Each
        episode was played over its whole length by the policies of then (at 2,048 envs, the last 2.66M env
        steps): a lagged view of the policy (experiments/diagnostics/training_episode_stats.txt)."""
        step = int(step) + self.offset
        scalars = {"train_episode/" + k.removeprefix("episode/"): float(v) for k, v in metrics.items() if _is_scalar(v)}
        for k, v in scalars.items():
            self.writer.add_scalar(k, v, step)
        self.train_episodes = scalars

    def continue_at(self, step: int) -> None:
        """The next ``ppo.train`` call of this process starts at ``step`` (the part after a learning-rate
        switch): Brax counts its steps from 0 again; the history, the wall-clock and the time budget go on."""
        self.offset = step

    def close(self):
        if self.status is not None:
            self.status.stop()
        self.writer.close()


class _NoWriter:
    """The SummaryWriter of a process that writes no files (not process 0 of a multi-host run)."""

    def add_scalar(self, *args, **kwargs):
        pass

    def flush(self):
        pass

    def close(self):
        pass


def _is_scalar(v) -> bool:
    return np.ndim(v) == 0


def plot_curve(history: list[dict], path: pathlib.Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [h["step"] for h in history]
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))
    ax[0].plot(steps, [100 * (h["success"] or 0) for h in history], "o-", label="evaluation (deterministic)")
    train = [(h["step"], 100 * h["train_success"]) for h in history if h.get("train_success") is not None]
    if train:
        ax[0].plot(*zip(*train), "s--", color="C2", label="training episodes (exploring)")
        ax[0].legend(fontsize=8)
    ax[0].set_xlabel("env steps"), ax[0].set_ylabel("eval success (%)"), ax[0].grid(alpha=0.3)
    ax[1].plot(steps, [h["return"] or 0 for h in history], "o-", color="C1")
    ax[1].set_xlabel("env steps"), ax[1].set_ylabel("eval episode return"), ax[1].grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    files.write_bytes(path, buffer.getvalue())  # atomically; a full disk is one OutputError naming the file


def _best_or_none(logdir: pathlib.Path) -> dict | None:
    """best.json for the summary; a damaged one (replaced at the next checkpoint) must not stop a training."""
    try:
        return checkpoint.read_best(logdir)
    except checkpoint.CheckpointError:
        return None
