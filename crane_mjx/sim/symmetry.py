"""The task's left/right mirror: the reflection y -> -y through the truck's vertical x-z plane.

The crane stands on the world origin with its slewing axis vertical; every link past the slew moves in the
column's own x-z plane, the discharge unit's bodies and the container are symmetric about their own x-z
planes, and the container's side is the sign of its y (``TaskConfig``: the right side mirrors the left).  Under
the reflection R = diag(1, -1, 1) a hinge about axis a by angle theta becomes a hinge about R a by -theta, so:

  slew (axis z)            -> -slew
  main/outer boom (axis -y), the four extensions (slides along x)   unchanged
  swing_pitch (axis y)     unchanged        swing_roll (axis x)  -> -swing_roll
  rotator (axis z)         -> -rotator      latch (axis y)       unchanged
  any world vector (x, y, z) -> (x, -y, z)

so in the 78-d observation (``observations.LAYOUT``) the mirror negates the slew angle and rate in each of
the 3 history samples, the swing roll angle and rate, the y component of the reference point relative to the
TCP, the previous nominal slew rate and the previous residual's slew (or TCP y) component; the residual
action mirrors the same way (joint space: the slew rate; TCP space: the y velocity).

Whether the simulated task is in fact symmetric is a measurement, not an assumption:
``experiments/diagnostics/side_mirror.py`` runs episodes whose right-side start is the exact mirror of a left-side
one and compares the two observation streams step by step (its findings: docs/research_log.md).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from crane_mjx.sim.observations import HISTORY, LAYOUT, OBS_SIZE

SLEW = 0  # index of the slew joint among the 7 crane joints
SWING_ROLL = 1  # index of swing_roll among the 2 cardan joints (swing_pitch, swing_roll)
TCP_Y = 1  # index of y in a TCP velocity (x, y, z)


def observation_signs(residual_space: str = "joint") -> np.ndarray:
    """(78,) +1 / -1: the mirrored observation is ``obs * observation_signs()``."""
    signs = np.ones(OBS_SIZE, np.float32)
    for k in range(HISTORY):
        signs[LAYOUT["crane_q"][0] + 7 * k + SLEW] = -1.0
        signs[LAYOUT["crane_qd"][0] + 7 * k + SLEW] = -1.0
        signs[LAYOUT["unit_q"][0] + 2 * k + SWING_ROLL] = -1.0
        signs[LAYOUT["unit_qd"][0] + 2 * k + SWING_ROLL] = -1.0
        signs[LAYOUT["ref_rel"][0] + 3 * k + 1] = -1.0
    signs[LAYOUT["prev_u_nor"][0] + SLEW] = -1.0
    signs[LAYOUT["prev_action"][0] + (TCP_Y if residual_space == "tcp" else SLEW)] = -1.0
    return signs


def action_signs(residual_space: str = "joint") -> np.ndarray:
    """(7,) or (3,) +1 / -1: the mirrored residual action is ``action * action_signs()``."""
    if residual_space == "tcp":
        signs = np.ones(3, np.float32)
        signs[TCP_Y] = -1.0
        return signs
    signs = np.ones(7, np.float32)
    signs[SLEW] = -1.0
    return signs


def mirrored_start_config(cfg):
    """``cfg`` with the two draws of ``env.reset_side`` that do not mirror with the side set to zero (the TCP
    start's offset in its cube and the container's yaw perturbation): episode i's right-side start with the same
    key is then the exact mirror of its left-side one (every other draw, the randomised parameters included, is
    the same on both sides).  For measuring the task's symmetry, not for training."""
    from crane_mjx.fields import replace

    return replace(cfg, **{"task.tcp_cube_edge": 0.0, "task.container_yaw": (0.0, 0.0)})


def mirror_observation(obs, residual_space: str = "joint"):
    """The observation of the mirrored situation; obs (..., 78)."""
    return obs * jnp.asarray(observation_signs(residual_space))


def mirror_action(action, residual_space: str = "joint"):
    """The residual action of the mirrored situation; action (..., 7) or (..., 3)."""
    return action * jnp.asarray(action_signs(residual_space))
