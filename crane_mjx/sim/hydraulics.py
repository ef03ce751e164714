"""Valve-controlled hydraulic actuation of the crane joints (``actuator.model = "hydraulic"``).

The paper drives its crane with ideal joint controllers (section 5 names hydraulics as future work): the joint
velocity the controller asks for is what the joint PID follows. A loader crane's functions are cylinders and a
slewing motor fed by one pump through a proportional directional valve per function; between the command and
the joint's motion lie, per function and in this order:

1. **valve command**: the commanded joint velocity u as a spool opening s_cmd = u / v_max in [-1, 1] (v_max the
   function's speed at full opening, ``pid.velocity_limit``);
2. **transport delay**: s_cmd reaches the spool ``delay_steps`` control steps later (electronics, pilot stage,
   hoses);
3. **spool dynamics**: the spool follows with a first-order lag of time constant ``spool_time_constant``
   (discretised exactly: s += (1 - exp(-dt / T)) (s_delayed - s));
4. **deadband**: the spool's overlap passes no flow below ``deadband`` of its stroke; above it the metered
   opening rises linearly to 1 at full stroke;
5. **load-dependent velocity drop**: the flow over a metering edge grows with the square root of its pressure
   drop, which the load takes from the supply pressure: moving against the load the speed falls by
   sqrt(1 - tau_load / tau_max) (tau_max: the joint's torque limit, where the relief valve opens); moving with
   the load, load-holding valves keep it at the metered speed (``load_dependent_speed = False`` turns it off);
6. **flow sharing**: all functions draw from one pump; when the functions' flows at their openings (each
   function's ``full_flow`` at full speed) exceed ``pump_flow``, every function is slowed by the same factor
   (a flow-sharing, load-sensing valve block).

The result is the joint velocity the joint PID then follows (it stands for the cylinders' oil and structural
stiffness, as in the ideal case). The load is what the PID's integrator holds (``ki * integral``): the static
torque of the crane's weight and payload, available under either physics back-end. Per episode, the spool time
constant, the deadband and the pump flow are drawn from ``*_range`` (uniform), like the joint gains.

With ``actuator.model = "pid"`` (the default) nothing here is traced.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from crane_mjx.sim.config import ActuatorConfig


@struct.dataclass
class HydraulicState:
    spool: jax.Array  # (7,) spool positions, fractions of the stroke in [-1, 1]
    commands: jax.Array  # (delay_steps + 1, 7) spool commands, newest first; the last is the one arriving now
    spool_time_constant: jax.Array  # (7,) s, this episode's
    deadband: jax.Array  # (7,) fraction of the stroke, this episode's
    pump_flow: jax.Array  # () L/min, this episode's


def init(key, cfg: ActuatorConfig, randomize: bool = True) -> HydraulicState:
    """Valves at rest (spools centred, no command in flight), with this episode's valve and pump parameters."""
    k_tau, k_db, k_pump = jax.random.split(key, 3)
    if randomize:
        tau = cfg.spool_time_constant * jax.random.uniform(
            k_tau, (7,), minval=cfg.spool_time_constant_range[0], maxval=cfg.spool_time_constant_range[1]
        )
        db = jax.random.uniform(k_db, (7,), minval=cfg.deadband_range[0], maxval=cfg.deadband_range[1])
        pump = jax.random.uniform(k_pump, minval=cfg.pump_flow_range[0], maxval=cfg.pump_flow_range[1])
    else:
        tau, db, pump = jnp.full(7, cfg.spool_time_constant), jnp.full(7, cfg.deadband), jnp.asarray(cfg.pump_flow)
    return HydraulicState(
        spool=jnp.zeros(7),
        commands=jnp.zeros((cfg.delay_steps + 1, 7)),
        spool_time_constant=jnp.asarray(tau, jnp.float32),
        deadband=jnp.asarray(db, jnp.float32),
        pump_flow=jnp.asarray(pump, jnp.float32),
    )


def metered_opening(spool, deadband):
    """Flow-passing opening of a spool with overlap ``deadband``: 0 inside it, linear to +-1 at full stroke."""
    return jnp.sign(spool) * jnp.maximum(jnp.abs(spool) - deadband, 0.0) / (1.0 - deadband)


def load_factor(opening, load_torque, torque_max):
    """sqrt(1 - tau_load / tau_max) against the load, 1 with it (load-holding valves)."""
    against = jnp.maximum(jnp.sign(opening) * load_torque / torque_max, 0.0)
    return jnp.sqrt(jnp.clip(1.0 - against, 0.0, 1.0))


def flow_share(opening_speed, full_flow, pump_flow):
    """Common factor <= 1 that keeps the functions' total flow within the pump's (``opening_speed``: fractions of
    full speed)."""
    demand = jnp.sum(jnp.abs(opening_speed) * full_flow)
    return jnp.minimum(1.0, pump_flow / jnp.maximum(demand, 1e-9))


def step(state: HydraulicState, u, v_max, load_torque, torque_max, cfg: ActuatorConfig, dt: float):
    """(new state, joint velocities) for the commanded joint velocities ``u`` over one control step of ``dt``."""
    command = jnp.clip(u / v_max, -1.0, 1.0)
    commands = jnp.concatenate([command[None], state.commands[:-1]], axis=0)
    arriving = commands[-1]
    spool = state.spool + (1.0 - jnp.exp(-dt / state.spool_time_constant)) * (arriving - state.spool)
    opening = metered_opening(spool, state.deadband)
    speed = opening  # fractions of full speed
    if cfg.load_dependent_speed:
        speed = speed * load_factor(opening, load_torque, torque_max)
    speed = speed * flow_share(speed, jnp.asarray(cfg.full_flow), state.pump_flow)
    return state.replace(spool=spool, commands=commands), speed * v_max
