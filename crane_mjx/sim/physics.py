"""The physics engine behind one interface: MJX (MuJoCo XLA, inside the jitted step) or native MuJoCo C.

The env never calls an engine directly. Per control step it asks the back-end for the episode's model
(``episode_model``: the nominal model with that episode's randomised container and passive joints), then
steps it ``physics_substeps`` times with the torques its joint PIDs computed from the current state
(``step``); at reset it places the start configuration (``start``), which also returns the generalised
bias force the joint integrators start from. Everything else -- controller, IK, residual, observation,
reward, terminations, metrics -- is the env's own jitted code and identical for both back-ends.

``mjx``    ``mujoco.mjx`` inside the jitted program: the default, the only one on a GPU, differentiable.
``native`` MuJoCo's C engine on the host, reached through ``jax.pure_callback`` from inside the jitted
           step: one host call per physics substep for the whole batch (the callback is vmapped with
           ``broadcast_all``), all envs stepped by ``mujoco.rollout`` on a thread pool, one ``MjModel`` per
           env carrying its episode's parameters. On CPU it steps this crane ~5-12x faster than MJX.

Where the two engines differ by design (docs/task.md, "Physics back-ends"): MJX's collision functions and
its fixed-iteration solver are its own implementations of MuJoCo's, so contact forces differ in float
detail; the native state is float64 inside a substep and rounded to float32 between substeps (the JAX
state's precision); a divergent native step, which MuJoCo C answers by resetting the data and warning,
comes back as NaN so that the env's ``unstable`` termination sees it as it sees MJX's NaN.
"""

from __future__ import annotations

import copy
import threading

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct
from mujoco import rollout as mj_rollout

from crane_mjx.sim import randomize
from crane_mjx.sim._mjx import mjx
from crane_mjx.sim.config import BACKENDS, native_threads
from crane_mjx.sim.model import CraneModel

# mjx.Data's share of MuJoCo's integration state (mjSTATE_INTEGRATION; no mocap bodies or plugins here)
INTEGRATION_STATE = ("time", "qpos", "qvel", "act", "qacc_warmstart")


class MjxPhysics:
    """MJX: the episode model is an ``mjx.Model`` with the randomised leaves, the data an ``mjx.Data``."""

    name = "mjx"

    def __init__(self, model: CraneModel):
        self.model = model

    def episode_model(self, params: randomize.EpisodeParams):
        return randomize.apply_to_model(self.model.mjx_model, self.model, params)

    def start(self, model_ep, qpos):
        data = mjx.forward(model_ep, mjx.make_data(model_ep).replace(qpos=qpos))
        return data, data.qfrc_bias

    def step(self, model_ep, data, ctrl):
        return mjx.step(model_ep, data.replace(ctrl=ctrl))

    def keep_state(self, keep, old, new):
        """``new`` with MuJoCo's integration state (time, qpos, qvel, act, warm start) of ``old`` where
        ``keep``.  Only the state: every other field of ``mjx.Data`` (kinematics, contacts, constraint rows)
        is recomputed from it by the next step, and selecting all of them cost more than the env's whole
        controller (``scripts/env_step_parts.py``)."""
        return new.replace(**{k: jnp.where(keep, getattr(old, k), getattr(new, k)) for k in INTEGRATION_STATE})


@struct.dataclass
class NativeData:
    """The part of MuJoCo's state the env carries between native steps (float32, like ``mjx.Data``).

    ``qacc_warmstart`` is the constraint solver's warm start, as in ``mjx.Data``; with the model's Euler
    integrator (``eulerdamp`` off) the accelerations of a step are (qvel' - qvel) / dt, which is what MuJoCo
    itself copies into the warm start of the next step."""

    qpos: jax.Array
    qvel: jax.Array
    qacc_warmstart: jax.Array


class NativePhysics:
    """MuJoCo C through ``jax.pure_callback``; the episode model is the flat vector of randomised values."""

    name = "native"

    def __init__(self, model: CraneModel, nthread: int | None = None):
        self.model = model
        self.host = NativeHost(model, nthread)

    def episode_model(self, params: randomize.EpisodeParams):
        return randomize.model_values(self.model, params).flat()

    def start(self, model_ep, qpos):
        m = self.model
        spec = (jax.ShapeDtypeStruct((m.nv,), jnp.float32),)
        (bias,) = jax.pure_callback(
            self.host.start, spec, model_ep, qpos.astype(jnp.float32), vmap_method="broadcast_all"
        )
        data = NativeData(
            qpos=qpos.astype(jnp.float32),
            qvel=jnp.zeros(m.nv, jnp.float32),
            qacc_warmstart=jnp.zeros(m.nv, jnp.float32),
        )
        return data, bias

    def step(self, model_ep, data: NativeData, ctrl):
        spec = (
            jax.ShapeDtypeStruct(data.qpos.shape, jnp.float32),
            jax.ShapeDtypeStruct(data.qvel.shape, jnp.float32),
            jax.ShapeDtypeStruct(data.qacc_warmstart.shape, jnp.float32),
        )
        qpos, qvel, warm = jax.pure_callback(
            self.host.step,
            spec,
            model_ep,
            data.qpos,
            data.qvel,
            data.qacc_warmstart,
            ctrl.astype(jnp.float32),
            vmap_method="broadcast_all",
        )
        return NativeData(qpos=qpos, qvel=qvel, qacc_warmstart=warm)

    def keep_state(self, keep, old: NativeData, new: NativeData) -> NativeData:
        """``new`` with ``old``'s values where ``keep`` (the carried data is the state and nothing else)."""
        return jax.tree.map(lambda o, n: jnp.where(keep, o, n), old, new)


class NativeHost:
    """The host side of the native back-end: per batch size a pool of ``MjModel`` copies (one per env) and
    ``MjData`` (one per thread), a ``mujoco.rollout.Rollout`` thread pool. Stateless between calls as far as
    results go: every call sets the full state it is given, so the pure-functional env (auto-reset, masking,
    ``jnp.where`` over states) stays correct; the pools only cache the models' randomised values."""

    def __init__(self, model: CraneModel, nthread: int | None = None):
        self.model = model
        self.nthread = nthread or native_threads()
        self._pools: dict[int, _ModelPool] = {}
        # XLA gives no ordering between callbacks: one call at a time uses the pools and the rollout pool
        self._lock = threading.RLock()
        self._rollout = None
        self.dt = float(model.mj_model.opt.timestep)

    def _pool(self, batch: int) -> _ModelPool:
        with self._lock:
            if batch not in self._pools:
                self._pools[batch] = _ModelPool(self.model, batch, self.nthread)
            if self._rollout is None:
                self._rollout = mj_rollout.Rollout(nthread=self.nthread if self.nthread > 1 else 0)
            return self._pools[batch]

    def start(self, values, qpos):
        """Generalised bias force (gravity, as qvel = 0) at ``qpos`` under each env's model."""
        with self._lock:
            return self._start(values, qpos)

    def step(self, values, qpos, qvel, warmstart, ctrl):
        """One physics step of every env from (qpos, qvel, warm start) with ``ctrl``."""
        with self._lock:
            return self._step(values, qpos, qvel, warmstart, ctrl)

    def _start(self, values, qpos):
        lead = qpos.shape[:-1]
        m = self.model
        values = np.asarray(values, np.float64).reshape(-1, values.shape[-1])
        qpos = np.asarray(qpos, np.float64).reshape(-1, m.nq)
        pool = self._pool(len(qpos))
        pool.set_values(values)
        bias = np.empty((len(qpos), m.nv))
        d = pool.data[0]
        for i, mj in enumerate(pool.models):
            d.qpos[:] = qpos[i]
            d.qvel[:] = 0.0
            mujoco.mj_forward(mj, d)
            bias[i] = d.qfrc_bias
        return (bias.astype(np.float32).reshape(*lead, m.nv),)

    def _step(self, values, qpos, qvel, warmstart, ctrl):
        m = self.model
        lead = qpos.shape[:-1]
        values = np.asarray(values, np.float64).reshape(-1, values.shape[-1])
        batch = values.shape[0]
        pool = self._pool(batch)
        pool.set_values(values)
        state = pool.state
        state[:, 1 : 1 + m.nq] = np.asarray(qpos, np.float64).reshape(batch, m.nq)
        state[:, 1 + m.nq : 1 + m.nq + m.nv] = qvel0 = np.asarray(qvel, np.float64).reshape(batch, m.nv)
        control = np.asarray(ctrl, np.float64).reshape(batch, 1, m.nu)
        warm = np.asarray(warmstart, np.float64).reshape(batch, m.nv)
        out, _ = self._rollout.rollout(
            pool.models,
            pool.data,
            state,
            control,
            nstep=1,
            initial_warmstart=warm,
            state=pool.out_state,
            sensordata=pool.out_sensor,
            skip_checks=True,
        )
        new = out[:, 0]
        qpos_new = new[:, 1 : 1 + m.nq]
        qvel_new = new[:, 1 + m.nq : 1 + m.nq + m.nv]
        warm_new = (qvel_new - qvel0) / self.dt
        # MuJoCo C resets a diverging simulation (time back to 0) instead of returning NaN: make it NaN
        reset = np.abs(new[:, 0] - (state[:, 0] + self.dt)) > 0.5 * self.dt
        if reset.any():
            qpos_new = np.where(reset[:, None], np.nan, qpos_new)
            qvel_new = np.where(reset[:, None], np.nan, qvel_new)
        f32 = lambda x, n: np.ascontiguousarray(x, np.float32).reshape(*lead, n)  # noqa: E731
        return f32(qpos_new, m.nq), f32(qvel_new, m.nv), f32(warm_new, m.nv)


class _ModelPool:
    """``batch`` copies of the model, the values of ``randomize.ModelValues`` last written into each, and
    preallocated state/control buffers for ``rollout``."""

    def __init__(self, model: CraneModel, batch: int, nthread: int):
        mj = model.mj_model
        self.fields = randomize.model_value_fields(model)
        self.models = [copy.copy(mj) for _ in range(batch)]  # MjModel's copy is a deep copy (mj_copyModel)
        self.data = [mujoco.MjData(mj) for _ in range(max(nthread, 1))]
        self.values = None
        # the full-physics state vector starts with time (1), qpos (nq), qvel (nv): the slices NativeHost uses
        assert mujoco.mj_stateSize(mj, mujoco.mjtState.mjSTATE_TIME) == 1
        nstate = mujoco.mj_stateSize(mj, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        template = np.empty(nstate)
        mujoco.mj_getState(mj, mujoco.MjData(mj), template, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        self.state = np.tile(template, (batch, 1))
        self.state[:, 0] = 1.0  # time: 1 s, so that MuJoCo's reset to time 0 on divergence is seen
        self.out_state = np.empty((batch, 1, nstate))
        self.out_sensor = np.empty((batch, 1, mj.nsensordata))

    def set_values(self, values: np.ndarray) -> None:
        """Write each env's randomised values into its model where they changed (i.e. after a reset)."""
        if self.values is None:
            changed = np.arange(len(values))
        else:
            changed = np.flatnonzero(np.any(values != self.values, axis=1))
        for i in changed:
            mj = self.models[i]
            for name, index, lo, hi in self.fields:
                getattr(mj, name)[index] = values[i, lo:hi].reshape(getattr(mj, name)[index].shape)
        self.values = values.copy()


def make(name: str, model: CraneModel):
    """The back-end called ``name`` ('mjx' or 'native') for ``model``."""
    if name == "mjx":
        return MjxPhysics(model)
    if name == "native":
        return NativePhysics(model)
    raise ValueError(f"backend must be one of {BACKENDS}, got {name!r}")
