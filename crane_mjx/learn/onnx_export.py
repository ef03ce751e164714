"""A trained residual policy as one ONNX file that a crane's controller runs without JAX (``crane_mjx.deploy``).

    python -m crane_mjx.export --format onnx experiments/policies/tracking_antiswing_rrl --out deploy/full_system

writes ``policy.onnx`` and ``policy_io.json`` / ``policy_io.md`` (``crane_mjx.learn.policy_io``).  The file
computes, from the raw 78-value observation (batch ``B`` x 78, float32), what the controller adds to its
nominal command: the deterministic policy (its observation normalisation, clip where trained with one, MLP),
the output clipped to the action box [-1, 1] and scaled, i.e. joint velocities ``scale * a`` (rad/s, m/s) for a
joint-space residual, the TCP velocity ``tcp_scale * a`` (m/s, world frame) for a TCP-space one (which the
controller maps to joints with its IK, as ``policy_io.md`` says).  Where the residual acts (segment B) is the
controller's decision, not the file's.

The converter is jax2onnx (the ``[onnx]`` extra, pinned in constraints-cpu.txt): it traces the same jitted
function that ``crane_mjx.learn.policy.load`` returns, so the file holds what the JAX policy computes.
jax2onnx 0.12.0 installs beside this project's pins (its releases 0.14.0, 0.16.0 and 0.17.1 require
orbax-checkpoint < 0.11.37); the jax2tf/tf2onnx route needs TensorFlow, several hundred MB for a 4-layer MLP.
"""

from __future__ import annotations

import pathlib
import warnings

from crane_mjx.errors import ConfigError, UserError
from crane_mjx.sim.config import action_size

OPSET = 17
ONNX_FILE = "policy.onnx"
INPUT_NAME = "observation"
OUTPUT_NAME = "residual"


def residual_function(pi):
    """obs (B, 78) -> what the controller adds (B, 7) joint velocities or (B, 3) TCP velocity, from a loaded
    ``policy.Policy``."""
    import jax.numpy as jnp

    r = pi.env_config.residual
    if r.mode != "add":
        raise ConfigError(f"residual.mode {r.mode!r}: only 'add' policies export (blend mixes in the nominal command)")
    scale = jnp.asarray(r.tcp_scale if r.space == "tcp" else r.scale, jnp.float32)

    def residual(obs):
        return scale * jnp.clip(pi.fn(obs), -1.0, 1.0)

    return residual


def export_onnx(policy_path: str | pathlib.Path, dest: str | pathlib.Path, which: str = "best") -> pathlib.Path:
    """``dest/policy.onnx`` + ``dest/policy_io.json`` / ``.md`` for the policy at ``policy_path``; returns the
    ONNX path."""
    from crane_mjx import files
    from crane_mjx.learn import policy, policy_io
    from crane_mjx.provenance import git_commit

    try:
        import onnx

        with warnings.catch_warnings():  # jax2onnx's plugins build float64 examples at import: 46 lines of noise
            warnings.simplefilter("ignore", UserWarning)
            from jax2onnx import to_onnx
    except ImportError as err:
        raise UserError("the ONNX export needs its extra: pip install -e '.[onnx]'") from err
    pi = policy.load(policy_path, which)
    with warnings.catch_warnings():  # its plugins are loaded while converting: the same float64 notices
        warnings.simplefilter("ignore", UserWarning)
        model = to_onnx(residual_function(pi), [("B", 78)], model_name="crane_mjx_residual", opset=OPSET)
    graph = model.graph
    # names an engineer's code can refer to (jax2onnx numbers them in_0 / out_N)
    old_in, old_out = graph.input[0].name, graph.output[0].name
    for node in graph.node:
        node.input[:] = [INPUT_NAME if x == old_in else x for x in node.input]
        node.output[:] = [OUTPUT_NAME if x == old_out else x for x in node.output]
    graph.input[0].name, graph.output[0].name = INPUT_NAME, OUTPUT_NAME
    commit = git_commit()
    fingerprint = params_fingerprint(pi.params)
    onnx.helper.set_model_props(
        model,
        {
            "crane_mjx.policy": str(pi.path),
            "crane_mjx.step": str(pi.step),
            "crane_mjx.params_sha256": fingerprint,
            "crane_mjx.residual_space": pi.env_config.residual.space,
            "crane_mjx.commit": commit,
        },
    )
    onnx.checker.check_model(model)
    dest = pathlib.Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    files.write_bytes(dest / ONNX_FILE, model.SerializeToString())
    onnx_io = _onnx_io(pi) | {"params_sha256": fingerprint}
    policy_io.write(dest, policy_io.describe(pi.train_config, step=pi.step, commit=commit) | {"onnx": onnx_io})
    return dest / ONNX_FILE


def params_fingerprint(params) -> str:
    """SHA-256 of the policy's normaliser and policy parameters (the parts the file computes with): the ONNX
    file's metadata and its policy_io.json carry it, so the runtime refuses an interface of another policy."""
    import hashlib

    import jax
    import numpy as np

    digest = hashlib.sha256()
    for leaf in jax.tree.leaves((params[0], params[1])):
        digest.update(np.ascontiguousarray(np.asarray(leaf, np.float32)).tobytes())
    return digest.hexdigest()


def _onnx_io(pi) -> dict:
    r = pi.env_config.residual
    size = action_size(r)
    return {
        "file": ONNX_FILE,
        "opset": OPSET,
        "input": {"name": INPUT_NAME, "shape": ["B", 78], "dtype": "float32"},
        "output": {
            "name": OUTPUT_NAME,
            "shape": ["B", size],
            "dtype": "float32",
            "meaning": "TCP velocity (m/s, world frame)" if r.space == "tcp" else "joint velocities (rad/s, m/s)",
        },
    }
