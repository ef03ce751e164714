"""The native MuJoCo C back-end against MJX: the same episodes, the same randomised models, divergence seen as
instability, training and evaluation through it, and its flag's bad values."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from regression_reference import REFERENCE, compute

from crane_mjx.errors import ConfigError
from crane_mjx.fields import replace
from crane_mjx.sim import randomize
from crane_mjx.sim.config import EnvConfig, validate

# The regression reference (tests/data/regression_nominal.json) was computed with MJX. Until the hooks touch
# the rings (the only contacts before are the container's four corners resting on the ground; new ones appear
# from step ~225 in these episodes) the two engines differ only by float rounding (measured 2026-12-16:
# <= 1.3e-5 m at steps 50-200); with the hooks in the rings MJX's own collision functions and fixed-iteration
# solver give other contact forces than MuJoCo C (<= 2.7 mm and 0.06 deg at steps 250-300), inside the
# tolerances the MJX reference itself is held to.
BEFORE_HOOK_CONTACT_STEPS = 200
BEFORE_HOOK_CONTACT_TOL = 1e-4  # m: float32 rounding of the state between substeps, amplified over 4 s


@pytest.fixture(scope="module")
def native_env():
    from crane_mjx.sim.env import CraneLiftEnv

    return CraneLiftEnv(replace(EnvConfig(), backend="native"))


@pytest.fixture(scope="module")
def native_batched(native_env):
    return jax.jit(jax.vmap(native_env.reset_side)), jax.jit(jax.vmap(native_env.step))


@pytest.mark.slow(seconds=10)
def test_native_episodes_match_the_mjx_reference(native_env, native_batched):
    expected = json.loads(REFERENCE.read_text())
    got = compute(native_env, native_batched)
    for e, g in zip(expected["rows"], got["rows"], strict=True):
        free = e["step"] <= BEFORE_HOOK_CONTACT_STEPS
        for key, tol in (("tcp", 5e-3), ("hook", 5e-3), ("container", 2e-3)):
            np.testing.assert_allclose(
                g[key], e[key], atol=BEFORE_HOOK_CONTACT_TOL if free else tol, err_msg=f"{key} at step {e['step']}"
            )
        np.testing.assert_allclose(
            g["swing"], e["swing"], atol=np.radians(0.01 if free else 0.2), err_msg=f"swing at step {e['step']}"
        )
        # the waypoint counters: a threshold crossing that the engines' rounding moves by one control step (the
        # MJX reference itself is held to the same, test_regression; seen on an Intel Xeon: [60, 68] vs [61, 68])
        assert np.all(np.abs(np.array(g["reached"]) - np.array(e["reached"])) <= 1), (g["reached"], e["reached"])


@pytest.mark.slow(seconds=5)
def test_a_diverging_native_step_ends_only_that_episode_as_unstable(native_env, native_batched, tmp_path, monkeypatch):
    """MuJoCo C resets a diverging simulation instead of returning NaN; the back-end must report it as NaN so
    that the env keeps the last state and terminates that episode with 'unstable', as it does under MJX."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning to MUJOCO_LOG.TXT in the working directory
    reset, step = native_batched
    n = 8
    state = reset(jax.random.split(jax.random.PRNGKey(3), n), jnp.ones(n))
    blown = state.data.qvel.at[0].set(1e11)  # above mjMAXVAL: MuJoCo's check resets that env's data
    state = state.replace(data=state.data.replace(qvel=blown))
    out = step(state, jnp.zeros((n, 7)))
    unstable = np.asarray(out.metrics["termination/unstable"])
    assert unstable[0] == 1 and bool(out.done[0])
    assert not np.any(unstable[1:]) and not np.any(np.asarray(out.done[1:]))
    np.testing.assert_array_equal(np.asarray(out.data.qpos[0]), np.asarray(state.data.qpos[0]))  # kept
    assert np.all(np.isfinite(np.asarray(out.data.qpos[1:])))
    assert "unstable" in (tmp_path / "MUJOCO_LOG.TXT").read_text()  # MuJoCo C did see it diverge


def test_each_native_model_gets_the_values_mjx_applies(native_env):
    """Both back-ends take an episode's randomised model from randomize.model_values: the values the native
    host writes into each env's MjModel are the ones MJX writes into its mjx.Model leaves."""
    m, host = native_env.model, native_env.physics.host
    cfg = native_env.cfg.randomization
    params = [randomize.sample_params(k, m, cfg) for k in jax.random.split(jax.random.PRNGKey(0), 3)]
    values = np.stack([np.asarray(randomize.model_values(m, p).flat()) for p in params])
    assert len({tuple(v) for v in values}) == 3
    host.start(values, np.tile(m.mj_model.qpos0, (3, 1)).astype(np.float32))
    pool = host._pools[3]
    for i, p in enumerate(params):
        mjx_model = randomize.apply_to_model(native_env.mjx_model, m, p)
        for name, rows, lo, hi in randomize.model_value_fields(m):
            np.testing.assert_allclose(np.ravel(getattr(pool.models[i], name)[rows]), values[i, lo:hi], rtol=1e-6)
            np.testing.assert_allclose(
                np.ravel(np.asarray(getattr(mjx_model, name))[rows]), values[i, lo:hi], rtol=1e-6, err_msg=name
            )
    # the nominal model stays nominal
    assert m.mj_model.body_mass[m.container_body] == pytest.approx(m.container_nominal_mass)


def test_backend_bad_values_give_one_clear_line(capsys):
    from crane_mjx.learn import train
    from crane_mjx.study import bench, evaluate, rollout, sweep

    with pytest.raises(ConfigError, match='backend must be one of mjx, native, got "gpu"'):
        validate(replace(EnvConfig(), backend="gpu"))
    assert train.main(["--set", "backend=gpu", "--logdir", "/nonexistent/x"]) == 2
    assert 'error: backend must be one of mjx, native, got "gpu"' in capsys.readouterr().err
    for main, flag in (
        (evaluate.main, "--backend"),
        (sweep.main, "--backend"),
        (train.main, "--backend"),
        (rollout.main, "--backend"),
        (bench.main, "--backends"),
    ):
        with pytest.raises(SystemExit) as exit_info:
            main([flag, "gpu"])
        assert exit_info.value.code == 2
        assert f"{flag}: invalid choice: 'gpu'" in capsys.readouterr().err
    assert str(sweep.default_out("native")) == "runs/study_native" and str(sweep.default_out("mjx")) == "runs/study"


def test_native_thread_count_comes_from_the_environment(monkeypatch):
    from crane_mjx.sim import physics

    monkeypatch.setenv("CRANE_MJX_NATIVE_THREADS", "3")
    assert physics.native_threads() == 3
    for bad in ("0", "two", "-1"):
        monkeypatch.setenv("CRANE_MJX_NATIVE_THREADS", bad)
        with pytest.raises(ConfigError, match="CRANE_MJX_NATIVE_THREADS must be a positive integer"):
            physics.native_threads()
        with pytest.raises(ConfigError, match="CRANE_MJX_NATIVE_THREADS"):  # before any env is built
            validate(replace(EnvConfig(), backend="native"))
    monkeypatch.delenv("CRANE_MJX_NATIVE_THREADS")
    assert physics.native_threads() >= 1
