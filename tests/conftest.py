"""Shared fixtures: one default-config env and its jitted batched reset and step, compiled once per worker.

Compile time is most of this suite's time on 2 CPU cores, so tests of the default env share these programs
at one batch size (``BATCH``) instead of compiling their own. The persistent JAX compilation cache lives
under the clone (``.jax_cache``): reruns, and subprocesses and workers of the same run, skip compiles.

The suite compiles with the XLA settings the commands use. (XLA's backend optimisation level 0 would cut the
env's compile times by about a quarter -- 130 -> 99 s for ``python -m pytest -n 0
tests/test_env.py::test_short_batched_rollout_has_no_nan tests/test_regression.py`` with an empty cache,
without and with ``XLA_FLAGS=--xla_backend_optimization_level=0``, AMD EPYC, 2026-12-16, commit 61a0055 --
but it changes float rounding between programs: a zero residual then no longer gives bit-identical episodes
to the nominal controller, which test_evaluate checks at the commands' settings.)
"""

from __future__ import annotations

import ctypes.util
import os
import pathlib

import pytest

# rendering tests (test_render.py) draw with EGL: MuJoCo picks its OpenGL back-end when it is first imported,
# which in a test worker is some other test module's import; without libEGL, MUJOCO_GL stays unset and
# crane_mjx.render says which package is missing
if ctypes.util.find_library("EGL") and "MUJOCO_GL" not in os.environ:
    os.environ["MUJOCO_GL"] = "egl"

import crane_mjx  # noqa: F401  (XLA flags before JAX)
from crane_mjx import _xla

ROOT = pathlib.Path(__file__).resolve().parent.parent
BATCH = 8  # envs of the shared batched programs
# in-process CLIs (evaluate, sweep) call enable_compilation_cache() themselves: point them here too, so
# the suite neither reads nor fills the user's ~/.cache
os.environ.setdefault("CRANE_MJX_CACHE", str(ROOT / ".jax_cache"))
_xla.enable_compilation_cache(ROOT / ".jax_cache")


# The slow tests, as two lanes of about equal time (seconds in a clean-clone CI run on the 2-core AMD EPYC
# machine, 2026-12-16, two workers: smoke training 471, bench 301, sweep 158, training wrapper 133, large
# batch 81, live notebook 67, rollout CLI 52, rerun 25, tcp residual 42, gate 36, the default env's four
# tests 160 together; added later: native training 92, the two native-episode tests 12 together; kill -9 and
# resume of a native training, about 150). Lane 1 runs the sweep before the tests that reuse its compiled
# nominal programs from
# the persistent cache (rollout CLI, rerun, the notebook's first half), and holds all tests of the shared
# default-env programs.
LANES = (
    (
        "test_smoke_training_checkpoint_restore_and_resume",
        "test_training_wrapper_restarts_with_new_draws_and_holds_actions",
        "test_native_training_and_evaluation_through_the_callback",
        "test_large_batch_multistep_rollout_does_not_hang",
        "test_residual_gate_matches_where_the_env_applies_the_residual",
        "test_tcp_space_residual_moves_the_tcp_by_the_commanded_velocity",
        "test_residual_only_acts_in_segment_b",
    ),
    (
        "test_bench_writes_all_measurements",
        "test_sweep_end_to_end",
        "test_rollout_cli_end_to_end",
        "test_rerun_with_same_seed_is_identical",
        "test_live_notebook_runs_episodes",
        "test_short_batched_rollout_has_no_nan",
        "test_nan_velocity_injected_into_one_env_ends_only_that_episode",
        "test_nominal_episode_matches_reference",
        "test_episode_start_targets_are_solved_exactly",
        "test_every_reset_resamples",
        "test_native_episodes_match_the_mjx_reference",
        "test_a_diverging_native_step_ends_only_that_episode_as_unstable",
        "test_kill_9_during_training_then_resume",
    ),
)


def pytest_collection_modifyitems(config, items):
    """Order the tests for pytest-xdist's work stealing, which hands each of n workers a contiguous 1/n of the
    collection (the first ``len // n`` to the first worker): with two workers, lane 0 heads the first half and
    lane 1 the second, the fast tests fill up; otherwise the lanes' tests simply come first, longest first.
    Every worker computes the same order (xdist requires it)."""
    workers = getattr(config, "workerinput", {}).get("workercount", 1)
    lane_of = {name: k for k, lane in enumerate(LANES) for name in lane}
    position = {name: i for lane in LANES for i, name in enumerate(lane)}
    lanes = [[item for item in items if lane_of.get(item.originalname) == k] for k in range(len(LANES))]
    for lane in lanes:
        lane.sort(key=lambda item: position[item.originalname])
    rest = [item for item in items if item.originalname not in lane_of]
    if workers == 2 and len(lanes[0]) <= len(items) // 2:
        fill = len(items) // 2 - len(lanes[0])
        items[:] = lanes[0] + rest[:fill] + lanes[1] + rest[fill:]
    else:
        longest_first = [lanes[0][0], lanes[1][0]] + lanes[0][1:] + lanes[1][1:] if all(lanes) else lanes[0] + lanes[1]
        items[:] = longest_first + rest


@pytest.fixture(scope="session")
def env():
    from crane_mjx.sim.env import CraneLiftEnv

    return CraneLiftEnv()


@pytest.fixture(scope="session")
def batched(env):
    """(jit(vmap(reset_side)), jit(vmap(step))) of the default env; call them with BATCH envs."""
    import jax

    return jax.jit(jax.vmap(env.reset_side)), jax.jit(jax.vmap(env.step))
