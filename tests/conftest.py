"""Shared fixtures: one default-config env and its jitted batched step, compiled once per session.

The persistent JAX compilation cache lives under the clone (``.jax_cache``), so reruns skip compiles.
"""

from __future__ import annotations

import os
import pathlib

import pytest

import crane_mjx  # noqa: F401  (XLA flags before JAX)
from crane_mjx import _xla

ROOT = pathlib.Path(__file__).resolve().parent.parent
# in-process CLIs (evaluate, sweep) call enable_compilation_cache() themselves: point them here too, so
# the suite neither reads nor fills the user's ~/.cache
os.environ.setdefault("CRANE_MJX_CACHE", str(ROOT / ".jax_cache"))
_xla.enable_compilation_cache(ROOT / ".jax_cache")


@pytest.fixture(scope="session")
def env():
    from crane_mjx.sim.env import CraneLiftEnv

    return CraneLiftEnv()


@pytest.fixture(scope="session")
def batched(env):
    """(jit(vmap(reset_side)), jit(vmap(step))) of the default env."""
    import jax

    return jax.jit(jax.vmap(env.reset_side)), jax.jit(jax.vmap(env.step))
