"""Shims for newer JAX releases than the pinned CPU stack (the GPU machine runs jax 0.11).

brax 0.14.2 (the newest release) calls ``jax.device_put_replicated``, which jax 0.11 removed
("deprecated; use jax.device_put instead"). ``patch_jax`` installs the drop-in replacement from JAX's
pmap migration guide -- stack ``len(devices)`` copies along a new leading axis, sharded over the
devices -- only where JAX lacks it.
"""

from __future__ import annotations


def _device_put_replicated(x, devices):
    import jax  # noqa: PLC0415
    import jax.numpy as jnp  # noqa: PLC0415
    import numpy as np  # noqa: PLC0415

    devices = list(devices)
    n = len(devices)
    stacked = jax.tree.map(lambda a: jnp.broadcast_to(jnp.asarray(a)[None], (n,) + jnp.shape(a)), x)
    mesh = jax.sharding.Mesh(np.array(devices), ("replica",))
    return jax.device_put(stacked, jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("replica")))


def patch_jax() -> None:
    import jax  # noqa: PLC0415

    try:
        jax.device_put_replicated  # noqa: B018
    except AttributeError:
        jax.device_put_replicated = _device_put_replicated
