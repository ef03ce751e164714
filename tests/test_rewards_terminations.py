"""Each reward term and each termination on hand-made states."""

import math

import jax.numpy as jnp
import pytest

from crane_mjx.sim import rewards, terminations
from crane_mjx.sim.config import RewardConfig, TerminationConfig
from crane_mjx.sim.context import StepContext

RC, TC = RewardConfig(), TerminationConfig()


def ctx(**kw):
    base = dict(
        tcp=jnp.array([0.5, 0.0, 0.0]),
        hook=jnp.array([0.5, 0.0, -1.65]),
        ref=jnp.array([1.0, 0.0, 0.0]),
        ref_prev=jnp.zeros(3),
        reached=jnp.int32(30),
        num_points=120,
        tube_delta=jnp.float32(0.2),
        tracking_error=jnp.float32(0.0),
        swing=jnp.float32(0.0),
        container_height=jnp.float32(0.0),
        residual=jnp.zeros(7),
        tube_violations=jnp.int32(0),
        step=jnp.int32(10),
        unstable=jnp.bool_(False),
    )
    base.update(kw)
    return StepContext(**base)


def test_target_coarse():
    # d = 0.5 m, sigma = 0.1: -(0.5 - 0.1) / 0.1 = -4
    assert float(rewards.target_coarse(ctx(), RC, TC)) == pytest.approx(-4.0, rel=1e-6)
    assert float(rewards.target_coarse(ctx(tcp=jnp.array([0.95, 0, 0])), RC, TC)) == 0.0


def test_target_fine():
    assert float(rewards.target_fine(ctx(tcp=jnp.array([1.0, 0, 0])), RC, TC)) == pytest.approx(1.0)
    assert float(rewards.target_fine(ctx(), RC, TC)) == pytest.approx(1 - math.tanh(5.0), abs=1e-6)


def test_tube_indicator():
    assert float(rewards.tube(ctx(), RC, TC)) == 1.0
    assert float(rewards.tube(ctx(tube_delta=jnp.float32(-0.01)), RC, TC)) == 0.0
    # inside the tube radius but behind the segment start
    assert float(rewards.tube(ctx(tcp=jnp.array([-0.1, 0.0, 0.0])), RC, TC)) == 0.0
    # beyond the segment end
    assert float(rewards.tube(ctx(tcp=jnp.array([1.1, 0.0, 0.0])), RC, TC)) == 0.0


def test_progress():
    assert float(rewards.progress(ctx(), RC, TC)) == pytest.approx(0.25)
    assert float(rewards.progress(ctx(reached=jnp.int32(120)), RC, TC)) == pytest.approx(1.0)


def test_oscillation():
    th = TC.max_swing
    assert float(rewards.oscillation(ctx(), RC, TC)) == pytest.approx(1 + math.tanh(1.0), rel=1e-6)
    assert float(rewards.oscillation(ctx(swing=jnp.float32(th)), RC, TC)) == pytest.approx(1.0, abs=1e-6)
    big = float(rewards.oscillation(ctx(swing=jnp.float32(2 * th)), RC, TC))
    assert big == pytest.approx(1 - math.tanh(1.0), rel=1e-5)


def test_lifting():
    assert float(rewards.lifting(ctx(container_height=jnp.float32(0.49)), RC, TC)) == 0.0
    assert float(rewards.lifting(ctx(container_height=jnp.float32(0.51)), RC, TC)) == 1.0


def test_cross_track():
    # on the segment's line: 1; at e_perp = sigma_cross: 1 - tanh(1); it ignores the along-path distance
    assert float(rewards.cross_track(ctx(), RC, TC)) == 1.0
    e = jnp.float32(RC.sigma_cross)
    assert float(rewards.cross_track(ctx(tracking_error=e), RC, TC)) == pytest.approx(1 - math.tanh(1.0), rel=1e-6)
    far_along = ctx(tcp=jnp.array([0.1, 0.0, 0.0]), tracking_error=e)
    assert float(rewards.cross_track(far_along, RC, TC)) == pytest.approx(1 - math.tanh(1.0), rel=1e-6)


def test_smooth():
    a = jnp.array([0.5, -0.5, 0, 0, 0, 1.0, 0])
    assert float(rewards.smooth(ctx(residual=a), RC, TC)) == pytest.approx(-1.5)


def test_total_is_weighted_sum():
    c = ctx(container_height=jnp.float32(1.0), residual=jnp.full(7, 0.1), swing=jnp.float32(0.1))
    total, terms = rewards.compute(c, RC, TC)
    assert set(terms) == {
        "target_coarse",
        "target_fine",
        "cross_track",
        "tube",
        "progress",
        "oscillation",
        "lifting",
        "smooth",
    }
    expected = sum(getattr(RC, k) * float(v) for k, v in terms.items())
    assert float(total) == pytest.approx(expected, rel=1e-6)


@pytest.mark.parametrize(
    "name,kw",
    [
        ("reference_out_of_range", dict(tcp=jnp.array([1.0, 0.7, 0.0]))),
        ("tube_violations", dict(tube_violations=jnp.int32(TC.max_tube_violations))),
        ("swing_misalignment", dict(swing=jnp.float32(TC.max_swing + 0.01))),
        ("unstable", dict(unstable=jnp.bool_(True))),
        ("time_limit", dict(step=jnp.int32(TC.episode_steps))),
    ],
)
def test_each_termination_fires_alone(name, kw):
    flags, done = terminations.compute(ctx(**kw), TC)
    assert bool(done)
    assert {k for k, v in flags.items() if bool(v)} == {name}


def test_no_termination_on_nominal_state():
    flags, done = terminations.compute(ctx(tube_violations=jnp.int32(TC.max_tube_violations - 1)), TC)
    assert not bool(done) and not any(bool(v) for v in flags.values())
