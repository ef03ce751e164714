"""Shared fixtures: one default-config env and its jitted batched reset and step, compiled once per worker.

Compile time is most of this suite's time on 2 CPU cores, so tests of the default env share these programs
at one batch size (``BATCH``) instead of compiling their own. The persistent JAX compilation cache lives
under the clone (``.jax_cache``): reruns, and subprocesses and workers of the same run, skip compiles.

The suite compiles with the XLA settings the commands use. (XLA's backend optimisation level 0 would cut the
env's compile times by about a quarter -- 130 -> 99 s for a batched rollout and the regression test, AMD
EPYC, 2026-12-16 -- but it changes float rounding between programs: a zero residual then no longer gives
bit-identical episodes to the nominal controller, which test_evaluate checks at the commands' settings.)
"""

from __future__ import annotations

import os
import pathlib

import pytest

import crane_mjx  # noqa: F401  (XLA flags before JAX)
from crane_mjx import _xla

ROOT = pathlib.Path(__file__).resolve().parent.parent
BATCH = 8  # envs of the shared batched programs
# in-process CLIs (evaluate, sweep) call enable_compilation_cache() themselves: point them here too, so
# the suite neither reads nor fills the user's ~/.cache
os.environ.setdefault("CRANE_MJX_CACHE", str(ROOT / ".jax_cache"))
_xla.enable_compilation_cache(ROOT / ".jax_cache")


# the longest tests first, so that neither worker is left alone with one of them at the end (seconds on
# the 2-core AMD EPYC machine, 2026-12-16, before this suite was reorganised: 751, 230, 118, 71, 62)
FIRST = ("test_smoke_training_checkpoint_restore_and_resume", "test_bench_writes_all_measurements",
         "test_sweep_end_to_end", "test_large_batch_multistep_rollout_does_not_hang", "test_live_notebook_runs_episodes")


def pytest_collection_modifyitems(config, items):
    rank = {name: k for k, name in enumerate(FIRST)}
    items.sort(key=lambda item: rank.get(item.originalname, len(FIRST)))  # stable: the rest keep their order


@pytest.fixture(scope="session")
def env():
    from crane_mjx.sim.env import CraneLiftEnv

    return CraneLiftEnv()


@pytest.fixture(scope="session")
def batched(env):
    """(jit(vmap(reset_side)), jit(vmap(step))) of the default env; call them with BATCH envs."""
    import jax

    return jax.jit(jax.vmap(env.reset_side)), jax.jit(jax.vmap(env.step))
