"""The hydraulic actuator model (crane_mjx.sim.hydraulics): the step response of one function shows the
configured transport delay, spool lag and deadband; the shared pump flow and the load slow the functions as
documented; in the env the valves step without NaN and their episode parameters stay in their ranges. The
ideal actuators ("pid", the default) are the paper's env: tests/test_regression.py checks them."""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import crane_mjx  # noqa: F401
from crane_mjx.sim import hydraulics
from crane_mjx.sim.config import ActuatorConfig
from crane_mjx.study import beyond_paper

DT = 0.02
V_MAX = jnp.array([0.30, 0.20, 0.25, 0.30, 0.30, 0.30, 0.30])
TORQUE_MAX = jnp.full(7, 1.0e5)
CFG = ActuatorConfig(model="hydraulic")


def response(u, steps, cfg=CFG, load=None):
    """Joint velocities (steps, 7) and spool positions for a constant command from valves at rest."""
    state = hydraulics.init(jax.random.PRNGKey(0), cfg, randomize=False)
    load = jnp.zeros(7) if load is None else load
    speeds, spools = [], []
    for _ in range(steps):
        state, v = hydraulics.step(state, jnp.asarray(u, jnp.float32), V_MAX, load, TORQUE_MAX, cfg, DT)
        speeds.append(np.asarray(v))
        spools.append(np.asarray(state.spool))
    return np.stack(speeds), np.stack(spools)


def single(joint, fraction):
    return jnp.zeros(7).at[joint].set(fraction * V_MAX[joint])


def test_step_response_shows_delay_lag_and_deadband():
    v, spool = response(single(1, 1.0), 40)
    d = CFG.delay_steps
    assert np.all(v[:d] == 0) and np.all(spool[:d] == 0)  # nothing moves before the command arrives
    n = np.arange(1, 40 - d + 1)
    expected_spool = 1.0 - np.exp(-n * DT / CFG.spool_time_constant)  # first-order lag from the arrival on
    np.testing.assert_allclose(spool[d:, 1], expected_spool, rtol=1e-5)
    opening = np.maximum(expected_spool - CFG.deadband, 0) / (1 - CFG.deadband)
    np.testing.assert_allclose(v[d:, 1], opening * float(V_MAX[1]), rtol=1e-5)
    # 63 % of the spool's travel one time constant after the arrival
    k = d + round(CFG.spool_time_constant / DT)
    assert spool[k - 1, 1] == pytest.approx(1 - math.exp(-1), rel=1e-4)
    assert np.all(v[:, [0, 2, 3, 4, 5, 6]] == 0)  # the other functions stay still


def test_deadband_passes_no_flow_below_its_overlap():
    v, spool = response(single(0, 0.8 * CFG.deadband), 60)
    assert spool[-1, 0] == pytest.approx(0.8 * CFG.deadband, rel=1e-3) and np.all(v == 0)
    v, _ = response(single(0, 0.5), 80)
    assert v[-1, 0] == pytest.approx((0.5 - CFG.deadband) / (1 - CFG.deadband) * float(V_MAX[0]), rel=1e-4)


def test_pump_flow_is_shared_by_all_moving_functions():
    full = np.asarray(CFG.full_flow)
    v, _ = response(V_MAX, 80)  # every function at full command: 250 L/min asked of a 90 L/min pump
    share = CFG.pump_flow / full.sum()
    np.testing.assert_allclose(v[-1], share * np.asarray(V_MAX), rtol=1e-4)
    # one function alone (60 L/min) is within the pump's flow: full speed
    v, _ = response(single(1, 1.0), 80)
    assert v[-1, 1] == pytest.approx(float(V_MAX[1]), rel=1e-4)
    # the total flow never exceeds the pump's
    demand = np.sum(np.abs(v / np.asarray(V_MAX)) * full, axis=1)
    assert np.all(demand <= CFG.pump_flow * (1 + 1e-5))


def test_load_slows_a_function_that_lifts_it_not_one_that_lowers_it():
    load = jnp.zeros(7).at[1].set(0.5 * TORQUE_MAX[1])  # half the relief torque held by the main boom
    up, _ = response(single(1, 1.0), 80, load=load)
    down, _ = response(single(1, -1.0), 80, load=load)
    assert up[-1, 1] == pytest.approx(math.sqrt(0.5) * float(V_MAX[1]), rel=1e-4)
    assert down[-1, 1] == pytest.approx(-float(V_MAX[1]), rel=1e-4)


def test_zero_delay_and_the_episode_ranges():
    quick = dataclasses.replace(CFG, delay_steps=0)
    v, _ = response(single(2, 1.0), 1, cfg=quick)
    assert v[0, 2] > 0  # the command acts in the same step
    states = jax.vmap(lambda k: hydraulics.init(k, CFG))(jax.random.split(jax.random.PRNGKey(1), 500))
    tau = np.asarray(states.spool_time_constant) / CFG.spool_time_constant
    assert tau.min() >= CFG.spool_time_constant_range[0] and tau.max() <= CFG.spool_time_constant_range[1]
    assert np.ptp(tau) > 0.5 * np.ptp(CFG.spool_time_constant_range)
    db, pump = np.asarray(states.deadband), np.asarray(states.pump_flow)
    assert CFG.deadband_range[0] <= db.min() and db.max() <= CFG.deadband_range[1]
    assert CFG.pump_flow_range[0] <= pump.min() and pump.max() <= CFG.pump_flow_range[1]


@pytest.mark.slow(seconds=25)
def test_env_with_hydraulics_steps_and_starts_like_the_ideal_one():
    from crane_mjx.fields import replace
    from crane_mjx.sim.config import PRESETS, validate
    from crane_mjx.sim.env import CraneLiftEnv

    base = validate(replace(PRESETS["tracking_antiswing"](), backend="native", **{"termination.episode_steps": 40}))
    hyd = CraneLiftEnv(replace(base, **{"actuator.model": "hydraulic"}))
    ideal = CraneLiftEnv(base)
    keys = jax.random.split(jax.random.PRNGKey(4), 4)
    s_h, s_i = jax.jit(jax.vmap(hyd.reset))(keys), jax.jit(jax.vmap(ideal.reset))(keys)
    np.testing.assert_array_equal(np.asarray(s_h.data.qpos), np.asarray(s_i.data.qpos))
    np.testing.assert_array_equal(np.asarray(s_h.task.params.kp_scale), np.asarray(s_i.task.params.kp_scale))
    zeros = jnp.zeros((4, hyd.action_size))
    step_h, step_i = jax.jit(jax.vmap(hyd.step)), jax.jit(jax.vmap(ideal.step))
    for _ in range(30):
        s_h, s_i = step_h(s_h, zeros), step_i(s_i, zeros)
    assert np.all(np.isfinite(np.asarray(s_h.obs)))
    assert np.any(np.abs(np.asarray(s_h.task.hydraulics.spool)) > 0.05)  # the valves opened
    # the valves' lag and delay make the crane follow its command later: the TCP lags the ideal crane's
    lag = np.linalg.norm(np.asarray(s_h.task.kin.tcp - s_i.task.kin.tcp), axis=-1)
    assert np.all(lag > 1e-4)


def test_the_ablation_switches_remove_each_effect_and_all_of_them_the_whole_model():
    """effect_overrides: with all five effects removed the valve chain passes the command through exactly
    (the ablation rows measure what they say); with one left on, that effect alone shows."""
    from crane_mjx.fields import replace
    from crane_mjx.sim.config import EnvConfig

    def actuator(**kw):
        return replace(EnvConfig(), **beyond_paper.effect_overrides(**kw)).actuator

    u = jnp.array([0.3, -0.1, 0.25, 0.2, -0.3, 0.01, 0.3])  # several functions at once, one inside the deadband
    load = 0.6 * TORQUE_MAX  # against every lifting function
    none_left = actuator(without=tuple(beyond_paper.EFFECT_OFF))
    for randomize in (False, True):
        state = hydraulics.init(jax.random.PRNGKey(3), none_left, randomize)
        for _ in range(3):
            state, v = hydraulics.step(state, u, V_MAX, load, TORQUE_MAX, none_left, DT)
            np.testing.assert_array_equal(np.asarray(v), np.asarray(jnp.clip(u, -V_MAX, V_MAX)))
    v, _ = response(u, 4, cfg=actuator(only="delay"), load=load)
    assert np.all(v[:2] == 0) and np.allclose(v[2:], np.asarray(jnp.clip(u, -V_MAX, V_MAX)))
    v, _ = response(u, 2, cfg=actuator(only="load drop"), load=load)
    assert v[0, 0] == pytest.approx(math.sqrt(0.4) * 0.3, rel=1e-5) and v[0, 1] == pytest.approx(-0.1, rel=1e-5)
    v, _ = response(u, 2, cfg=actuator(only="deadband"), load=load)
    assert v[0, 5] == 0 and v[0, 0] == pytest.approx(0.3, rel=1e-5)
    v, _ = response(u, 2, cfg=actuator(only="flow sharing"), load=load)
    assert 0 < v[0, 0] < 0.3 and np.allclose(v[0] / np.asarray(u), v[0, 0] / 0.3)
    v, _ = response(u, 1, cfg=actuator(only="spool lag"), load=load)
    assert v[0, 0] == pytest.approx(0.3 * (1 - math.exp(-DT / CFG.spool_time_constant)), rel=1e-5)
    with pytest.raises(ValueError, match="unknown hydraulic effect"):
        beyond_paper.effect_overrides(without=("friction",))


def test_the_study_conditions_are_valid_configs_and_its_committed_table_is_reproduced(tmp_path):
    """crane_mjx.study.beyond_paper: every condition (effects removed one at a time and all but one) is a
    valid env config that sets both actuators and perception; --retabulate rewrites the committed table from
    the committed study.json byte for byte."""
    import shutil

    from crane_mjx.fields import replace
    from crane_mjx.sim.config import EnvConfig, validate
    from crane_mjx.study import beyond_paper as study

    conditions = study.conditions_for(["paper", "hydraulic", "hydraulic-effects", "perception"], [0.0, 1.0])
    names = [c[0] for c in conditions]
    assert names[:2] == ["paper", "hydraulic"] and len(names) == len(set(names)) == 2 + 2 * 5 + 2
    for name, _, overrides in conditions:
        cfg = validate(replace(EnvConfig(), **overrides))
        assert {"actuator.model", "perception.enabled"} <= set(overrides)
        assert (cfg.actuator.model == "hydraulic") == name.startswith("hydraulic")
    committed = study.ROOT / "experiments" / "beyond_paper"
    for name in ("study.json", "study.md"):
        shutil.copy(committed / name, tmp_path / name)
    assert study.main(["--retabulate", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "study.md").read_text() == (committed / "study.md").read_text()
    assert study.main(["--policy", "no-equals-sign"]) == 2
