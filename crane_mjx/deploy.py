"""Run an exported residual policy on a crane's controller: numpy and onnxruntime only (no JAX, MuJoCo or
Brax), one file to read and port.

    from crane_mjx.deploy import ObservationBuilder, ResidualPolicy
    policy = ResidualPolicy("deploy/full_system")          # policy.onnx + policy_io.json (crane_mjx.export)
    obs = ObservationBuilder()
    obs.reset(crane_q, crane_qd, unit_q, unit_qd, ref_rel)    # at the episode's first control step
    every control step (20 ms):
        x = obs.observation(tube_delta, prev_u_nor, prev_action)
        a = policy.action(x)                                   # clipped to [-1, 1]: what the next step's prev_action is
        u_res = policy.residual(x)                             # what the controller adds (segment B only)
        ... after the step: obs.push(crane_q, crane_qd, unit_q, unit_qd, ref_rel)

The observation (policy_io.md lists every element): crane joint positions q (7: slew, main boom, outer boom,
4 telescope extensions; rad and m) at t, t-1, t-2; their velocities; the discharge unit's 2 cardan angles and
rates at t, t-1, t-2; the active reference point minus the TCP (m, world frame) at t, t-1, t-2; the tube
margin (m); the nominal controller's previous joint velocity command (7); the policy's previous output
clipped to [-1, 1] (7; a TCP-space policy fills the first 3).
"""

from __future__ import annotations

import json
import pathlib

import numpy as np

HISTORY = 3  # samples of each history block, newest first
OBS_SIZE = 78


class DeployError(ValueError):
    """A policy folder that cannot be run (missing file, wrong sizes, a file from another policy)."""


class ObservationBuilder:
    """The 78-value observation from the controller's signals, as the training env built it."""

    def __init__(self):
        self._history = None

    def reset(self, crane_q, crane_qd, unit_q, unit_qd, ref_rel) -> None:
        """Start of an episode: every history slot holds the first sample."""
        sample = self._sample(crane_q, crane_qd, unit_q, unit_qd, ref_rel)
        self._history = [sample] * HISTORY

    def push(self, crane_q, crane_qd, unit_q, unit_qd, ref_rel) -> None:
        """A new control step's sample becomes t; the oldest is dropped."""
        if self._history is None:
            raise DeployError("ObservationBuilder.push before reset: call reset at the episode's first control step")
        self._history = [self._sample(crane_q, crane_qd, unit_q, unit_qd, ref_rel), *self._history[:-1]]

    def observation(self, tube_delta, prev_u_nor, prev_action) -> np.ndarray:
        """(78,) float32: the history blocks (each newest first), then the tube margin, the previous nominal
        command (7) and the previous clipped policy output (padded to 7 with zeros)."""
        if self._history is None:
            raise DeployError("ObservationBuilder.observation before reset")
        blocks = [np.concatenate([h[i] for h in self._history]) for i in range(5)]
        prev_action = np.asarray(prev_action, np.float32).ravel()
        padded = np.zeros(7, np.float32)
        padded[: prev_action.size] = prev_action
        obs = np.concatenate([*blocks, [tube_delta], np.asarray(prev_u_nor, np.float32).ravel(), padded])
        return obs.astype(np.float32)

    @staticmethod
    def _sample(crane_q, crane_qd, unit_q, unit_qd, ref_rel):
        parts = (crane_q, crane_qd, unit_q, unit_qd, ref_rel)
        sizes = (7, 7, 2, 2, 3)
        out = []
        for name, x, n in zip(("crane_q", "crane_qd", "unit_q", "unit_qd", "ref_rel"), parts, sizes):
            x = np.asarray(x, np.float32).ravel()
            if x.size != n:
                raise DeployError(f"{name} has {x.size} values, the observation needs {n}")
            out.append(x)
        return out


class ResidualPolicy:
    """An exported policy folder: ``policy.onnx`` and its ``policy_io.json``."""

    def __init__(self, folder: str | pathlib.Path, threads: int = 1):
        import onnxruntime as ort

        folder = pathlib.Path(folder)
        onnx_path, io_path = folder / "policy.onnx", folder / "policy_io.json"
        for p in (onnx_path, io_path):
            if not p.is_file():
                raise DeployError(f"{folder} has no {p.name} (python -m crane_mjx.export --format onnx writes one)")
        try:
            self.io = json.loads(io_path.read_text())
        except (OSError, ValueError) as err:
            raise DeployError(f"{io_path} is not a policy interface file: {err}") from err
        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        try:
            self.session = ort.InferenceSession(str(onnx_path), options, providers=["CPUExecutionProvider"])
        except Exception as err:  # onnxruntime raises its own exception types for an unreadable model
            raise DeployError(f"{onnx_path} is not a loadable ONNX model: {err}") from err
        inp, out = self.session.get_inputs()[0], self.session.get_outputs()[0]
        meta = self.session.get_modelmeta().custom_metadata_map
        if inp.shape[-1] != OBS_SIZE or self.io.get("observation_size") != OBS_SIZE:
            raise DeployError(f"{onnx_path} takes {inp.shape[-1]} inputs, the observation has {OBS_SIZE}")
        fingerprint = self.io.get("onnx", {}).get("params_sha256")
        if out.shape[-1] != self.io.get("action_size") or meta.get("crane_mjx.params_sha256") != fingerprint:
            raise DeployError(f"{onnx_path} and {io_path} come from different policies")
        self._input, self.action_size = inp.name, int(out.shape[-1])
        self.scale = np.asarray([a["scale"] for a in self.io["action"]], np.float32)

    def residual(self, obs) -> np.ndarray:
        """What the controller adds to its nominal command, (action_size,) or (B, action_size): joint velocities
        (rad/s, m/s) or, for a TCP-space policy, the TCP velocity (m/s, world frame) for its IK."""
        x = np.asarray(obs, np.float32)
        single = x.ndim == 1
        if x.shape[-1] != OBS_SIZE:
            raise DeployError(f"observation of {x.shape[-1]} values, the policy needs {OBS_SIZE}")
        y = self.session.run(None, {self._input: x[None] if single else x})[0]
        return y[0] if single else y

    def action(self, obs) -> np.ndarray:
        """The clipped action in [-1, 1] (the residual divided by its scale): the next observation's
        ``prev_action``."""
        on = self.scale > 0
        return np.where(on, self.residual(obs) / np.where(on, self.scale, 1.0), 0.0).astype(np.float32)
