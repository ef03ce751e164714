"""Train the residual policy with Brax PPO (paper, section 3.2.2).

    python -m crane_mjx.train                                   # quick preset, full system, ~10 min on 2 cores
    python -m crane_mjx.train --preset paper --variant tracking_rrl --logdir runs/trk_rrl
    python -m crane_mjx.train --logdir runs/trk_rrl --resume    # continue a killed run

Every PPO hyper-parameter is a flag (``--learning-rate``, ``--num-envs``, ...); env config values can be
overridden with ``--set task.side=left`` (dotted names of ``crane_mjx.sim.config.EnvConfig``).  Writes
``<logdir>/config.json``, Orbax checkpoints at every evaluation in ``<logdir>/checkpoints/<step>``
(best by eval success marked in ``checkpoints/best.json``), TensorBoard scalars and
``train_summary.json`` + ``training_curve.png`` after every evaluation.
"""

from __future__ import annotations

import dataclasses
import functools
import pathlib
import sys

import crane_mjx  # noqa: F401  (XLA flags before JAX)
from crane_mjx import _xla, cli, files
from crane_mjx.errors import ConfigError, OutputError, UserError
from crane_mjx.fields import replace
from crane_mjx.learn import checkpoint, flags, hosts
from crane_mjx.learn.interrupt import StopRequested
from crane_mjx.learn.ppo_config import (
    TrainConfig,
    epoch_env_steps,
    eval_env_config,
    extend_run,
    ppo_kwargs,
    validate_train,
)
from crane_mjx.learn.progress import Logger, TimeBudgetReached, read_history
from crane_mjx.provenance import command_line


@dataclasses.dataclass(frozen=True)
class RunPlan:
    """What a training process will do, decided and checked before anything compiles (``prepare``)."""

    cfg: TrainConfig  # the whole run's config, as config.json holds it
    logdir: pathlib.Path
    offset: int = 0  # env steps trained before this process (a resumed run's last complete checkpoint)
    history: tuple[dict, ...] = ()  # the evaluations of the earlier processes
    resume: bool = False  # continue the run in logdir (from its checkpoint at ``offset``, if it has one)
    init_from: tuple[pathlib.Path, int] | None = None  # (run, step) whose parameters start a new run
    primary: bool = True  # this process writes the run's files (process 0 of a multi-host run)
    progress: bool = True  # status lines between evaluations
    time_budget_s: float | None = None
    command: str = ""  # the command line, recorded in the summary
    lock: files.FolderLock | None = None  # the run folder's, held while this process trains

    @property
    def remaining(self) -> int:
        """Env steps this process trains."""
        return self.cfg.ppo.num_timesteps - self.offset

    @property
    def switch_ahead(self) -> int | None:
        """The step of the run's learning-rate switch (``ppo.learning_rate_switch_step``) if this part starts
        before it: then the part ends there and the next one continues from its checkpoint (``after_switch``)."""
        switch = self.cfg.ppo.learning_rate_switch_step
        return switch if switch and self.offset < switch else None

    @property
    def learning_rate(self) -> float:
        """The learning rate of this part of the run."""
        p = self.cfg.ppo
        switched = p.learning_rate_switch_step and self.offset >= p.learning_rate_switch_step
        return p.learning_rate_after_switch if switched else p.learning_rate

    def epochs_left(self) -> tuple[int, int]:
        """(epochs, env steps per epoch) this part trains: the whole run's epochs of Brax's length less those
        done (up to the learning-rate switch if it is ahead), so a run resumed from one of its checkpoints
        evaluates at the same steps as one never stopped.  (Handing Brax the remaining steps and evaluations
        instead lets it round a part's epoch from those: the paper preset's 50,000,000-step run resumed at
        22,528,000 would evaluate every 1,966,080 steps.)"""
        p = self.cfg.ppo
        epoch = epoch_env_steps(p, self.cfg.env.residual.hold_steps)
        end = self.switch_ahead or max(p.num_evals - 1, 1) * epoch
        return max(1, -(-(end - self.offset) // epoch)), epoch

    def brax_kwargs(self) -> dict:
        """``brax.training.agents.ppo.train``'s keywords for this part of the run, at the run's own epoch length
        and the part's learning rate, with fresh randomness after a resume or a switch."""
        p = self.cfg.ppo
        if not self.offset and self.switch_ahead is None:  # a fresh run: its config as it is
            return ppo_kwargs(self.cfg)
        epochs, epoch = self.epochs_left()
        part = dataclasses.replace(
            p,
            num_timesteps=epochs * epoch,
            num_evals=epochs + 1,
            seed=p.seed + self.offset,
            learning_rate=self.learning_rate,
        )
        return ppo_kwargs(dataclasses.replace(self.cfg, ppo=part))

    def after_switch(self) -> RunPlan:
        """The part after the learning-rate switch: the run continued from its checkpoint at the switch, as a
        ``--resume`` would (in this process: its logger keeps the history, the wall-clock and the budget)."""
        return dataclasses.replace(self, offset=self.switch_ahead, resume=True)

    def describe(self) -> str:
        """What ``--dry-run`` prints."""
        p, what = self.cfg.ppo, "resume" if self.resume else "new run"
        start = f" from step {self.offset:,d}" if self.offset else ""
        init = f", parameters of {self.init_from[0]} step {self.init_from[1]:,d}" if self.init_from else ""
        parts = [self] if self.switch_ahead is None else [self, self.after_switch()]
        rate = f"learning rate {self.learning_rate:g}"
        if self.switch_ahead is not None:
            rate += f" to step {self.switch_ahead:,d}, then {p.learning_rate_after_switch:g}"
        return (
            f"{what}{start}{init}: {self.logdir}, {self.cfg.variant}, {self.cfg.env.backend} physics, "
            f"{self.remaining:,d} env steps to {p.num_timesteps:,d} in {p.num_envs} envs, "
            f"{sum(part.epochs_left()[0] for part in parts) + 1} evaluations of {p.num_eval_envs} episodes, {rate}"
        )


def default_logdir(args) -> pathlib.Path:
    suffix = "" if args.backend in (None, "auto", "mjx") else f"_{args.backend}"
    return pathlib.Path("runs") / f"{args.preset}_{args.variant}{suffix}"


def prepare(args, argv=None) -> RunPlan:
    """Check the command line against the run's files and config and decide what this process does; raises a
    ``UserError`` (one line) for anything wrong.  Joins the hosts of a multi-host run and sets the host device
    count (both before JAX starts); compiles nothing."""
    logdir = args.logdir or default_logdir(args)
    if args.time_budget_min is not None and not args.time_budget_min > 0:
        raise ConfigError(f"--time-budget-min must be > 0, got {args.time_budget_min}")
    multi_host = hosts.join_hosts(args)
    hosts.request_host_devices(args.host_devices)
    primary = hosts.primary_process(multi_host)  # after the device count is set
    lock = files.FolderLock(logdir, "training run")
    if primary:  # one writer per run folder (the processes of a multi-host run share process 0's)
        lock.check()
    offset, history, init_from = 0, [], None
    if args.resume:
        ignored = [f for f in flags.config_overrides(args) if f != "--num-timesteps"]
        if ignored:
            raise ConfigError(
                f"--resume continues the run with its own config.json; these flags would be "
                f"ignored: {', '.join(ignored)} (start a new --logdir to change them; "
                "--num-timesteps may extend the run)"
            )
        if args.init_from is not None:
            raise ConfigError("--init-from starts a new run; --resume continues one (give one of them)")
        cfg = checkpoint.read_config(logdir)
        if args.ppo_num_timesteps is not None:
            cfg = extend_run(cfg, args.ppo_num_timesteps)
        offset = checkpoint.latest_step(logdir) or 0  # 0: killed before its first checkpoint, start it afresh
        history = read_history(logdir, offset) if offset else []
    else:
        cfg = flags.build_config(args)
        if primary and checkpoint.latest_step(logdir) is not None:
            raise ConfigError(
                f"{logdir} already holds checkpoints: pass --resume to continue it, or choose another --logdir"
            )
        if primary and (logdir / checkpoint.CONFIG_FILE).is_file():
            raise ConfigError(
                f"{logdir} holds the {checkpoint.CONFIG_FILE} of a run that has no checkpoint yet and that no "
                "process is writing (it stopped before its first evaluation): pass --resume to start it with "
                "that config, or choose another --logdir"
            )
        if args.init_from is not None:
            init_from = checkpoint.resolve(args.init_from, "best")
            init_cfg = checkpoint.read_config(init_from[0])
            # the mirror-symmetric policy has the plain network's parameters: either may start from the other
            init_net = dataclasses.replace(
                init_cfg.ppo.network, mirror_symmetric_policy=cfg.ppo.network.mirror_symmetric_policy
            )
            if (init_net, init_cfg.env.residual.space) != (cfg.ppo.network, cfg.env.residual.space):
                raise ConfigError(
                    f"--init-from {args.init_from}: its network or residual space differs from "
                    "this run's (the parameters would not fit)"
                )
    import jax  # after the hosts joined and the host device count is set

    if not args.resume and flags.engine_left_to_the_machine(args):
        # whatever the preset's engine: the one that suits this machine, recorded in config.json
        cfg = dataclasses.replace(cfg, env=replace(cfg.env, backend=cli.resolve_backend("auto")))

    # Brax splits the envs over every device of every process
    validate_train(cfg, device_count=hosts.local_devices_used(cfg.ppo) * jax.process_count())
    if primary and not args.dry_run:
        lock.acquire(command_line("crane_mjx.train", argv))  # held until the process ends
        for removed in checkpoint.remove_incomplete(logdir):  # a partial checkpoint of a killed or full-disk save
            print(f"removed the incomplete checkpoint {removed}")
    return RunPlan(
        cfg=cfg,
        logdir=logdir,
        offset=offset,
        history=tuple(history),
        resume=args.resume,
        init_from=init_from,
        primary=primary,
        progress=not args.no_progress,
        time_budget_s=None if args.time_budget_min is None else 60.0 * args.time_budget_min,
        command=command_line("crane_mjx.train", argv),
        lock=lock if primary and not args.dry_run else None,
    )


def _restore_params(plan: RunPlan):
    """The parameters a resumed or initialised run starts from (None: Brax's fresh networks)."""
    if not plan.offset and plan.init_from is None:
        return None
    from crane_mjx.learn.policy import build_networks, param_template

    template = param_template(build_networks(plan.cfg), plan.cfg.ppo.network)
    run, step = (plan.logdir, plan.offset) if plan.offset else plan.init_from
    params, _ = checkpoint.restore(run, step, template)
    print(
        f"resuming {plan.logdir} from step {plan.offset:,d}"
        if plan.offset
        else f"starting from the parameters of {run} step {step:,d}"
    )
    return params


def run(plan: RunPlan) -> int:
    """Train as planned: 0 when done, 130 after a Ctrl-C (stopped at an evaluation, resumable), 2 for a
    checkpoint that cannot be restored."""
    if plan.remaining <= 0:
        print(
            f"{plan.logdir}: already trained for {plan.offset:,d} >= {plan.cfg.ppo.num_timesteps:,d} steps; "
            "nothing to do"
        )
        return 0
    _xla.enable_compilation_cache()
    cli.note_engine(plan.cfg.env.backend)
    from crane_mjx.learn import _compat

    _compat.patch_jax()  # brax 0.14.2: initial training state placed as pmap places it (no second epoch compile)
    _compat.patch_brax_evaluator()  # and its evaluation buffer committed like later ones (no second compile)
    _compat.patch_brax_episode_metrics()  # its training-episode metrics on NumPy (no compile per callback)
    import jax

    from crane_mjx.learn._brax import ppo
    from crane_mjx.learn.wrappers import FixedEpisodes, wrap_for_brax_training
    from crane_mjx.sim.env import CraneLiftEnv

    if plan.resume and not plan.offset:
        print(
            f"{plan.logdir}: no complete checkpoint yet (nothing was trained); starting the run from its "
            f"{checkpoint.CONFIG_FILE}"
        )
    try:
        restore_params = _restore_params(plan)
    except UserError as err:
        print(flags.error_line(err), file=sys.stderr)
        return 2
    if plan.primary:
        checkpoint.write_config(plan.logdir, plan.cfg)  # creates logdir
        if plan.init_from is not None:
            files.write_json(
                plan.logdir / checkpoint.INIT_FROM_FILE, {"run": str(plan.init_from[0]), "step": plan.init_from[1]}
            )
    cfg = plan.cfg
    logger = Logger(
        plan.logdir,
        cfg,
        plan.offset,
        progress=plan.progress,
        history=list(plan.history),
        time_budget_s=plan.time_budget_s,
        command=plan.command,
        writes_files=plan.primary,
    )
    stopped, interrupted = None, False
    try:
        eval_env = CraneLiftEnv(eval_env_config(cfg))
        if cfg.ppo.fixed_eval_episodes:
            eval_env = FixedEpisodes(eval_env, cfg.ppo.eval_seed)
        while True:  # one part, or two with a learning-rate switch ahead
            with logger.interrupt.deferred():  # Ctrl-C: stop at the next evaluation (see learn/interrupt.py)
                _, trained_params, _ = ppo.train(
                    environment=CraneLiftEnv(cfg.env),
                    eval_env=eval_env,
                    wrap_env_fn=functools.partial(
                        wrap_for_brax_training,
                        network=cfg.ppo.network,
                        # what is left of the burn-in (a resumed run's continues where it was), per env
                        burn_in_steps_per_env=-(
                            -max(0, cfg.ppo.critic_burn_in_steps - plan.offset) // cfg.ppo.num_envs
                        ),
                    ),
                    progress_fn=logger.progress_fn,
                    policy_params_fn=logger.policy_params_fn,
                    restore_params=restore_params,
                    **plan.brax_kwargs(),
                )
            if plan.switch_ahead is None:
                break
            # The switch: the next part starts from the parameters Brax returns, those of the checkpoint just
            # written at the switch (networks and normaliser), with a fresh Adam, as a --resume from it would
            plan, restore_params = plan.after_switch(), trained_params
            logger.continue_at(plan.offset)
            print(
                f"step {plan.offset:,d}: learning rate {cfg.ppo.learning_rate:g} -> {plan.learning_rate:g}, from "
                "the parameters of this checkpoint (Adam restarts; the training epoch compiles again)"
            )
    except TimeBudgetReached as err:
        stopped = str(err)
        print(stopped)
    except OutputError as err:  # a full disk: what was complete stays, the partial checkpoint is gone
        print(f"error: {full_disk_line(err, plan.logdir)}", file=sys.stderr)
        return 2
    except (StopRequested, KeyboardInterrupt):
        # StopRequested: the first Ctrl-C, raised at the evaluation after it (its checkpoint saved);
        # KeyboardInterrupt: a Ctrl-C outside the armed block (compilation set-up) or from a caller's handler.
        # What the last evaluation saved (checkpoint, summary, curve) stays; the summary says where it stopped
        last = logger.history[-1]["step"] if logger.history else plan.offset
        stopped = (
            f"interrupted (Ctrl-C) after the evaluation at step {last:,d}; continue with "
            f"--resume --logdir {plan.logdir}"
        )
        print(f"\n{stopped}", file=sys.stderr)
        interrupted = True
    finally:
        logger.close()
    if not plan.primary:  # Brax evaluated, checkpointed and reported on process 0 only
        print(f"process {jax.process_index()} of {jax.process_count()}: done")
        return 130 if interrupted else 0
    try:
        summary = logger.write_summary(stopped)
    except OutputError as err:
        print(f"error: {err}; the run's checkpoints are complete: free space, then look at them", file=sys.stderr)
        return 2
    print(
        f"done: {summary['env_steps']:,d} env steps, {summary['wall_time_s_this_run']:.0f} s this run; "
        f"best {summary['best'] and summary['best']['score']}"
    )
    from_zero = not (plan.logdir / checkpoint.INIT_FROM_FILE).exists()
    if cfg.ppo.fixed_eval_episodes and (line := against_the_nominal(logger.history, from_zero)):
        print(line)
    return 130 if interrupted else 0


def full_disk_line(err: OutputError, logdir: pathlib.Path) -> str:
    """What a training that could not write a file says: the file and the cause, the last complete checkpoint,
    and the command that continues from it."""
    line = str(err)
    if not any(said in line for said in ("complete checkpoint", "no checkpoint is complete")):
        line += f"; {checkpoint.last_complete(logdir)}"  # a summary or curve failed, not a checkpoint
    return f"{line}; free space, then run the same command with --resume --logdir {logdir}"


def against_the_nominal(history: list[dict], started_from_zero: bool) -> str | None:
    """The run's best evaluation success against its step 0, which is the nominal controller on the same
    episodes when the residual started at zero (fixed evaluation episodes, no --init-from)."""
    rows = [h for h in history if h.get("success") is not None]
    if not rows or rows[0]["step"] != 0:
        return None
    best = max(rows, key=lambda h: h["success"])
    start = rows[0]["success"]
    what = "the nominal controller (step 0: zero residual)" if started_from_zero else "step 0"
    return (
        f"eval success: best {100 * best['success']:.1f} % at step {best['step']:,d}, last "
        f"{100 * rows[-1]['success']:.1f} %; {what} {100 * start:.1f} % on the same episodes "
        f"({100 * (best['success'] - start):+.1f} points)"
    )


def parse_args(argv=None):
    return flags.parser(__doc__).parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        plan = prepare(args, argv)
    except UserError as err:  # a resumed run's values are its config.json's: no flag to name
        print(flags.error_line(err, name_flag=not args.resume), file=sys.stderr)
        return 2
    if args.dry_run:
        print(plan.describe())
        return 0
    return run(plan)


if __name__ == "__main__":
    sys.exit(main())
