"""The task's left/right mirror (crane_mjx.sim.symmetry): its maths, the simulated task's symmetry, the
mirror-symmetric policy network and the evaluation's mirrored policies."""

import dataclasses
import pathlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from crane_mjx.sim.observations import LAYOUT, OBS_SIZE
from crane_mjx.sim.symmetry import action_signs, mirror_action, mirror_observation, observation_signs


def test_the_mirror_negates_the_side_dependent_entries_and_is_an_involution():
    signs = observation_signs()
    negated = set(np.nonzero(signs < 0)[0].tolist())
    expected = set()
    for k in range(3):  # the 3 history samples
        expected |= {LAYOUT["crane_q"][0] + 7 * k, LAYOUT["crane_qd"][0] + 7 * k}  # slew angle and rate
        expected |= {LAYOUT["unit_q"][0] + 2 * k + 1, LAYOUT["unit_qd"][0] + 2 * k + 1}  # swing roll
        expected |= {LAYOUT["ref_rel"][0] + 3 * k + 1}  # y of the reference relative to the TCP
    expected |= {LAYOUT["prev_u_nor"][0], LAYOUT["prev_action"][0]}  # slew of both previous actions
    assert negated == expected and len(negated) == 17
    # TCP-space residual: the previous action's y component instead of the slew
    tcp = set(np.nonzero(observation_signs("tcp") < 0)[0].tolist())
    assert tcp == (expected - {LAYOUT["prev_action"][0]}) | {LAYOUT["prev_action"][0] + 1}
    np.testing.assert_array_equal(action_signs(), [-1, 1, 1, 1, 1, 1, 1])
    np.testing.assert_array_equal(action_signs("tcp"), [1, -1, 1])
    obs = jax.random.normal(jax.random.PRNGKey(0), (4, OBS_SIZE))
    np.testing.assert_array_equal(np.asarray(mirror_observation(mirror_observation(obs))), np.asarray(obs))
    a = jax.random.normal(jax.random.PRNGKey(1), (4, 7))
    np.testing.assert_array_equal(np.asarray(mirror_action(mirror_action(a))), np.asarray(a))


@pytest.mark.slow(seconds=11)
def test_a_mirrored_start_gives_the_mirrored_observations_until_the_hooks_touch():
    """Native physics, the nominal controller: a right-side episode started as the exact mirror of a left-side
    one (symmetry.mirrored_start_config) sees the mirrored observation at each of its first 100 steps (measured: to
    the last bit, until the hooks first touch the container near step 190; experiments/diagnostics/side_mirror.py).
    Catches a side-dependent change of the model, the reference, the IK or the controllers."""
    from crane_mjx.fields import replace
    from crane_mjx.sim.config import tracking_only
    from crane_mjx.sim.env import CraneLiftEnv
    from crane_mjx.sim.symmetry import mirrored_start_config

    env = CraneLiftEnv(mirrored_start_config(replace(tracking_only(), backend="native")))
    keys = jnp.stack([jax.random.PRNGKey(3)] * 2)
    state = jax.jit(jax.vmap(env.reset_side))(keys, jnp.array([1.0, -1.0]))
    zero = jnp.zeros((2, env.action_size))

    @jax.jit
    def run(state):
        def body(s, _):
            nxt = jax.vmap(env.step)(s, zero)
            return nxt, nxt.obs

        return jax.lax.scan(body, state, None, length=100)[1]

    obs = np.asarray(jax.device_get(run(state)))  # (100, 2, 78)
    assert np.all(obs[:, :, LAYOUT["crane_q"][0]] != 0)  # the slew moves: the test is not about zeros
    deviation = np.abs(obs[:, 1] - np.asarray(mirror_observation(obs[:, 0])))
    assert float(deviation.max()) <= 1e-6, float(deviation.max())
    # a non-mirrored right-side start is not the mirror (the comparison can fail)
    other = jax.jit(env.reset_side)(jax.random.PRNGKey(4), -1.0)
    assert float(jnp.max(jnp.abs(other.obs - mirror_observation(state.obs[0])))) > 1e-3


def _networks(symmetric: bool, action_size: int = 7):
    from brax.training.acme import running_statistics

    from crane_mjx.learn.networks import network_factory
    from crane_mjx.learn.ppo_config import NetworkConfig

    net = NetworkConfig(policy_hidden=(16,), value_hidden=(8,), zero_init_mean=False, mirror_symmetric_policy=symmetric)
    return network_factory(net)(OBS_SIZE, action_size, preprocess_observations_fn=running_statistics.normalize)


@pytest.mark.parametrize("action_size, space", [(7, "joint"), (3, "tcp")])
def test_the_mirror_symmetric_policy_acts_on_the_mirror_image_with_the_mirrored_action(action_size, space):
    from brax.training.acme import running_statistics, specs

    normalizer = running_statistics.init_state(specs.Array((OBS_SIZE,), jnp.dtype("float32")))
    obs = jax.random.normal(jax.random.PRNGKey(0), (8, OBS_SIZE))
    normalizer = running_statistics.update(normalizer, 3.0 + obs)  # a normaliser whose mean is not symmetric
    for symmetric in (True, False):
        nets = _networks(symmetric, action_size)
        params = nets.policy_network.init(jax.random.PRNGKey(1))
        loc, std = nets.policy_network.apply(normalizer, params, obs)
        loc_m, std_m = nets.policy_network.apply(normalizer, params, mirror_observation(obs, space))
        gap = float(jnp.max(jnp.abs(loc_m - mirror_action(loc, space))))
        if symmetric:
            assert gap < 1e-5
            np.testing.assert_array_equal(np.asarray(std), np.asarray(std_m))
        else:
            assert gap > 1e-3  # a plain MLP is not equivariant: the check can fail
    # the symmetric mean is the average of the plain network's on the observation and its mirror
    plain, sym = _networks(False, action_size), _networks(True, action_size)
    params = plain.policy_network.init(jax.random.PRNGKey(1))
    p_loc, _ = plain.policy_network.apply(normalizer, params, obs)
    p_loc_m, _ = plain.policy_network.apply(normalizer, params, mirror_observation(obs, space))
    s_loc, _ = sym.policy_network.apply(normalizer, params, obs)
    np.testing.assert_allclose(np.asarray(s_loc), np.asarray(0.5 * (p_loc + mirror_action(p_loc_m, space))), atol=1e-6)


def _linear_policy(sampled=False):
    from crane_mjx.learn.policy import Policy
    from crane_mjx.learn.ppo_config import TrainConfig

    w = jax.random.normal(jax.random.PRNGKey(2), (OBS_SIZE, 7))
    fn = (lambda obs, keys: obs @ w) if sampled else (lambda obs: obs @ w)
    return Policy(fn=fn, params=None, step=0, metrics={}, train_config=TrainConfig(), path=None, sampled=sampled), w


def test_with_mirror_swaps_the_sides_behaviours_and_averages_them():
    from crane_mjx.errors import ConfigError
    from crane_mjx.learn.policy import with_mirror

    pi, w = _linear_policy()
    obs = jax.random.normal(jax.random.PRNGKey(3), (5, OBS_SIZE))
    mo = mirror_observation(obs)
    assert with_mirror(pi, "off") is pi
    mirrored = with_mirror(pi, "mirrored")
    np.testing.assert_allclose(np.asarray(mirrored(obs)), np.asarray(mirror_action(mo @ w)), rtol=1e-6)
    # mirrored twice is the policy itself
    np.testing.assert_allclose(np.asarray(with_mirror(mirrored, "mirrored")(obs)), np.asarray(obs @ w), rtol=1e-5)
    averaged = with_mirror(pi, "averaged")
    np.testing.assert_allclose(np.asarray(averaged(mo)), np.asarray(mirror_action(averaged(obs))), rtol=1e-5, atol=1e-6)
    assert averaged.mirror == "averaged" and dataclasses.replace(averaged, mirror="off").mirror == "off"
    sampled, _ = _linear_policy(sampled=True)
    keys = jax.random.split(jax.random.PRNGKey(4), 5)
    np.testing.assert_allclose(
        np.asarray(with_mirror(sampled, "mirrored")(obs, keys)), np.asarray(mirror_action(mo @ w)), rtol=1e-6
    )
    with pytest.raises(ConfigError, match="averaged mirror of the exploring policy"):
        with_mirror(sampled, "averaged")
    with pytest.raises(ConfigError, match="mirror mode must be one of"):
        with_mirror(pi, "flipped")


def test_evaluate_mirror_needs_a_policy(capsys):
    from crane_mjx.study import evaluate

    assert evaluate.main(["--mirror", "averaged", "--episodes", "2"]) == 2
    assert "--mirror acts on a trained policy" in capsys.readouterr().err


def test_a_mirror_symmetric_run_starts_from_a_plain_runs_parameters(tmp_path, capsys):
    """--init-from: the symmetric policy has the plain network's parameters (the dry run checks and compiles
    nothing); a network that differs otherwise is still refused."""
    from crane_mjx.learn import train

    plain = str(pathlib.Path(__file__).resolve().parents[1] / "experiments/learning/e19s0_paper_trackingrrl")
    common = ["--preset", "paper", "--variant", "tracking_rrl", "--backend", "native", "--init-from", plain]
    logdir = str(tmp_path / "sym")
    assert train.main([*common, "--mirror-symmetric-policy", "true", "--logdir", logdir, "--dry-run"]) == 0
    assert "parameters of" in capsys.readouterr().out
    assert train.main([*common, "--gate-policy", "false", "--logdir", logdir, "--dry-run"]) == 2
    assert "network or residual space differs" in capsys.readouterr().err
