"""Shared fixtures: one default-config env and its jitted batched reset and step, compiled once per worker.

Compile time is most of this suite's time on 2 CPU cores, so tests of the default env share these programs
at one batch size (``BATCH``) instead of compiling their own, and the tests that share a fixture of a wider
scope run on one worker (``pytest_collection_modifyitems``). The persistent JAX compilation cache lives
under the clone (``.jax_cache``): reruns, and subprocesses and workers of the same run, skip compiles.

In its own processes the suite compiles with the XLA settings the commands use: XLA's backend optimisation level 0
compiles the env about a quarter faster, but changes float rounding between programs, and a zero residual then no
longer gives episodes bit-identical to the nominal controller's, which test_evaluate checks (docs/research_log.md
has the measurement). Its training, grid, skrl and rollout-CLI subprocesses compile at level 0 (``subprocess_env``).
"""

from __future__ import annotations

import ctypes.util
import inspect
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
# the flags of a tiny training run (smoke preset, 8 envs, 40-step episodes): seconds per PPO update on 2 cores
TINY = [
    "--preset",
    "smoke",
    "--num-envs",
    "8",
    "--num-eval-envs",
    "8",
    "--batch-size",
    "8",
    "--num-minibatches",
    "2",
    "--unroll-length",
    "5",
    "--num-updates-per-batch",
    "1",
    "--set",
    "termination.episode_steps=40",
    "--training-metrics-steps",
    "80",
    "--no-progress",
]
# in-process CLIs (evaluate, sweep) call enable_compilation_cache() themselves: point them here too, so
# the suite neither reads nor fills the user's ~/.cache
os.environ.setdefault("CRANE_MJX_CACHE", str(ROOT / ".jax_cache"))
_xla.enable_compilation_cache(ROOT / ".jax_cache")

# The tests' training, grid, skrl and rollout-CLI subprocesses compile at XLA's backend optimisation level 0.
# Why: programs with the native engine's host callback are never written to jax 0.9's persistent cache, so each
# such process compiles its training and evaluation programs again, and level 0 compiles them about a fifth
# faster (a tiny native run, TINY with 800 steps: 52 -> 41 s on the 2-core AMD EPYC machine, 2026-12-21).
# Their results are compared with each other (a resume with the run it resumes), never bit for bit with a
# program compiled at another level, except the initial parameters of the warm-up test, which level 0 leaves
# the same.
SUBPROCESS_XLA_FLAG = "--xla_backend_optimization_level=0"


def subprocess_env() -> dict:
    """The environment of a test's crane_mjx subprocess: this clone's compilation cache, the level-0 flag."""
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_backend_optimization_level" not in flags:
        flags = (flags + " " + SUBPROCESS_XLA_FLAG).strip()
    return dict(os.environ, CRANE_MJX_CACHE=str(ROOT / ".jax_cache"), XLA_FLAGS=flags)


TESTS = pathlib.Path(__file__).resolve().parent
DEFAULT_SLOW_SECONDS = 30


def shared_fixtures(item) -> set[str]:
    """The module- or session-scoped fixtures of this suite that a test uses (directly or through others):
    the compiled programs and episodes that tests share."""
    shared = set()
    for name, defs in item._fixtureinfo.name2fixturedefs.items():
        fixturedef = defs[-1]
        defined_in = pathlib.Path(inspect.getfile(fixturedef.func)).resolve()
        if fixturedef.scope in ("module", "session") and defined_in.is_relative_to(TESTS):
            shared.add(name)
    return shared


def _groups(items) -> dict[str, str]:
    """nodeid -> group: tests that share a fixture of a wider scope (union over the fixtures) form one group,
    which pytest-xdist's loadgroup runs on one worker, so the programs behind it compile once."""
    parent: dict[str, str] = {}

    def find(x):
        while parent.setdefault(x, x) != x:
            x = parent[x]
        return x

    uses = {item.nodeid: sorted(shared_fixtures(item)) for item in items}
    for names in uses.values():
        for other in names[1:]:
            parent[find(other)] = find(names[0])
    return {nodeid: find(names[0]) for nodeid, names in uses.items() if names}


def slow_seconds(item) -> float:
    """A slow test's time on 2 CPU cores as its mark estimates it (``@pytest.mark.slow(seconds=...)``), for
    the order alone; 0 for a fast test."""
    mark = item.get_closest_marker("slow")
    return 0.0 if mark is None else float(mark.kwargs.get("seconds", DEFAULT_SLOW_SECONDS))


def pytest_collection_modifyitems(config, items):
    """Order and group the tests for pytest-xdist (``--dist loadgroup --no-loadscope-reorder``, pyproject.toml):
    tests that share compiled programs form a group that runs on one worker; groups and tests are handed to
    the workers in collection order, so the slow ones come first, the longest first, and the fast tests fill
    up. Every worker computes the same order (xdist requires it)."""
    groups = _groups(items)
    cost: dict[str, float] = {}
    for item in items:
        unit = groups.get(item.nodeid, item.nodeid)
        cost[unit] = cost.get(unit, 0.0) + slow_seconds(item)
        if item.nodeid in groups:
            item.add_marker(pytest.mark.xdist_group(groups[item.nodeid]))
    position = {item.nodeid: i for i, item in enumerate(items)}
    items.sort(key=lambda item: (-cost[groups.get(item.nodeid, item.nodeid)], position[item.nodeid]))


@pytest.fixture(scope="session")
def env():
    from crane_mjx.sim.env import CraneLiftEnv

    return CraneLiftEnv()


@pytest.fixture(scope="session")
def batched(env):
    """(jit(vmap(reset_side)), jit(vmap(step))) of the default env; call them with BATCH envs."""
    import jax

    return jax.jit(jax.vmap(env.reset_side)), jax.jit(jax.vmap(env.step))
