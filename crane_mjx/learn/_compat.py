"""Shims between brax 0.14.2 and the JAX releases we run (jax 0.9 here, 0.11 on the GPU machine).

``jax.device_put_replicated``, which brax's PPO calls once to place the initial training state on the
devices, is deprecated in jax 0.9 and removed in 0.11. Its jax-0.9 result also carries a different
sharding than what the training ``pmap`` returns (new pmap = jit of a shard_map over a mesh named after
the pmap axis), so the *second* training epoch missed the jit cache and compiled the whole epoch again:
measured 56 s on 2 CPU cores for the smoke preset, and not persisted under jax 0.9-0.10, whose cache skips
programs holding host callbacks (brax's training-episode metrics; jax 0.11 writes them). brax PR
google/brax#674 (open) makes the same diagnosis.

Its leaves also keep their weak types, which brax strips from every epoch's input and output but not
from the parameters it hands its evaluator at step 0, so the evaluation program was traced a second time
at the second evaluation (25 s of tracing on 2 CPU cores for the smoke preset).

``patch_jax`` installs a drop-in replacement -- stack ``len(devices)`` strong-typed copies along a new
leading axis, sharded over a mesh whose one axis has brax's pmap axis name -- so the state the first
epoch (and the first evaluation) receives already looks like what every later one receives.
``train.py`` checks the effect: every evaluation row of train_summary.json counts the compilations since
the previous one (0 from the second epoch on, ``tests/test_train.py``).

``patch_brax_evaluator``: brax's ``Evaluator`` donates a buffer of eval-env states to its jitted unroll. At
the first evaluation that buffer comes from a jitted reset of uncommitted keys, so it is *uncommitted*; at
every later one it is the previous unroll's output, *committed* to the device of the (committed) policy
parameters. jit keys its cache on that, so the evaluation program -- the scan of a whole episode of env
steps -- was lowered and compiled a second time at the second evaluation of every training process:
88 s and again 93 s of XLA compile for the default smoke preset on 2 CPU cores (``JAX_LOG_COMPILES=1``,
docs/performance.md). Committing the buffer once, where it is made, gives every evaluation the same signature.

``patch_brax_episode_metrics``: brax's training-episode metrics (``log_training_metrics``) reach the host
through a ``jax.debug.callback`` per PPO update, which hands ``EpisodeMetricsLogger.update_episode_metrics``
jax Arrays; it picks the finished episodes with a boolean mask (``metric[dones.astype(bool)]``), an eager
gather whose shape is the number of episodes that ended, so every new count lowers and compiles a new
program on the host while the device waits for the callback (tens of compilations per epoch of the ``paper``
preset, on CPU and GPU: docs/performance.md, "Compilations inside that callback"). The patch gives it NumPy
arrays, with which the same lines do the same arithmetic and compile nothing.

The patches replace what one Brax release calls (pyproject.toml pins ``brax<0.15``). ``check_brax`` fails
loudly, naming the function, when the Brax installed no longer calls what a patch replaces, instead of
letting the patch become a silent no-op; the patches call it, and so does a test.
"""

from __future__ import annotations

# brax.training.agents.ppo.train._PMAP_AXIS_NAME (private there; the compile-count test catches a change)
BRAX_PMAP_AXIS = "i"


class BraxChanged(RuntimeError):
    """The Brax installed is not the one a patch of this module was written against."""


def check_brax() -> None:
    """Raise ``BraxChanged`` unless Brax's PPO still places its training state with
    ``jax.device_put_replicated`` under the pmap axis ``BRAX_PMAP_AXIS``, its ``Evaluator`` still keeps
    the donated eval-state buffer in ``_eval_state_to_donate``, and its training epoch still calls back
    ``EpisodeMetricsLogger.update_episode_metrics``: what ``patch_jax``, ``patch_brax_evaluator`` and
    ``patch_brax_episode_metrics`` replace."""
    import inspect

    from crane_mjx.learn._brax import acting, brax_logger, ppo

    found = {
        "brax.training.agents.ppo.train calls jax.device_put_replicated": "jax.device_put_replicated("
        in inspect.getsource(ppo),
        f"brax.training.agents.ppo.train._PMAP_AXIS_NAME == {BRAX_PMAP_AXIS!r}": getattr(ppo, "_PMAP_AXIS_NAME", None)
        == BRAX_PMAP_AXIS,
        "brax.training.acting.Evaluator.__init__ sets _eval_state_to_donate": "self._eval_state_to_donate ="
        in inspect.getsource(acting.Evaluator.__init__),
        "brax.training.agents.ppo.train calls back metrics_aggregator.update_episode_metrics": (
            "metrics_aggregator.update_episode_metrics," in inspect.getsource(ppo)
        )
        and hasattr(brax_logger.EpisodeMetricsLogger, "update_episode_metrics"),
    }
    missing = [what for what, ok in found.items() if not ok]
    if missing:
        import brax

        raise BraxChanged(
            f"brax {brax.__version__} differs from what crane_mjx.learn._compat patches (written for brax 0.14.2): "
            f"no longer true: {'; '.join(missing)}"
        )


def _device_put_replicated(x, devices):
    import jax
    import jax.numpy as jnp
    import numpy as np

    devices = list(devices)
    n = len(devices)

    def stack(a):
        a = jnp.asarray(a)
        # strong-typed, as brax's _strip_weak_type gives every later epoch's state (its evaluator, fed this
        # state's parameters at step 0 and the epoch's output afterwards, would otherwise trace again)
        return jnp.broadcast_to(a.astype(a.dtype)[None], (n,) + a.shape)

    stacked = jax.tree.map(stack, x)
    mesh = jax.sharding.Mesh(np.array(devices), (BRAX_PMAP_AXIS,))
    return jax.device_put(stacked, jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec(BRAX_PMAP_AXIS)))


def patch_jax() -> None:
    """Replace ``jax.device_put_replicated`` for this process (the training CLI calls it before brax)."""
    import jax

    check_brax()
    jax.device_put_replicated = _device_put_replicated


def patch_brax_evaluator() -> None:
    """Commit brax's evaluation-state buffer to the evaluating device when the Evaluator is made."""
    import jax

    from crane_mjx.learn._brax import acting

    original = acting.Evaluator.__init__
    if getattr(original, "_crane_mjx_commits_buffer", False):
        return
    check_brax()

    def __init__(self, *args, **kwargs):
        original(self, *args, **kwargs)
        # brax evaluates on the first local device (its parameters are the pmap's first shard)
        self._eval_state_to_donate = jax.device_put(self._eval_state_to_donate, jax.local_devices()[0])

    __init__._crane_mjx_commits_buffer = True
    acting.Evaluator.__init__ = __init__


def patch_brax_episode_metrics() -> None:
    """Hand brax's ``EpisodeMetricsLogger.update_episode_metrics`` NumPy arrays instead of jax Arrays."""
    import jax

    from crane_mjx.learn._brax import brax_logger

    original = brax_logger.EpisodeMetricsLogger.update_episode_metrics
    if getattr(original, "_crane_mjx_on_numpy", False):
        return
    check_brax()

    def update_episode_metrics(self, episode_metrics, dones, train_metrics):
        # one device-to-host copy of what the callback received (it is on the host already on CPU)
        episode_metrics, dones, train_metrics = jax.device_get((episode_metrics, dones, train_metrics))
        return original(self, episode_metrics, dones, train_metrics)

    update_episode_metrics._crane_mjx_on_numpy = True
    brax_logger.EpisodeMetricsLogger.update_episode_metrics = update_episode_metrics
