"""The documented physical parameters of models/README.md hold for the MJCF."""

import math

import mujoco
import numpy as np
import pytest

from crane_mjx.sim.config import EnvConfig
from crane_mjx.sim.model import CraneModel


@pytest.fixture(scope="module")
def model():
    return CraneModel(EnvConfig())


def capacity(model, q):
    mj = model.mj_model
    d = mujoco.MjData(mj)
    d.qpos[model.container_qpos + 3] = 1.0
    d.qpos[model.crane_qpos] = q
    d.qpos[model.swing_qpos[0]] = q[1] + q[2]
    mujoco.mj_forward(mj, d)
    r = float(np.linalg.norm(d.site("tcp").xpos[:2]))
    return r, (model.torque_limit[1] - d.qfrc_bias[model.crane_dof[1]]) / (9.81 * r)


def test_outreach_and_capacity(model):
    r, cap = capacity(model, np.array([0, 0, 0, 1.55, 1.55, 1.55, 1.55]))
    assert r == pytest.approx(13.55, abs=0.01)
    assert 2.0e3 < cap < 3.0e3
    r, cap = capacity(model, np.array([0, 0, 0, 0, 0, 0, 0]))
    assert r == pytest.approx(7.35, abs=0.01)
    assert 4.5e3 < cap < 5.5e3
    # the 7.1 t rating point: main boom horizontal, outer boom folded down to ~5.3 m outreach
    r, cap = capacity(model, np.array([0, 0.0, -1.2, 0, 0, 0, 0]))
    assert 4.8 < r < 5.8 and 6.5e3 < cap < 8.0e3


def test_discharge_unit(model):
    assert model.unit_mass == pytest.approx(309.0)
    assert model.hook_depth == pytest.approx(1.65)
    assert model.pendulum_length == pytest.approx(1.25, abs=0.01)
    # lightly damped cardan: damping ratio of the swing dof about 0.03
    zeta = model.passive_damping[1] / (
        2 * model.pendulum_length * model.unit_mass * model.unit_com_distance * math.sqrt(9.81 / model.pendulum_length)
    )
    assert 0.01 < zeta < 0.06


def test_container_and_clearances(model):
    mj = model.mj_model
    np.testing.assert_allclose(2 * model.container_half, [1.6, 1.6, 1.8])
    assert model.roof_height == pytest.approx(1.8)
    bar = mj.geom("ring_l_bar")
    bar_bottom = 1.94 - bar.size[0]
    tip, nub = mj.geom("hook_l_tip"), mj.geom("hook_l_nub")
    task = EnvConfig().task
    tip_bottom = model.roof_height + task.hook_height_above_roof - tip.size[0]
    nub_top = model.roof_height + task.hook_height_above_roof + 0.035 + nub.size[0]
    assert tip_bottom - model.roof_height == pytest.approx(bar_bottom - nub_top, abs=1e-6)  # centred
    assert tip_bottom - model.roof_height == pytest.approx(0.025, abs=1e-6)
    post_a, post_b = mj.geom("ring_l_post_a"), mj.geom("ring_l_post_b")
    free = abs(post_a.pos[1] - post_b.pos[1]) - post_a.size[0] - post_b.size[0]
    assert (free - 2 * tip.size[0]) / 2 == pytest.approx(0.04, abs=1e-6)


def test_only_explicit_pairs_collide(model):
    mj = model.mj_model
    assert np.all(mj.geom_contype == 0) and np.all(mj.geom_conaffinity == 0)
    assert mj.npair == 21
