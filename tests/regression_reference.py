"""Generate / check the physics regression reference: ``python tests/regression_reference.py --write``.

Two fixed episodes (seed 7; container left and right), default config, zero residual, 300 control
steps: TCP, hook and container positions and the swing angle every 50 steps.  A silent change of the
model, the controller or the physics (a MuJoCo/MJX upgrade that changes contacts, say) moves these
numbers; the test fails and whoever made the change regenerates the file deliberately, saying why.
"""

from __future__ import annotations

import json
import pathlib
import sys

import crane_mjx  # noqa: F401

REFERENCE = pathlib.Path(__file__).resolve().parent / "data" / "regression_nominal.json"
STEPS, EVERY, SEED = 300, 50, 7
BATCH = 8  # the test suite's shared compiled batch (conftest.BATCH): the two episodes fill it, repeated


def compute(env=None, batched=None) -> dict:
    import jax
    import jax.numpy as jnp
    import numpy as np

    from crane_mjx.sim.env import CraneLiftEnv

    env = env or CraneLiftEnv()
    reset, step = batched or (jax.jit(jax.vmap(env.reset_side)), jax.jit(jax.vmap(env.step)))
    # the reference's two episodes (left, right) in slots 0 and 1; the other slots repeat them, so the test
    # runs the compiled programs every other test of the default env uses (one vmapped env does not see another)
    keys = jnp.tile(jax.random.split(jax.random.PRNGKey(SEED), 2), (BATCH // 2, 1))
    state = reset(keys, jnp.tile(jnp.array([1.0, -1.0]), BATCH // 2))
    rows = []
    for t in range(1, STEPS + 1):
        state = step(state, jnp.zeros((BATCH, 7)))
        if t % EVERY == 0:
            c = env.model.container_qpos
            rows.append(
                {
                    "step": t,
                    "tcp": np.asarray(state.task.kin.tcp[:2]).tolist(),
                    "hook": np.asarray(state.task.kin.hook[:2]).tolist(),
                    "container": np.asarray(state.data.qpos[:2, c : c + 3]).tolist(),
                    "swing": np.asarray(state.task.kin.swing[:2]).tolist(),
                    "reached": np.asarray(state.task.reached[:2]).tolist(),
                }
            )
    return {"seed": SEED, "steps": STEPS, "rows": rows}


if __name__ == "__main__":
    if "--write" in sys.argv:
        import jax
        import mujoco

        data = compute()
        data["generated_with"] = {"jax": jax.__version__, "mujoco": mujoco.__version__}
        REFERENCE.write_text(json.dumps(data, indent=1))
        print(f"wrote {REFERENCE}")
    else:
        print(json.dumps(compute(), indent=1))
