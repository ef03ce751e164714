"""Train the residual policy with Brax PPO (paper, section 3.2.2).

    python -m crane_mjx.train                                   # smoke preset, full system, CPU minutes
    python -m crane_mjx.train --preset paper --variant tracking_rrl --logdir runs/trk_rrl
    python -m crane_mjx.train --logdir runs/trk_rrl --resume    # continue a killed run

Every PPO hyper-parameter is a flag (``--learning-rate``, ``--num-envs``, ...); env config values can be
overridden with ``--set task.side=left`` (dotted names of ``crane_mjx.sim.config.EnvConfig``).  Writes
``<logdir>/config.json``, Orbax checkpoints at every evaluation in ``<logdir>/checkpoints/<step>``
(best by eval success marked in ``checkpoints/best.json``), TensorBoard scalars and
``train_summary.json`` + ``training_curve.png`` at the end.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import pathlib
import sys
import time

import crane_mjx  # noqa: F401  (XLA flags before JAX)
from crane_mjx import _xla, cli, files
from crane_mjx.errors import UserError
from crane_mjx.learn import checkpoint
from crane_mjx.learn.curves import time_to_train
from crane_mjx.learn.interrupt import InterruptFlag, StopRequested
from crane_mjx.learn.ppo_config import (
    RRL_VARIANTS,
    TRAIN_PRESETS,
    NetworkConfig,
    PPOConfig,
    TrainConfig,
    ppo_kwargs,
    validate_train,
)
from crane_mjx.provenance import command_line
from crane_mjx.sim.config import BACKENDS, ConfigError, parse_set, replace

SUCCESS_KEY = "eval/episode_success_at_done"
RETURN_KEY = "eval/episode_reward"
TRAIN_SUCCESS_KEY = "train_episode/success_at_done"
TRAIN_RETURN_KEY = "train_episode/sum_reward"


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _parse_bool(text: str) -> bool:
    value = text.lower()
    if value in ("1", "true", "yes", "on"):
        return True
    if value in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")


# what each PPOConfig field means (brax.training.agents.ppo.train's keyword of the same name unless said)
PPO_HELP = {
    "num_timesteps": "env steps to train for (control steps, or decisions with residual.hold_steps > 1)",
    "num_envs": "parallel training envs",
    "num_eval_envs": "episodes per evaluation",
    "num_evals": "evaluations (and checkpoints) over the run, the first at step 0",
    "learning_rate": "Adam learning rate",
    "entropy_cost": "weight of the entropy bonus",
    "discounting": "discount gamma per env step (per decision with residual.hold_steps > 1)",
    "gae_lambda": "GAE lambda",
    "unroll_length": "env steps per env between PPO updates",
    "batch_size": "envs per minibatch",
    "num_minibatches": "minibatches per update",
    "num_updates_per_batch": "passes over the collected data per update",
    "clipping_epsilon": "PPO ratio clipping",
    "reward_scaling": "factor on the reward before the losses (sets the value targets' scale)",
    "max_grad_norm": "clip of the joint policy+value gradient norm",
    "normalize_observations": "running observation normalisation",
    "seed": "training seed",
    "fixed_eval_episodes": "every evaluation runs the same episodes (ours; false = brax's fresh episodes)",
    "eval_seed": "seed of the fixed evaluation episodes",
    "log_training_metrics": "log the training envs' own episodes (train_episode/*; a host callback per update)",
    "training_metrics_steps": "env steps between two train_episode/* logs",
    "max_devices_per_host": "local devices to train on, the envs split evenly over them (default: all)",
}


def _preset_defaults(name: str, get) -> str:
    """A field's value in every training preset ('default: cpu 128, paper 2048, ...'), or the one value all of
    them share; the default of a flag is the chosen preset's value."""
    def text(v):
        return " ".join(map(str, v)) if isinstance(v, tuple) else str(v).lower() if isinstance(v, bool) else str(v)
    values = {preset: text(get(factory())) for preset, factory in sorted(TRAIN_PRESETS.items())}
    if len(set(values.values())) == 1:
        return f"default: {next(iter(values.values()))} in every preset"
    return "default: " + ", ".join(f"{preset} {v}" for preset, v in values.items())


# NetworkConfig fields settable from the command line (the flag is the field name with dashes)
NETWORK_FLAGS = ("policy_hidden", "value_hidden", "init_noise_std", "privileged_critic", "gate_policy")


def _network_changes(args) -> dict:
    return {k: getattr(args, k) for k in NETWORK_FLAGS if getattr(args, k) is not None}


def parse_args(argv=None) -> argparse.Namespace:
    p = cli.ArgumentParser(prog="python -m crane_mjx.train", description=__doc__,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--preset", choices=sorted(TRAIN_PRESETS), default="smoke",
                   help="smoke (minutes on 2 CPU cores, default), cpu, cpu_tcp_1s (learns on CPU), paper (GPU scale)")
    p.add_argument("--variant", choices=RRL_VARIANTS, default="tracking_antiswing_rrl",
                   help="tracking_rrl (no anti-swing) or tracking_antiswing_rrl (full system, default)")
    p.add_argument("--logdir", type=pathlib.Path, default=None,
                   help="default: runs/<preset>_<variant>, with --backend native runs/<preset>_<variant>_native")
    p.add_argument("--backend", choices=BACKENDS, default=None,
                   help="physics engine: mjx (MuJoCo XLA, the default) or native (MuJoCo C on the host through a "
                        "callback, several times faster on CPU; not on a GPU; docs/task.md)")
    p.add_argument("--resume", action="store_true", help="continue from the last complete checkpoint in --logdir")
    p.add_argument("--init-from", type=pathlib.Path, default=None, metavar="RUN",
                   help="start from another run's parameters (normaliser, policy, value; its best checkpoint, or "
                        "RUN/checkpoints/<step>) instead of the zero residual; the networks must match (ours)")
    p.add_argument("--scale-range", type=float, nargs=2, default=None, metavar=("LO", "HI"),
                   help="domain-randomisation scale range (default: the preset's, 0.5 1.5)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override an env config value, e.g. --set termination.episode_steps=600 (JSON value)")
    p.add_argument("--time-budget-min", type=float, default=None, metavar="MIN",
                   help="stop cleanly at the first evaluation after this many minutes (resume later; default: none)")
    p.add_argument("--host-devices", type=int, default=None, metavar="N",
                   help="CPU: split this machine into N XLA devices and train data-parallel over them (default: "
                        "$CRANE_MJX_HOST_DEVICES, else 1); a process setting, not part of the run's config")
    g_hosts = p.add_argument_group("several hosts (jax.distributed; docs/devices.md)")
    g_hosts.add_argument("--coordinator", default=None, metavar="HOST:PORT",
                         help="address of process 0: this process joins a training of --num-processes processes")
    g_hosts.add_argument("--num-processes", type=int, default=None, metavar="N", help="processes in all (with --coordinator)")
    g_hosts.add_argument("--process-id", type=int, default=None, metavar="I", help="this process's index, 0..N-1")
    p.add_argument("--no-progress", action="store_true",
                   help="no status lines between evaluations (compiling, training); the line per evaluation stays")
    g = p.add_argument_group("PPO hyper-parameters", "default: the chosen preset's value, listed per preset for "
                             "--variant tracking_antiswing_rrl (cpu_tcp_1s with tracking_rrl: reward-scaling 0.003, "
                             "8M steps, 17 evaluations); true/false flags take true or false")
    for f in dataclasses.fields(PPOConfig):
        if f.name == "network":
            continue
        is_bool = isinstance(f.default, bool)
        kind = int if f.default is None else type(f.default)  # the one optional field, max_devices_per_host, is int
        defaults = _preset_defaults(f.name, lambda c, n=f.name: getattr(c.ppo, n))
        g.add_argument(_flag(f.name), type=_parse_bool if is_bool else kind, default=None,
                       dest=f"ppo_{f.name}", metavar="{true,false}" if is_bool else kind.__name__.upper(),
                       help=f"{PPO_HELP[f.name]} ({defaults})")
    network_help = {"policy_hidden": "policy MLP layer widths", "value_hidden": "value MLP layer widths",
                    "init_noise_std": "initial std of the residual's Gaussian exploration (action units)",
                    "privileged_critic": "value network also sees the container state (asymmetric actor-critic; ours)",
                    "gate_policy": "policy mean 0 and no policy gradient where the residual does not act (ours)"}
    for name in NETWORK_FLAGS:
        default = NetworkConfig.__dataclass_fields__[name].default
        defaults = _preset_defaults(name, lambda c, n=name: getattr(c.ppo.network, n))
        if isinstance(default, bool):
            g.add_argument(_flag(name), type=_parse_bool, default=None, metavar="{true,false}",
                           help=f"{network_help[name]} ({defaults})")
        elif isinstance(default, tuple):
            g.add_argument(_flag(name), type=int, nargs="+", default=None, metavar="WIDTH",
                           help=f"{network_help[name]} ({defaults})")
        else:
            g.add_argument(_flag(name), type=type(default), default=None, metavar=type(default).__name__.upper(),
                           help=f"{network_help[name]} ({defaults})")
    return p.parse_args(argv)


def join_hosts(args) -> bool:
    """``jax.distributed.initialize`` for a multi-host run (before JAX starts its backends); False, and nothing
    done, without ``--coordinator``. Brax then splits the envs over every device of every process and averages
    the gradients across all of them; process 0 evaluates, checkpoints and writes the run's files."""
    given = [args.coordinator is not None, args.num_processes is not None, args.process_id is not None]
    if not any(given):
        return False
    if not all(given):
        raise ConfigError("--coordinator, --num-processes and --process-id go together (a multi-host run)")
    if args.num_processes < 1 or not 0 <= args.process_id < args.num_processes:
        raise ConfigError(f"--process-id must be in [0, --num-processes={args.num_processes}), got {args.process_id}")
    if args.time_budget_min is not None:  # process 0 alone would stop; the others would wait for it
        raise ConfigError("--time-budget-min stops process 0 alone; it is not available in a multi-host run")
    if _xla.backends_initialized():
        raise ConfigError("--coordinator: JAX already started in this process; the hosts join before anything else")
    import jax  # noqa: PLC0415

    try:  # collectives of CPU devices across processes (GPUs use NCCL whatever this says)
        jax.config.update("jax_cpu_collectives_implementation", "gloo")
    except AttributeError:  # pragma: no cover - a JAX where the option is gone (gloo being its only choice)
        pass
    _xla.host_local_pmap_outputs()
    try:
        jax.distributed.initialize(coordinator_address=args.coordinator, num_processes=args.num_processes,
                                   process_id=args.process_id)
    except Exception as err:  # an unreachable coordinator, a port in use, a second process 0: one line
        raise ConfigError(f"--coordinator {args.coordinator}: could not join the run ({type(err).__name__}: "
                          f"{str(err).splitlines()[0] if str(err) else ''})") from None
    return True


def local_devices_used(ppo: PPOConfig) -> int:
    """The local devices Brax trains on: all of the process's, at most ``ppo.max_devices_per_host``."""
    import jax  # noqa: PLC0415

    return min(jax.local_device_count(), ppo.max_devices_per_host or jax.local_device_count())


def primary_process(multi_host: bool) -> bool:
    """Whether this process writes the run's files: always on one host, process 0 of a multi-host run (a
    shared --logdir would otherwise race; the others' parameters are the same, Brax keeps them replicated)."""
    if not multi_host:
        return True
    import jax  # noqa: PLC0415

    return jax.process_index() == 0


def config_overrides(args) -> list[str]:
    """The command-line flags that change the run's config (as opposed to how this process runs it)."""
    names = [f.name for f in dataclasses.fields(PPOConfig) if f.name != "network"]
    flags = [_flag(n) for n in names if getattr(args, f"ppo_{n}") is not None]
    if args.scale_range is not None:
        flags.append("--scale-range")
    if args.backend is not None:
        flags.append("--backend")
    flags += [_flag(n) for n in _network_changes(args)]
    if args.set:
        flags.append("--set")
    return flags


def eval_interval(p: PPOConfig) -> float:
    """Env steps between two evaluations as the run was configured (Brax rounds up to whole updates)."""
    return p.num_timesteps / (p.num_evals - 1)


def evals_for(p: PPOConfig, remaining: int) -> int:
    """Brax num_evals for the ``remaining`` steps of a (resumed) run at the run's own evaluation interval;
    a fresh run gets its configured num_evals.  Without this a resumed run would spread its num_evals
    over the remaining steps and evaluate (and checkpoint) ever more often."""
    return max(2, round(remaining / eval_interval(p)) + 1)


def extend_run(cfg: TrainConfig, num_timesteps: int) -> TrainConfig:
    """The run's config with a new total step count (``--resume --num-timesteps``), same eval interval."""
    p = cfg.ppo
    return dataclasses.replace(cfg, ppo=dataclasses.replace(p, num_timesteps=num_timesteps,
                                                            num_evals=evals_for(p, num_timesteps)))


def build_config(args) -> TrainConfig:
    cfg = TRAIN_PRESETS[args.preset](args.variant)
    env_changes = {}
    if args.scale_range is not None:
        env_changes["randomization.scale_range"] = tuple(args.scale_range)
    if args.backend is not None:
        env_changes["backend"] = args.backend
    for item in args.set:
        key, value = parse_set(item)
        env_changes[key] = value
    env = replace(cfg.env, **env_changes) if env_changes else cfg.env
    ppo_changes = {f.name: getattr(args, f"ppo_{f.name}") for f in dataclasses.fields(PPOConfig)
                   if f.name != "network" and getattr(args, f"ppo_{f.name}") is not None}
    ppo = replace(cfg.ppo, **ppo_changes, **{f"network.{k}": v for k, v in _network_changes(args).items()})
    return dataclasses.replace(cfg, env=env, ppo=ppo)


def flag_of(key: str | None) -> str | None:
    """The command-line flag that sets the config value ``key`` ('ppo.num_envs' -> '--num-envs'), if one does."""
    if key is None:
        return None
    if key.startswith("ppo.network."):
        name = key.removeprefix("ppo.network.")
        return _flag(name) if name in NETWORK_FLAGS else None
    if key.startswith("ppo."):
        name = key.removeprefix("ppo.")
        return _flag(name) if name in {f.name for f in dataclasses.fields(PPOConfig)} else None
    return None


def error_line(err: Exception, name_flag: bool = True) -> str:
    """'error: ...' for a bad value; with ``name_flag``, the PPO flag that sets it ('--num-envs: ...')."""
    flag = flag_of(getattr(err, "key", None)) if name_flag else None
    return f"error: {flag}: {err}" if flag else f"error: {err}"


def read_history(logdir: pathlib.Path, up_to_step: int) -> list[dict]:
    """The evaluations of a run's train_summary.json up to ``up_to_step`` (its last complete checkpoint)."""
    path = logdir / "train_summary.json"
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
        import threading  # noqa: PLC0415

        self.counter, self.interval_s, self.stream = counter, interval_s, stream or sys.stdout
        self.t0 = time.perf_counter()
        self.last_eval_t = None  # perf_counter of the latest evaluation
        self.next_step = None  # the step of the next evaluation
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="crane_mjx-status", daemon=True)

    def start(self):
        print("compiling the training and evaluation programs (on 2 CPU cores this takes minutes; the first "
              "evaluation line follows)", file=self.stream, flush=True)
        self._thread.start()
        return self

    def line(self) -> str:
        now = time.perf_counter()
        if self.last_eval_t is None:
            return (f"  ... compiling and evaluating step 0: {now - self.t0:5.0f} s, {self.counter.lowerings} programs "
                    f"traced, {self.counter.backend_compile_s:.0f} s in XLA compiles")
        return (f"  ... training towards the evaluation at step {self.next_step:,d}: "
                f"{now - self.last_eval_t:5.0f} s since the last one")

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

    def __init__(self, logdir: pathlib.Path, cfg: TrainConfig, step_offset: int, progress: bool,
                 time_budget_s: float | None = None, wall_offset_s: float = 0.0):
        from tensorboardX import SummaryWriter  # noqa: PLC0415

        self.logdir, self.cfg, self.offset = logdir, cfg, step_offset
        self.time_budget_s = time_budget_s
        self.writer = SummaryWriter(str(logdir / "tb"))
        self.t0 = time.perf_counter()
        self.wall_offset_s = wall_offset_s  # wall-clock of the earlier runs a resumed run continues
        self.params = None
        self.train_episodes: dict[str, float] = {}
        self.history: list[dict] = []
        self.on_evaluation = lambda: None  # main() sets it to rewrite train_summary.json
        self.compilations = _xla.CompilationCounter()
        self._lowerings_seen = 0
        self.total = step_offset + cfg.ppo.num_timesteps
        self.interval = eval_interval(cfg.ppo)
        self.previous_eval = None  # (step, perf_counter, XLA compile s so far) at the latest evaluation: for the ETA
        self.status = StatusLine(self.compilations).start() if progress else None
        self.interrupt = InterruptFlag()  # main() arms it around ppo.train

    def policy_params_fn(self, step, make_policy, params):
        self.params = params

    def progress_fn(self, step, metrics):
        if not any(k.startswith("eval/") for k in metrics):
            return self._training_episodes(step, metrics)
        step = int(step) + self.offset
        if self.offset and step == self.offset and any(h["step"] == step for h in self.history):
            return  # a resumed run's initial evaluation repeats its checkpoint's: keep the original row
        elapsed = time.perf_counter() - self.t0
        scalars = {k: float(v) for k, v in metrics.items() if _is_scalar(v)}
        for k, v in scalars.items():
            self.writer.add_scalar(k, v, step)
        done_steps = step - self.offset
        sps = done_steps / elapsed if elapsed > 0 and done_steps > 0 else 0.0
        self.writer.add_scalar("train/sps_wallclock", sps, step)
        self.writer.flush()
        if self.params is not None:
            checkpoint.save(self.logdir, step, self.params, scalars, elapsed)
        # wall_time_s adds up across resumes (the training's total wall-clock); sps is this run's
        row = {"step": step, "wall_time_s": self.wall_offset_s + elapsed, "sps": sps,
               "success": scalars.get(SUCCESS_KEY), "return": scalars.get(RETURN_KEY),
               "train_success": self.train_episodes.get(TRAIN_SUCCESS_KEY),
               "train_return": self.train_episodes.get(TRAIN_RETURN_KEY),
               # jit cache misses since the previous evaluation: 0 once the training epoch and the evaluator
               # are compiled (a recompiling loop would pay minutes per evaluation on CPU)
               "compilations": self.compilations.lowerings - self._lowerings_seen,
               "compile_s_total": self.compilations.backend_compile_s}
        self._lowerings_seen = self.compilations.lowerings
        self.writer.add_scalar("train/compilations_since_last_eval", row["compilations"], step)
        self.writer.add_scalar("train/xla_compile_s_total", row["compile_s_total"], step)
        self.history.append(row)
        self.on_evaluation()
        now, compile_s = time.perf_counter(), self.compilations.backend_compile_s
        eta = self.eta_text(step, now, compile_s)
        self.previous_eval = (step, now, compile_s)
        line = (f"step {step:>11,d}/{self.total:,d}  {sps:8.0f} steps/s  ETA {eta:>9}  "
                f"eval success {100 * (row['success'] or 0):5.1f} %  return {row['return'] or 0:9.2f}")
        if row["train_success"] is not None:
            line += (f"  | training episodes: success {100 * row['train_success']:5.1f} %  "
                     f"return {row['train_return']:9.2f}")
        print(line, flush=True)
        if self.status is not None:
            nxt = step + self.interval
            self.status.evaluated(int(min(nxt, self.total)) if step < self.total else None)
        if self.interrupt.is_set() and step < self.total:
            raise StopRequested
        if self.time_budget_s is not None and elapsed > self.time_budget_s and step < self.total:
            raise TimeBudgetReached(f"time budget of {self.time_budget_s:.0f} s reached at step {step:,d}; "
                                    "continue with --resume")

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
        policy, exploration noise on), every ppo.training_metrics_steps; its step counts this run only."""
        step = int(step) + self.offset
        scalars = {"train_episode/" + k.removeprefix("episode/"): float(v) for k, v in metrics.items()
                   if _is_scalar(v)}
        for k, v in scalars.items():
            self.writer.add_scalar(k, v, step)
        self.train_episodes = scalars

    def close(self):
        if self.status is not None:
            self.status.stop()
        self.writer.close()


def _is_scalar(v) -> bool:
    import numpy as np  # noqa: PLC0415

    return np.ndim(v) == 0


def plot_curve(history: list[dict], path: pathlib.Path, title: str) -> None:
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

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
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    args = parse_args(argv)
    suffix = "" if args.backend in (None, "mjx") else f"_{args.backend}"
    logdir = args.logdir or pathlib.Path("runs") / f"{args.preset}_{args.variant}{suffix}"
    offset, restore_params, previous = 0, None, []
    fresh_resume = False  # --resume of a run that has no complete checkpoint yet: start it from its config.json
    try:
        if args.time_budget_min is not None and not args.time_budget_min > 0:
            raise ConfigError(f"--time-budget-min must be > 0, got {args.time_budget_min}")
        multi_host = join_hosts(args)
        if args.host_devices is not None:
            if args.host_devices < 1:
                raise ConfigError(f"--host-devices must be >= 1, got {args.host_devices}")
            try:
                _xla.request_host_devices(args.host_devices)  # before JAX starts its backends
            except RuntimeError as err:
                raise ConfigError(f"--host-devices: {err}") from None
        # the process that writes the run's files (all of them on one host); after the device count is set
        primary = primary_process(multi_host)
        if args.resume:
            ignored = [f for f in config_overrides(args) if f != "--num-timesteps"]
            if ignored:
                raise ConfigError(f"--resume continues the run with its own config.json; these flags would be "
                                  f"ignored: {', '.join(ignored)} (start a new --logdir to change them; "
                                  "--num-timesteps may extend the run)")
            if args.init_from is not None:
                raise ConfigError("--init-from starts a new run; --resume continues one (give one of them)")
            cfg = checkpoint.read_config(logdir)
            if args.ppo_num_timesteps is not None:
                cfg = extend_run(cfg, args.ppo_num_timesteps)
            latest = checkpoint.latest_step(logdir)
            fresh_resume = latest is None
            offset = latest or 0
            previous = [] if fresh_resume else read_history(logdir, offset)
        else:
            cfg = build_config(args)
            if primary and checkpoint.latest_step(logdir) is not None:
                raise ConfigError(f"{logdir} already holds checkpoints: pass --resume to continue it, "
                                  "or choose another --logdir")
            if primary and (logdir / checkpoint.CONFIG_FILE).is_file():
                raise ConfigError(f"{logdir} holds the {checkpoint.CONFIG_FILE} of a run that has no checkpoint yet "
                                  "(killed before its first evaluation?): pass --resume to start it with that config, "
                                  "or choose another --logdir")
            if args.init_from is not None:
                init_dir, init_step = checkpoint.resolve(args.init_from, "best")
                init_cfg = checkpoint.read_config(init_dir)
                if (init_cfg.ppo.network, init_cfg.env.residual.space) != (cfg.ppo.network, cfg.env.residual.space):
                    raise ConfigError(f"--init-from {args.init_from}: its network or residual space differs from "
                                      "this run's (the parameters would not fit)")
        import jax  # noqa: PLC0415

        devices = local_devices_used(cfg.ppo)
        validate_train(cfg, device_count=devices * jax.process_count())  # Brax splits over every process's devices
        remaining = cfg.ppo.num_timesteps - offset
        if remaining <= 0:
            print(f"{logdir}: already trained for {offset:,d} >= {cfg.ppo.num_timesteps:,d} steps; nothing to do")
            return 0
    except UserError as err:
        print(error_line(err, name_flag=not args.resume), file=sys.stderr)  # a resumed run's values are its config.json's
        return 2

    _xla.enable_compilation_cache()
    from crane_mjx.learn._compat import patch_brax_evaluator, patch_jax  # noqa: PLC0415

    patch_jax()  # brax 0.14.2: initial training state placed as pmap places it (no second epoch compile)
    patch_brax_evaluator()  # and its evaluation buffer committed like later ones (no second evaluator compile)
    from crane_mjx.sim import _mjx  # noqa: F401, PLC0415  (quiet MJX before brax imports it)
    # isort: split
    from brax.training.agents.ppo import train as ppo  # noqa: PLC0415

    from crane_mjx.learn.policy import build_networks, param_template  # noqa: PLC0415
    from crane_mjx.learn.wrappers import FixedEpisodes, wrap_for_brax_training  # noqa: PLC0415
    from crane_mjx.sim.env import CraneLiftEnv  # noqa: PLC0415

    if fresh_resume:
        print(f"{logdir}: no complete checkpoint yet (nothing was trained); starting the run from its "
              f"{checkpoint.CONFIG_FILE}")
    elif args.resume or args.init_from is not None:
        template = param_template(build_networks(cfg), cfg.ppo.network)
    try:
        if args.resume and not fresh_resume:
            restore_params, _ = checkpoint.restore(logdir, offset, template)
            print(f"resuming {logdir} from step {offset:,d}")
        elif args.init_from is not None:
            restore_params, _ = checkpoint.restore(init_dir, init_step, template)
            print(f"starting from the parameters of {init_dir} step {init_step:,d}")
    except UserError as err:
        print(error_line(err), file=sys.stderr)
        return 2
    if primary:
        checkpoint.write_config(logdir, cfg)  # creates logdir
        if args.init_from is not None:
            files.write_json(logdir / checkpoint.INIT_FROM_FILE, {"run": str(init_dir), "step": init_step})
    env = CraneLiftEnv(cfg.env)
    budget = None if args.time_budget_min is None else 60.0 * args.time_budget_min
    logger = Logger(logdir, dataclasses.replace(cfg, ppo=dataclasses.replace(cfg.ppo, num_timesteps=remaining)),
                    offset, progress=not args.no_progress, time_budget_s=budget,
                    wall_offset_s=previous[-1]["wall_time_s"] if previous else 0.0)
    logger.history = list(previous)
    t0 = time.perf_counter()
    command = command_line("crane_mjx.train", argv)
    logger.on_evaluation = lambda: write_summary(logdir, cfg, logger, offset, t0, command)
    kwargs = ppo_kwargs(cfg)
    kwargs["num_timesteps"] = remaining
    kwargs["num_evals"] = evals_for(cfg.ppo, remaining)
    kwargs["seed"] = cfg.ppo.seed + offset  # a resumed run continues with fresh randomness
    stopped, interrupted = None, False
    try:
        wrap = functools.partial(wrap_for_brax_training, network=cfg.ppo.network)
        eval_env = FixedEpisodes(CraneLiftEnv(cfg.env), cfg.ppo.eval_seed) if cfg.ppo.fixed_eval_episodes else None
        with logger.interrupt.deferred():  # Ctrl-C: stop at the next evaluation (see learn/interrupt.py)
            ppo.train(environment=env, eval_env=eval_env, wrap_env_fn=wrap, progress_fn=logger.progress_fn,
                      policy_params_fn=logger.policy_params_fn, restore_params=restore_params, **kwargs)
    except TimeBudgetReached as err:
        stopped = str(err)
        print(stopped)
    except (StopRequested, KeyboardInterrupt):
        # StopRequested: the first Ctrl-C, raised at the evaluation after it (its checkpoint saved);
        # KeyboardInterrupt: a Ctrl-C outside the armed block (compilation set-up) or from a caller's handler.
        # What the last evaluation saved (checkpoint, summary, curve) stays; the summary says where it stopped
        last = logger.history[-1]["step"] if logger.history else offset
        stopped = (f"interrupted (Ctrl-C) after the evaluation at step {last:,d}; continue with "
                   f"--resume --logdir {logdir}")
        print(f"\n{stopped}", file=sys.stderr)
        interrupted = True
    finally:
        logger.close()
    if not primary:  # Brax evaluated, checkpointed and reported on process 0 only
        print(f"process {jax.process_index()} of {jax.process_count()}: done")
        return 130 if interrupted else 0
    summary = write_summary(logdir, cfg, logger, offset, t0, command, stopped)
    print(f"done: {summary['env_steps']:,d} env steps, {summary['wall_time_s_this_run']:.0f} s this run; "
          f"best {summary['best'] and summary['best']['score']}")
    return 130 if interrupted else 0


def _best_or_none(logdir: pathlib.Path) -> dict | None:
    """best.json for the summary; a damaged one (replaced at the next checkpoint) must not stop a training."""
    try:
        return checkpoint.read_best(logdir)
    except checkpoint.CheckpointError:
        return None


def write_summary(logdir: pathlib.Path, cfg: TrainConfig, logger: Logger, offset: int, t0: float, command: str,
                  stopped: str | None = None) -> dict:
    """train_summary.json and training_curve.png: written after every evaluation (so a killed run keeps its
    history and curve up to its last checkpoint) and once more at the end."""
    import jax  # noqa: PLC0415

    wall = time.perf_counter() - t0
    dev = jax.devices()[0]
    devices = local_devices_used(cfg.ppo)
    final_step = logger.history[-1]["step"] if logger.history else offset
    summary = {
        "variant": cfg.variant, "logdir": str(logdir), "env_steps": final_step,
        "wall_time_s_this_run": wall, "steps_this_run": final_step - offset,
        "wall_time_s_total": logger.history[-1]["wall_time_s"] if logger.history else None,
        "steps_per_s_this_run": (final_step - offset) / wall if wall > 0 else None,
        "device": f"{dev.platform}:{getattr(dev, 'device_kind', '')}", "devices": devices,
        "processes": jax.process_count(), "jax": jax.__version__,
        "best": _best_or_none(logdir),
        "command": command, "stopped_early": stopped,
        "time_to_train": time_to_train(logger.history) if len(logger.history) >= 2 else None,
        "history": logger.history,
    }
    files.write_json(logdir / "train_summary.json", summary)  # atomic: a kill leaves the old summary or the new one
    plot_curve(logger.history, logdir / "training_curve.png", f"{cfg.variant} ({summary['device']})")
    return summary


if __name__ == "__main__":
    sys.exit(main())
