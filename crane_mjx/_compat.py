"""Shims between brax 0.14.2 and the JAX releases we run (jax 0.9 here, 0.11 on the GPU machine).

``jax.device_put_replicated``, which brax's PPO calls once to place the initial training state on the
devices, is deprecated in jax 0.9 and removed in 0.11. Its jax-0.9 result also carries a different
sharding than what the training ``pmap`` returns (new pmap = jit of a shard_map over a mesh named after
the pmap axis), so the *second* training epoch missed the jit cache and compiled the whole epoch again:
measured 56 s on 2 CPU cores for the smoke preset, and never persisted, as the epoch holds host
callbacks (brax's training-episode metrics). brax PR google/brax#674 (open) makes the same diagnosis.

``patch_jax`` installs a drop-in replacement -- stack ``len(devices)`` copies along a new leading axis,
sharded over a mesh whose one axis has brax's pmap axis name -- so the state the first epoch receives
already looks like what every later epoch receives. ``train.py`` checks the effect: every evaluation
row of train_summary.json counts the compilations since the previous one (0 from the second epoch on,
``tests/test_train.py``).
"""

from __future__ import annotations

# brax.training.agents.ppo.train._PMAP_AXIS_NAME (private there; the compile-count test catches a change)
BRAX_PMAP_AXIS = "i"


def _device_put_replicated(x, devices):
    import jax  # noqa: PLC0415
    import jax.numpy as jnp  # noqa: PLC0415
    import numpy as np  # noqa: PLC0415

    devices = list(devices)
    n = len(devices)
    stacked = jax.tree.map(lambda a: jnp.broadcast_to(jnp.asarray(a)[None], (n,) + jnp.shape(a)), x)
    mesh = jax.sharding.Mesh(np.array(devices), (BRAX_PMAP_AXIS,))
    return jax.device_put(stacked, jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec(BRAX_PMAP_AXIS)))


def patch_jax() -> None:
    """Replace ``jax.device_put_replicated`` for this process (the training CLI calls it before brax)."""
    import jax  # noqa: PLC0415

    jax.device_put_replicated = _device_put_replicated
