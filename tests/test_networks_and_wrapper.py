"""The PPO networks and the training wrapper: the networks have the stated sizes and inputs; consecutive
episodes of one env differ (true auto-reset); evaluation episodes are fixed and end once; held actions repeat
exactly k control steps; the gated policy has no gradient where the residual does not act, and its gate
matches where the env applies the residual."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from crane_mjx.learn.ppo_config import NetworkConfig, TrainConfig, smoke
from crane_mjx.learn.wrappers import ResamplingAutoReset


@pytest.mark.slow(seconds=20)
def test_training_wrapper_restarts_with_new_draws_and_holds_actions():
    """One training wrapper (privileged critic with the episode's parameters and gated policy: dict observation;
    residual.hold_steps = 2; 5-step episodes) checked for these things, so that one compiled program serves them
    all:

    * Brax/Playground auto-reset would restore a cached first state; ours draws a new episode: consecutive
      episodes of one env differ in container pose and mass;
    * the env holds an action between decisions, and one wrapper step is two control steps with the sums of
      their rewards and metrics;
    * an episode ending inside a wrapper step (control step 5) stops there;
    * the critic reads the container state and the episode's randomised parameters, the new episode's after a
      reset."""
    from crane_mjx.fields import replace
    from crane_mjx.sim.env import EPISODE_PARAM_FEATURES, PRIVILEGED_FEATURES, CraneLiftEnv

    # the native engine: the wrapper's bookkeeping is the point, not MJX (which compiles for minutes)
    cfg = replace(smoke().env, backend="native", **{"termination.episode_steps": 5, "residual.hold_steps": 2})
    env = CraneLiftEnv(cfg)
    network = NetworkConfig(privileged_critic=True, critic_episode_params=True, gate_policy=True)
    wrapped = ResamplingAutoReset(env, network=network)
    assert wrapped.action_repeat == 2
    state = jax.jit(wrapped.reset)(jax.random.split(jax.random.PRNGKey(0), 2))
    step = jax.jit(wrapped.step)
    # the policy's part is the paper's 78 values; the critic's adds the container state and the parameters
    obs, priv = np.asarray(state.obs["state"]), np.asarray(state.obs["privileged_state"])
    n_priv = len(PRIVILEGED_FEATURES)
    assert obs.shape == (2, 78) and priv.shape == (2, 78 + n_priv + len(EPISODE_PARAM_FEATURES)) == (2, 111)
    assert priv.shape[1:] == wrapped.observation_size["privileged_state"]
    np.testing.assert_array_equal(priv[:, :78], obs)
    np.testing.assert_array_equal(np.asarray(state.obs["residual_active"]), 0.0)  # segment A: no residual
    feat = dict(zip(PRIVILEGED_FEATURES + EPISODE_PARAM_FEATURES, priv[:, 78:].T, strict=True))
    params = state.task.params
    np.testing.assert_array_equal(feat["container_mass"], params.container_mass)
    np.testing.assert_array_equal(feat["kp_scale_6"], params.kp_scale[:, 6])
    np.testing.assert_array_equal(feat["passive_friction_scale_1"], params.passive_friction_scale[:, 1])
    np.testing.assert_array_equal(feat["gain_scale"], params.gain_scale)
    np.testing.assert_allclose(feat["container_height"], 0.0, atol=0.02)  # standing on the ground
    np.testing.assert_array_equal(feat["segment_a"], 1.0)
    np.testing.assert_array_equal(feat["progress"], 0.0)
    # smoke task: the TCP starts 0.6 m above the start of B, so the hook is well above the container
    assert np.all(feat["container_minus_hook_z"] < -0.3)

    # held action: by hand, a decision at control step 0; control step 1 ignores its (different) action
    first, second = jnp.full((2, 7), 0.5), jnp.full((2, 7), -0.25)
    env_step = jax.jit(jax.vmap(env.step))
    plain = state.replace(info={}, obs=state.obs["state"], done=state.done.astype(bool))
    s1 = env_step(plain, first)
    s2 = env_step(s1, second)
    np.testing.assert_array_equal(np.asarray(s2.task.prev_action), np.asarray(first))
    w1 = step(state, first)
    np.testing.assert_allclose(np.asarray(w1.reward), np.asarray(s1.reward + s2.reward), rtol=1e-5)
    np.testing.assert_allclose(
        np.asarray(w1.metrics["reward/tube"]),
        np.asarray(s1.metrics["reward/tube"] + s2.metrics["reward/tube"]),
        rtol=1e-6,
    )
    np.testing.assert_array_equal(np.asarray(w1.info["steps"]), [2.0, 2.0])
    np.testing.assert_array_equal(np.asarray(w1.task.step), [2, 2])
    assert np.all(np.asarray(w1.done) == 0.0)

    # consecutive episodes: control steps 1-2, 3-4, 5 (the time limit ends the episode inside the third
    # wrapper step), then a new episode
    firsts = [np.asarray(state.data.qpos[:, 11:14])]
    masses = [np.asarray(state.task.params.container_mass)]
    state = w1
    for t in range(1, 12):
        pooled = np.asarray(state.info["next_start"]["data"].qpos[:, 11:14])
        state = step(state, second)
        if t % 3 == 2:  # every 3rd wrapper step the time limit ended the episode: a new one began
            np.testing.assert_array_equal(np.asarray(state.done), [1.0, 1.0])
            np.testing.assert_array_equal(np.asarray(state.info["truncation"]), [1.0, 1.0])
            np.testing.assert_array_equal(np.asarray(state.info["episode_metrics"]["length"]), [5.0, 5.0])
            assert np.all(np.asarray(state.task.step) == 0)
            firsts.append(np.asarray(state.data.qpos[:, 11:14]))
            masses.append(np.asarray(state.task.params.container_mass))
            critic_mass = np.asarray(state.obs["privileged_state"])[:, 78 + n_priv]
            np.testing.assert_array_equal(critic_mass, masses[-1])  # the new episode's, not the old one's
            # the first new episode is the env's pooled start as it was; later ones find their pool entry
            # spent, so the pool is redrawn first
            assert np.array_equal(pooled, firsts[-1]) == (t == 2)
        else:
            assert np.all(np.asarray(state.done) == 0.0) and np.all(np.asarray(state.info["truncation"]) == 0.0)
    firsts, masses = np.stack(firsts), np.stack(masses)
    assert len(firsts) == 5
    for env_i in range(2):
        for a in range(len(firsts)):
            for b in range(a + 1, len(firsts)):
                assert np.linalg.norm(firsts[a, env_i] - firsts[b, env_i]) > 1e-3, "container pose repeated"
                assert masses[a, env_i] != masses[b, env_i], "container mass repeated"


def kernel_shapes(params):
    flat = jax.tree_util.tree_flatten_with_path(params)[0]
    return sorted(leaf.shape for path, leaf in flat if getattr(path[-1], "key", None) == "kernel")


def test_network_sizes():
    from crane_mjx.learn.policy import build_networks, param_template

    nets = build_networks(TrainConfig())
    _, policy, value = param_template(nets)
    # policy MLP [128, 64, 32] (paper) + the mean layer (7); the std is a separate scalar parameter
    assert kernel_shapes(policy) == sorted([(78, 128), (128, 64), (64, 32), (32, 7)])
    assert kernel_shapes(value) == sorted([(78, 256), (256, 256), (256, 128), (128, 1)])


def test_the_activation_option_is_the_hidden_layers_nonlinearity():
    from crane_mjx.learn.policy import build_networks, param_template

    cfg = TrainConfig()
    obs = jnp.linspace(-2.0, 1.0, 78)[None]  # the first layer's inputs negative: the four functions differ there
    values = {}
    for activation in ("swish", "swish_tanh", "relu", "tanh", "elu"):
        net = dataclasses.replace(cfg.ppo.network, activation=activation)
        nets = build_networks(dataclasses.replace(cfg, ppo=dataclasses.replace(cfg.ppo, network=net)))
        normaliser, _, value = param_template(nets, net)
        value = jax.tree_util.tree_map(lambda x: jnp.full_like(x, 0.05), value)  # the same weights for each
        values[activation] = float(nets.value_network.apply(normaliser, value, obs)[0])
    # four different functions of the same input and weights: the option reaches the network; swish_tanh is
    # swish computed another way
    assert abs(values.pop("swish_tanh") - values["swish"]) < 1e-5 * max(1.0, abs(values["swish"]))
    assert len({round(v, 6) for v in values.values()}) == 4, values


def test_swish_via_tanh_is_swish():
    from crane_mjx.learn.networks import hidden_activation, swish_via_tanh

    assert hidden_activation("swish_tanh") is swish_via_tanh
    x = jnp.linspace(-30.0, 30.0, 6001)
    assert float(jnp.max(jnp.abs(swish_via_tanh(x) - jax.nn.swish(x)))) < 1e-5
    slope, swish_slope = jax.vmap(jax.grad(swish_via_tanh))(x), jax.vmap(jax.grad(jax.nn.swish))(x)
    assert float(jnp.max(jnp.abs(slope - swish_slope))) < 1e-5


def test_privileged_critic_networks_and_policy_without_its_inputs():

    from crane_mjx.learn.policy import build_networks, inference_fn, param_template

    cfg = TrainConfig()
    cfg = dataclasses.replace(
        cfg, ppo=dataclasses.replace(cfg.ppo, network=dataclasses.replace(cfg.ppo.network, privileged_critic=True))
    )
    nets = build_networks(cfg)
    params = param_template(nets, cfg.ppo.network)
    assert kernel_shapes(params[1]) == sorted([(78, 128), (128, 64), (64, 32), (32, 7)])
    assert kernel_shapes(params[2]) == sorted([(88, 256), (256, 256), (256, 128), (128, 1)])
    # a trained policy runs on the paper's observation alone
    act = inference_fn(nets, params, cfg.ppo.network)
    assert act(jnp.ones((3, 78))).shape == (3, 7)
    # with and without the previous action (7 inputs), the container state (10) and the episode's parameters (23)
    for privileged, episode_params, without_action, inputs in (
        (False, False, True, 71),
        (True, False, True, 71 + 10),
        (True, True, True, 71 + 10 + 23),
        (False, True, False, 78 + 23),
    ):
        net = dataclasses.replace(
            cfg.ppo.network,
            privileged_critic=privileged,
            critic_episode_params=episode_params,
            critic_without_previous_action=without_action,
        )
        cfg_params = dataclasses.replace(cfg, ppo=dataclasses.replace(cfg.ppo, network=net))
        nets = build_networks(cfg_params)
        params = param_template(nets, net)
        assert (inputs, 256) in kernel_shapes(params[2]) and (78, 128) in kernel_shapes(params[1])
        assert inference_fn(nets, params, net)(jnp.ones((3, 78))).shape == (3, 7)


def test_critic_without_the_previous_action_drops_the_observations_last_seven():
    from types import SimpleNamespace

    from crane_mjx.learn.wrappers import critic_observation
    from crane_mjx.sim.observations import LAYOUT

    obs = jnp.arange(2 * 78, dtype=jnp.float32).reshape(2, 78)
    net = NetworkConfig(critic_without_previous_action=True)
    value_input = np.asarray(critic_observation(None, net, SimpleNamespace(obs=obs)))  # no env feature asked for
    assert LAYOUT["prev_action"] == (71, 78)
    np.testing.assert_array_equal(value_input, np.asarray(obs)[:, :71])


def test_gated_policy_has_no_gradient_where_the_residual_does_not_act():

    from crane_mjx.learn.policy import build_networks, inference_fn, param_template

    cfg = TrainConfig()
    net = dataclasses.replace(cfg.ppo.network, gate_policy=True, zero_init_mean=False)
    cfg = dataclasses.replace(cfg, ppo=dataclasses.replace(cfg.ppo, network=net))
    nets = build_networks(cfg)
    normalizer, policy_params, _ = param_template(nets, net)
    obs = {
        "state": jax.random.normal(jax.random.PRNGKey(0), (4, 78)),
        "residual_active": jnp.array([[1.0], [0.0], [1.0], [0.0]]),
    }
    actions = jax.random.normal(jax.random.PRNGKey(1), (4, 7))
    dist = nets.parametric_action_distribution

    def log_prob(params, rows):
        logits = nets.policy_network.apply(normalizer, params, obs)
        return jnp.sum(dist.log_prob(logits, actions) * rows)

    loc, std = nets.policy_network.apply(normalizer, policy_params, obs)
    np.testing.assert_array_equal(np.asarray(loc[1::2]), 0.0)
    assert np.all(np.abs(np.asarray(loc[0::2])) > 0)
    np.testing.assert_allclose(np.asarray(std), 0.3, rtol=1e-6)
    inactive = jax.grad(log_prob)(policy_params, jnp.array([0.0, 1.0, 0.0, 1.0]))
    active = jax.grad(log_prob)(policy_params, jnp.array([1.0, 0.0, 1.0, 0.0]))
    assert all(np.all(np.asarray(g) == 0) for g in jax.tree.leaves(inactive))
    assert sum(float(jnp.sum(jnp.abs(g))) for g in jax.tree.leaves(active)) > 0
    # the loaded policy runs ungated on the paper's 78 observations
    act = inference_fn(nets, (normalizer, policy_params, None), net)
    np.testing.assert_allclose(np.asarray(act(obs["state"][0::2])), np.asarray(loc[0::2]), rtol=1e-5, atol=1e-6)
    assert np.all(np.abs(np.asarray(act(obs["state"][1::2]))) > 0)


@pytest.mark.slow(seconds=5)
def test_residual_gate_matches_where_the_env_applies_the_residual():
    """env.residual_active_next (the gate in the observation) says 1 exactly before the steps on which
    the env adds the residual: through segments A, B and C of a smoke episode."""
    from crane_mjx.fields import replace
    from crane_mjx.sim.env import CraneLiftEnv

    env = CraneLiftEnv(replace(smoke().env, backend="native"))

    @jax.jit
    def run(key):
        def body(state, _):
            gate = env.residual_active_next(state.task)
            nxt = env.step(state, jnp.ones(7))
            m = nxt.metrics
            return nxt, (gate, m["residual_applied"], m["segment"], m["residual_tcp_vz"])

        return jax.lax.scan(body, env.reset(key), None, length=400)[1]

    gate, applied, segment, vz = (np.asarray(x) for x in run(jax.random.PRNGKey(3)))
    np.testing.assert_array_equal(gate.astype(np.float32), applied)
    # the residual's vertical TCP velocity metric is nonzero exactly where the residual acts
    np.testing.assert_array_equal((np.abs(vz) > 1e-6).astype(np.float32), applied)
    assert set(np.unique(segment)) == {0.0, 1.0, 2.0} and 0 < gate.sum() < 400


def test_the_critic_burn_in_holds_the_gate_off_for_its_steps_in_the_training_env_only():
    """PPOConfig.critic_burn_in_steps: the training env's gate reads 0 for each env's share of the burn-in,
    then what the env says; the evaluation env (fixed episodes) is never held; it needs the gated policy."""
    from crane_mjx.fields import replace
    from crane_mjx.learn.wrappers import FixedEpisodes, wrap_for_brax_training
    from crane_mjx.sim.env import CraneLiftEnv

    # the residual acting from the first step, so the env's own gate is 1 throughout
    cfg = replace(smoke().env, backend="native", **{"residual.segments": (0, 1, 2), "termination.episode_steps": 5})
    env = CraneLiftEnv(cfg)
    network = NetworkConfig(gate_policy=True)
    keys = jax.random.split(jax.random.PRNGKey(0), 2)
    wrapped = wrap_for_brax_training(env, network=network, burn_in_steps_per_env=3)
    state, step = jax.jit(wrapped.reset)(keys), jax.jit(wrapped.step)
    gates = []
    for _ in range(6):  # through an episode's end: the burn-in counts training steps, not episode steps
        gates.append(np.asarray(state.obs["residual_active"])[:, 0])
        state = step(state, jnp.zeros((2, 7)))
    np.testing.assert_array_equal(np.stack(gates), [[0, 0]] * 3 + [[1, 1]] * 3)
    evaluation = wrap_for_brax_training(FixedEpisodes(env, 1), network=network, burn_in_steps_per_env=3)
    assert evaluation.burn_in_steps_per_env == 0 and not evaluation.restarts
    with pytest.raises(ValueError, match="gate_policy"):
        wrap_for_brax_training(env, network=NetworkConfig(), burn_in_steps_per_env=3)


def test_zero_initialised_residual_mean():
    from crane_mjx.learn.policy import build_networks, inference_fn, param_template

    nets = build_networks(TrainConfig())
    params = param_template(nets)
    act = inference_fn(nets, params)
    obs = jax.random.normal(jax.random.PRNGKey(0), (16, 78)) * 3.0
    np.testing.assert_allclose(np.asarray(act(obs)), 0.0, atol=1e-6)


class _CountingEnv:
    """A stand-in for CraneLiftEnv with the same State, for the wrapper's bookkeeping alone (no physics, no
    compile time): data counts control steps, task holds the episode's key-derived id, an episode ends
    after ``length`` steps by the time limit."""

    def __init__(self, length: int):
        from crane_mjx.sim import terminations

        self.length = length
        self.cfg = smoke().env
        self.terms = list(terminations.TERMS)

    def _metrics(self, t):
        m = {f"termination/{k}": jnp.zeros(()) for k in self.terms}
        m["termination/time_limit"] = (t >= self.length).astype(jnp.float32)
        return m

    def reset(self, key):
        from crane_mjx.sim.env import State

        ident = jax.random.uniform(key)
        return State(
            data=jnp.zeros(()),
            obs=jnp.full((78,), ident),
            reward=jnp.zeros(()),
            done=jnp.zeros(()),
            metrics=self._metrics(jnp.zeros(())),
            task=ident,
        )

    def step(self, state, action):
        t = state.data + 1.0
        return state.replace(
            data=t,
            reward=jnp.ones(()) + jnp.sum(action),
            done=(t >= self.length).astype(jnp.float32),
            metrics=self._metrics(t),
        )

    def privileged_observation(self, data, task):
        return jnp.zeros(10)

    def residual_active_next(self, task):
        return jnp.ones((), bool)


def test_training_envs_restart_and_evaluation_envs_stay_at_their_last_state():
    """Training wrapper: a finished episode restarts from its pooled start (a new draw). Evaluation wrapper
    (FixedEpisodes): the same episodes at every reset, no pool, and a finished episode stays at its last state
    with zero reward and metrics, which Brax's evaluator ignores."""
    from crane_mjx.learn.wrappers import FixedEpisodes, wrap_for_brax_training

    env = _CountingEnv(length=3)
    keys = jax.random.split(jax.random.PRNGKey(0), 2)
    train_env, eval_env = ResamplingAutoReset(env), wrap_for_brax_training(FixedEpisodes(env, seed=5))
    assert train_env.restarts and not eval_env.restarts
    s = train_env.reset(keys)
    pooled = np.asarray(s.info["next_start"]["task"])
    first = np.asarray(s.task)
    assert not np.array_equal(pooled, first)  # the pool is a second draw, not a copy
    for _ in range(3):
        s = train_env.step(s, jnp.zeros((2, 7)))
    np.testing.assert_array_equal(np.asarray(s.done), 1.0)
    np.testing.assert_array_equal(np.asarray(s.task), pooled)  # restarted from the pooled start
    np.testing.assert_array_equal(np.asarray(s.data), 0.0)

    e = eval_env.reset(keys)
    assert "next_start" not in e.info
    np.testing.assert_array_equal(np.asarray(e.task), np.asarray(eval_env.reset(keys[::-1]).task))  # keys ignored
    assert len(set(np.asarray(e.task).tolist())) == 2  # ... but every env has an episode of its own
    rewards = []
    for _ in range(5):
        e = eval_env.step(e, jnp.zeros((2, 7)))
        rewards.append(np.asarray(e.reward))
    np.testing.assert_array_equal(np.asarray(e.data), 3.0)  # stopped at its last step, not restarted
    np.testing.assert_array_equal(np.asarray(e.done), 1.0)
    np.testing.assert_array_equal(np.stack(rewards)[:, 0], [1.0, 1.0, 1.0, 0.0, 0.0])
    np.testing.assert_array_equal(np.asarray(e.metrics["termination/time_limit"]), 0.0)
