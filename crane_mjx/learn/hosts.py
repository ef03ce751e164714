"""Devices and hosts of a training: this machine split into XLA host devices, several processes joined by
``jax.distributed``, and which process writes the run's files.

JAX fixes its device count when its backends start, so everything here that changes devices runs before
anything else touches JAX (``crane_mjx.learn.train.prepare`` calls it first); JAX is imported inside the
functions for that reason.
"""

from __future__ import annotations

from crane_mjx import _xla
from crane_mjx.errors import ConfigError
from crane_mjx.learn.ppo_config import PPOConfig


def request_host_devices(count: int | None) -> None:
    """``--host-devices N``: split this machine's CPU into N XLA devices (None: the environment's default)."""
    if count is None:
        return
    if count < 1:
        raise ConfigError(f"--host-devices must be >= 1, got {count}")
    try:
        _xla.request_host_devices(count)  # before JAX starts its backends
    except RuntimeError as err:
        raise ConfigError(f"--host-devices: {err}") from None


def join_hosts(args) -> bool:
    """``jax.distributed.initialize`` for a multi-host run (``--coordinator``, ``--num-processes``,
    ``--process-id``; before JAX starts its backends); False, and nothing done, without ``--coordinator``.
    Brax then splits the envs over every device of every process and averages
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
    import jax

    try:  # collectives of CPU devices across processes (GPUs use NCCL whatever this says)
        jax.config.update("jax_cpu_collectives_implementation", "gloo")
    except AttributeError:  # pragma: no cover - a JAX where the option is gone (gloo being its only choice)
        pass
    _xla.host_local_pmap_outputs()
    try:
        jax.distributed.initialize(
            coordinator_address=args.coordinator, num_processes=args.num_processes, process_id=args.process_id
        )
    except Exception as err:  # an unreachable coordinator, a port in use, a second process 0: one line
        raise ConfigError(
            f"--coordinator {args.coordinator}: could not join the run ({type(err).__name__}: "
            f"{str(err).splitlines()[0] if str(err) else ''})"
        ) from None
    return True


def local_devices_used(ppo: PPOConfig) -> int:
    """The local devices Brax trains on: all of the process's, at most ``ppo.max_devices_per_host``."""
    import jax

    return min(jax.local_device_count(), ppo.max_devices_per_host or jax.local_device_count())


def primary_process(multi_host: bool) -> bool:
    """Whether this process writes the run's files: always on one host, process 0 of a multi-host run (a
    shared --logdir would otherwise race; the others' parameters are the same, Brax keeps them replicated)."""
    if not multi_host:
        return True
    import jax

    return jax.process_index() == 0
