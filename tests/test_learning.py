"""The PPO changes of ``crane_mjx.learn.losses`` and the Brax options the configs pass: the critic warm-up
trains the value network alone (the policy's parameters bit-identical through a real run), the run's phases and
their step accounting, value normalisation's statistics and de-normalisation, the new flags' bad values in one
line; ``crane_mjx.diagnose``'s table from known events; skrl's PPO on a tiny batch."""

import dataclasses
import json
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import TINY
from test_train import ROOT, train_env

from crane_mjx.learn import checkpoint, losses, train
from crane_mjx.learn.ppo_config import RETURN_KEY, trained_steps


def _same(a, b) -> bool:
    """Two parameter trees equal bit for bit."""
    return all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))


def _tiny_batch(networks, params, normalizer, key, batch=4, steps=6, constant_entries=None):
    """A Brax transition batch [batch, steps] sampled from the policy, with rewards that depend on the action;
    with ``constant_entries`` ({key: value}) a dict observation, 'state' plus those entries."""
    from brax.training import types

    k_obs, k_act = jax.random.split(key)
    obs = jax.random.normal(k_obs, (batch, steps + 1, 5))
    if constant_entries is not None:
        obs = {"state": obs, **{k: jnp.full((batch, steps + 1, 1), v) for k, v in constant_entries.items()}}
    first, rest = (jax.tree.map(lambda x, s=s: x[:, s], obs) for s in (slice(None, -1), slice(1, None)))
    logits = networks.policy_network.apply(normalizer, params.policy, first)
    dist = networks.parametric_action_distribution
    raw = dist.sample_no_postprocessing(logits, k_act)
    return types.Transition(
        observation=first,
        action=raw,
        reward=jnp.sum(raw, axis=-1) + jax.tree.leaves(first)[-1][..., 0],
        discount=jnp.ones((batch, steps)),
        next_observation=rest,
        extras={
            "state_extras": {"truncation": jnp.zeros((batch, steps))},
            "policy_extras": {
                "raw_action": raw,
                "log_prob": dist.log_prob(logits, raw),
                "distribution_params": logits,
            },
        },
    )


@pytest.mark.slow(seconds=20)
def test_value_only_loss_has_zero_policy_gradient_and_leaves_the_policy_unchanged_under_adam():
    """The warm-up's loss: exactly zero gradient for every policy parameter, a non-zero one for the value
    network, the value loss reported as the total; 20 clipped-Adam steps leave the policy bit-identical
    and move the value network, where Brax's own loss moves both."""
    import optax
    from brax.training.acme import running_statistics, specs
    from brax.training.agents.ppo import losses as ppo_losses
    from brax.training.agents.ppo import networks as ppo_networks

    networks = ppo_networks.make_ppo_networks(5, 2, distribution_type="normal", noise_std_type="scalar")
    k_pol, k_val, k_data = jax.random.split(jax.random.PRNGKey(3), 3)
    params = ppo_losses.PPONetworkParams(
        policy=networks.policy_network.init(k_pol), value=networks.value_network.init(k_val)
    )
    normalizer = running_statistics.init_state(specs.Array((5,), jnp.dtype("float32")))
    data = _tiny_batch(networks, params, normalizer, k_data)
    kw = dict(ppo_network=networks, discounting=0.99, reward_scaling=1.0, clipping_epsilon=0.2, entropy_cost=1e-3)

    warm = losses.value_only_loss(ppo_losses.compute_ppo_loss)
    (total, metrics), grads = jax.value_and_grad(lambda p: warm(p, normalizer, data, k_data, **kw), has_aux=True)(
        params
    )
    assert all(np.all(np.asarray(g) == 0.0) for g in jax.tree.leaves(grads.policy))
    assert any(np.any(np.asarray(g) != 0.0) for g in jax.tree.leaves(grads.value))
    assert float(total) == float(metrics["v_loss"]) == float(metrics["total_loss"]) > 0

    def train_steps(loss_fn):
        optimizer = optax.chain(optax.clip_by_global_norm(1.0), optax.adam(1e-2))

        def step(carry, _):
            p, state = carry
            g = jax.grad(lambda q: loss_fn(q, normalizer, data, k_data, **kw)[0])(p)
            updates, state = optimizer.update(g, state)
            return (optax.apply_updates(p, updates), state), None

        (p, _), _ = jax.jit(lambda c: jax.lax.scan(step, c, None, length=20))((params, optimizer.init(params)))
        return p

    after = train_steps(warm)
    assert _same(after.policy, params.policy) and not _same(after.value, params.value)
    both = train_steps(ppo_losses.compute_ppo_loss)
    assert not _same(both.policy, params.policy)  # the check above can fail: Brax's loss does move the policy


def test_installed_swaps_brax_loss_for_the_block_only():
    from brax.training.agents.ppo import losses as ppo_losses

    original = ppo_losses.compute_ppo_loss
    with losses.installed(value_only=True):
        assert ppo_losses.compute_ppo_loss is not original
    assert ppo_losses.compute_ppo_loss is original
    with pytest.raises(RuntimeError), losses.installed(value_only=True):
        raise RuntimeError
    assert ppo_losses.compute_ppo_loss is original
    with losses.installed(value_only=False):
        assert ppo_losses.compute_ppo_loss is original


def test_warmup_phases_and_their_steps(tmp_path):
    """A run with a warm-up is two ppo.train calls (value only, then both) at the run's evaluation interval;
    a resume after the warm-up is one; Brax's rounding of a call's steps is what trained_steps says."""
    args = train.parse_args([*TINY, "--num-timesteps", "800", "--num-evals", "6", "--logdir", str(tmp_path / "r")])
    plan = train.prepare(args)
    assert plan.phases() == [(800, False)]
    args.ppo_critic_warmup_steps = 320
    plan = train.prepare(args)
    assert plan.phases() == [(320, True), (800, False)]
    first, second = plan.brax_kwargs(0, 320), plan.brax_kwargs(320, 800)
    assert (first["num_timesteps"], first["num_evals"]) == (320, 3)  # evaluations at 0, 160, 320
    assert (second["num_timesteps"], second["num_evals"], second["seed"]) == (480, 4, 320)
    assert trained_steps(first) == 320 and trained_steps({**first, "num_timesteps": 330}) == 480
    assert "value-only updates (critic warm-up) to step 320" in plan.describe()
    resumed = train.RunPlan(cfg=plan.cfg, logdir=plan.logdir, offset=480, resume=True)
    assert resumed.phases() == [(800, False)]


@pytest.mark.parametrize(
    ("flags", "named"),
    [
        (["--critic-warmup-steps", "-1"], "--critic-warmup-steps"),
        (["--learning-rate-schedule", "LINEAR"], "--learning-rate-schedule"),
        (["--desired-kl", "0"], "--desired-kl"),
        (["--clipping-epsilon-value", "-0.2"], "--clipping-epsilon-value"),
        (["--vf-loss-coefficient", "0"], "--vf-loss-coefficient"),
        (["--mean-clip-scale", "0"], "--mean-clip-scale"),
        (["--observation-clip", "-5"], "--observation-clip"),
    ],
)
def test_new_flags_bad_values_give_one_line(tmp_path, capsys, flags, named):
    assert train.main([*TINY, *flags, "--logdir", str(tmp_path / "r"), "--dry-run"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"error: {named}:"), err
    assert not (tmp_path / "r").exists()


@pytest.mark.slow(seconds=70)
def test_critic_warmup_run_keeps_the_policy_bit_identical_then_trains_it(tmp_path):
    """A real tiny run (native physics, normalised values) with a warm-up of 160 env steps: the checkpoint
    at its end holds the policy Brax initialised, bit for bit, and a trained value network; after it the
    policy trains; one history row per evaluation, the warm-up's last shared by both calls; the normaliser
    kept the discounted return's statistics."""
    logdir = tmp_path / "run"
    args = [*TINY, "--backend", "native", "--num-timesteps", "480", "--num-evals", "4"]
    args += ["--critic-warmup-steps", "160", "--normalize-values", "true", "--logdir", str(logdir)]
    cmd = ["timeout", "600", sys.executable, "-m", "crane_mjx.train", *args]
    done = subprocess.run(cmd, cwd=ROOT, env=train_env(), capture_output=True, text=True, timeout=660)
    assert done.returncode == 0, (done.stdout + done.stderr)[-3000:]
    history = json.loads((logdir / "train_summary.json").read_text())["history"]
    assert [h["step"] for h in history] == [0, 160, 320, 480]
    assert checkpoint.complete_steps(logdir) == [160, 320, 480]

    from crane_mjx.learn.policy import build_networks, param_template

    cfg = checkpoint.read_config(logdir)
    networks = build_networks(cfg)
    template = param_template(networks, cfg.ppo.network)
    # Brax's initialisation for seed 0 (brax.training.agents.ppo.train: PRNGKey(seed) -> global key -> policy)
    global_key, _ = jax.random.split(jax.random.PRNGKey(cfg.ppo.seed))
    key_policy, key_value = jax.random.split(global_key)
    initial_policy = networks.policy_network.init(key_policy)
    initial_value = networks.value_network.init(key_value)
    (_, policy_160, value_160), _ = checkpoint.restore(logdir, 160, template)
    (normalizer, _, _), _ = checkpoint.restore(logdir, 320, template)
    assert float(normalizer.std[RETURN_KEY][0]) > 0.0 and float(normalizer.std[RETURN_KEY][0]) != 1.0
    (_, policy_480, _), _ = checkpoint.restore(logdir, 480, template)

    assert _same(policy_160, initial_policy)
    assert not _same(value_160, initial_value)
    assert not _same(policy_480, initial_policy)


def test_diagnose_reads_a_runs_events_into_the_learning_table(tmp_path, capsys):
    """The table's numbers from known scalars: vz = episode sum / acting steps in mm/s, the value RMSE in
    reward units from Brax's v_loss, training episodes taken from the last log at or before an evaluation,
    a resumed run's repeated step keeping its later value."""
    from tensorboardX import SummaryWriter

    from crane_mjx.learn import diagnose, flags

    run = tmp_path / "run"
    cfg = flags.build_config(train.parse_args([*TINY, "--reward-scaling", "0.01"]))
    checkpoint.write_config(run, cfg)
    first = SummaryWriter(str(run / "tb"), filename_suffix=".a")
    first.add_scalar(diagnose.SUCCESS, 0.5, 0)
    first.add_scalar(diagnose.SUCCESS, 0.1, 100)  # overwritten by the resumed process below
    first.close()
    later = SummaryWriter(str(run / "tb"), filename_suffix=".b")
    later.add_scalar(diagnose.SUCCESS, 0.75, 100)
    later.add_scalar("eval/episode_residual_tcp_vz", -0.5, 100)  # m/s summed over 250 acting steps
    later.add_scalar("eval/episode_residual_applied", 250.0, 100)
    later.add_scalar("training/v_loss", 0.25 * 16.0, 100)  # 0.5 x vf 0.5 x mean squared error 16 (scaled units)
    later.add_scalar("train_episode/sum_reward", 42.0, 60)
    later.add_scalar("train_episode/sum_reward", 99.0, 140)  # after the evaluation: not its row's
    later.close()
    rows = diagnose.learning_rows(run)
    assert [r["step"] for r in rows] == [0, 100] and rows[1]["success"] == 75.0
    assert rows[1]["eval_vz_mm_s"] == pytest.approx(-2.0)
    assert rows[1]["value_rmse"] == pytest.approx(4.0 / 0.01)
    assert rows[1]["train_return"] == 42.0 and rows[0]["eval_vz_mm_s"] is None
    assert diagnose.main([str(run), "--markdown", str(tmp_path / "t.md")]) == 0
    out = capsys.readouterr().out
    assert "| 100 | 75.0 | -2.0 |" in out and "| walks down |" not in out and "| learns |" in out
    assert "| 75.0 (0.0M) |" in out  # the best evaluation and its step
    assert "brax: " in out and "reward_scaling=0.01" in out and "num_envs=8" in out  # against the paper_plain preset

    def row(success, vz):
        return {"success": success, "eval_vz_mm_s": vz}

    assert diagnose.verdict([row(77.0, None), row(70.0, -4.0)]) == "walks down"
    assert diagnose.verdict([row(77.0, None), row(70.0, +1.0)]) == "flat"  # falling without walking down
    assert diagnose.verdict([row(77.0, None), row(81.0, +5.0)]) == "learns"
    assert diagnose.main([str(tmp_path / "nothing")]) == 2
    assert capsys.readouterr().err.startswith("error: ")


def test_observation_clip_clips_the_normalised_observation_of_both_networks_only_when_set():
    """With observation_clip c both networks read the normalised observation clipped to [-c, c] (every entry
    of a dict observation); without it, Brax's unclipped normalisation."""
    from brax.training.acme import running_statistics, specs

    from crane_mjx.learn.ppo_config import NetworkConfig, network_factory

    size = {"state": (5,), "privileged_state": (7,)}
    spec = {k: specs.Array(v, jnp.dtype("float32")) for k, v in size.items()}
    normalizer = running_statistics.init_state(spec)
    calm = {k: jax.random.normal(jax.random.PRNGKey(i), (64, v[0])) for i, (k, v) in enumerate(size.items())}
    normalizer = running_statistics.update(normalizer, calm)
    # one feature far outside what the normaliser has seen (the container lifting after a resting start)
    wild = {k: v[:4].at[:, 0].set(1e4) for k, v in calm.items()}

    def build(clip):
        net = NetworkConfig(policy_hidden=(8,), value_hidden=(8,), privileged_critic=True, observation_clip=clip)
        return network_factory(net)(size, 2, preprocess_observations_fn=running_statistics.normalize)

    clipped, plain = build(2.0), build(None)
    params = (clipped.policy_network.init(jax.random.PRNGKey(5)), clipped.value_network.init(jax.random.PRNGKey(6)))
    normalised = running_statistics.normalize(wild, normalizer)
    assert float(jnp.max(jnp.abs(normalised["privileged_state"]))) > 1e3
    by_hand = jax.tree.map(lambda x: jnp.clip(x, -2.0, 2.0), normalised)
    # normalising by mean 0, std 1 is the identity: feeds by_hand as it is
    unit = normalizer.replace(
        mean=jax.tree.map(jnp.zeros_like, normalizer.mean), std=jax.tree.map(jnp.ones_like, normalizer.std)
    )
    for net, p in ((clipped.policy_network, params[0]), (clipped.value_network, params[1])):
        np.testing.assert_allclose(
            np.asarray(net.apply(normalizer, p, wild)), np.asarray(net.apply(unit, p, by_hand)), rtol=1e-6, atol=1e-6
        )
    # without the clip the wild feature reaches the critic (its output differs from the clipped one)
    v_plain = plain.value_network.apply(normalizer, params[1], wild)
    v_clipped = clipped.value_network.apply(normalizer, params[1], wild)
    assert float(jnp.max(jnp.abs(v_plain - v_clipped))) > 1e-3


def test_held_noise_policy_samples_mean_plus_std_times_the_observed_noise_with_the_gaussian_log_prob():
    """noise_hold_steps > 1: Brax's stochastic policy returns mean + std x obs['exploration_noise'] (whatever its
    key), and the log-probability and the deterministic action are those of the plain Gaussian policy."""
    from brax.training.acme import running_statistics, specs

    from crane_mjx.learn._brax import ppo_networks
    from crane_mjx.learn.ppo_config import NOISE_KEY, NetworkConfig, network_factory

    size = {"state": (5,), NOISE_KEY: (7,)}
    spec = {k: specs.Array(v, jnp.dtype("float32")) for k, v in size.items()}
    normalizer = running_statistics.init_state(spec)
    net = NetworkConfig(policy_hidden=(8,), value_hidden=(8,), zero_init_mean=False, noise_hold_steps=3)
    held = network_factory(net)(size, 3, preprocess_observations_fn=running_statistics.normalize)
    plain = network_factory(dataclasses.replace(net, noise_hold_steps=1))(
        {"state": (5,)}, 3, preprocess_observations_fn=running_statistics.normalize
    )
    policy_params = held.policy_network.init(jax.random.PRNGKey(0))
    obs = {
        "state": jax.random.normal(jax.random.PRNGKey(1), (4, 5)),
        NOISE_KEY: jax.random.normal(jax.random.PRNGKey(2), (4, 7)),
    }
    params = (normalizer, policy_params)
    act = ppo_networks.make_inference_fn(held)(params, deterministic=False)
    a1, extras = act(obs, jax.random.PRNGKey(3))
    a2, _ = act(obs, jax.random.PRNGKey(4))
    loc, std = plain.policy_network.apply(normalizer, policy_params, {"state": obs["state"]})
    np.testing.assert_allclose(np.asarray(a1), np.asarray(loc + std * obs[NOISE_KEY][:, :3]), rtol=1e-6)
    np.testing.assert_array_equal(np.asarray(a1), np.asarray(a2))  # the key plays no part
    gaussian = plain.parametric_action_distribution.log_prob((loc, std), a1)
    np.testing.assert_allclose(np.asarray(extras["log_prob"]), np.asarray(gaussian), rtol=1e-6)
    mode = ppo_networks.make_inference_fn(held)(params, deterministic=True)(obs, jax.random.PRNGKey(3))[0]
    np.testing.assert_allclose(np.asarray(mode), np.asarray(loc), rtol=1e-6)


def test_value_normalisation_denormalises_with_the_return_statistics_and_standardises_the_loss():
    """V = scale x (mean + std x v) with the normaliser's discounted-return statistics and no gradient
    through them; the minimised value loss is Brax's over (scale x std)^2; the normaliser keeps the return's
    mean and std from the observations."""
    from brax.training.acme import running_statistics, specs
    from brax.training.agents.ppo import losses as ppo_losses

    from crane_mjx.learn.ppo_config import NetworkConfig, network_factory

    net = NetworkConfig(policy_hidden=(8,), value_hidden=(8,), normalize_values=True)
    plain = network_factory(NetworkConfig(policy_hidden=(8,), value_hidden=(8,)), 0.01)
    size = {"state": (5,), RETURN_KEY: (1,)}
    spec = {k: specs.Array(v, jnp.dtype("float32")) for k, v in size.items()}
    normalizer = running_statistics.init_state(spec)
    returns = jnp.array([100.0, 300.0, 500.0, 700.0])  # mean 400, std sqrt(50000)
    obs = {"state": jax.random.normal(jax.random.PRNGKey(1), (4, 5)), RETURN_KEY: returns[:, None]}
    normalizer = running_statistics.update(normalizer, obs)
    np.testing.assert_allclose(np.asarray(normalizer.mean[RETURN_KEY]), [400.0], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(normalizer.std[RETURN_KEY]), [np.sqrt(50000.0)], rtol=1e-5)

    def preprocess(x, p):
        return running_statistics.normalize(x, p)

    normalized = network_factory(net, 0.01)(size, 2, preprocess_observations_fn=preprocess)
    reference = plain(size, 2, preprocess_observations_fn=preprocess)
    value_params = normalized.value_network.init(jax.random.PRNGKey(2))
    v = reference.value_network.apply(normalizer, value_params, obs)
    V = normalized.value_network.apply(normalizer, value_params, obs)
    np.testing.assert_allclose(np.asarray(V), 0.01 * (400.0 + np.sqrt(50000.0) * np.asarray(v)), rtol=1e-5)

    def value_sum(mean, std):
        stats = normalizer.replace(mean={**normalizer.mean, RETURN_KEY: mean}, std={**normalizer.std, RETURN_KEY: std})
        return jnp.sum(normalized.value_network.apply(stats, value_params, obs))

    d_mean, d_std = jax.grad(value_sum, argnums=(0, 1))(normalizer.mean[RETURN_KEY], normalizer.std[RETURN_KEY])
    assert float(jnp.abs(d_mean).sum() + jnp.abs(d_std).sum()) == 0.0  # constants, not parameters

    params = ppo_losses.PPONetworkParams(
        policy=normalized.policy_network.init(jax.random.PRNGKey(3)), value=value_params
    )
    key = jax.random.PRNGKey(4)
    data = _tiny_batch(normalized, params, normalizer, key, constant_entries={RETURN_KEY: 400.0})
    kw = dict(ppo_network=normalized, discounting=0.99, reward_scaling=0.01, clipping_epsilon=0.2)
    total, metrics = losses.changed_loss(ppo_losses.compute_ppo_loss, value_only=False, normalize_values=True)(
        params, normalizer, data, key, **kw
    )
    scale = 0.01 * np.sqrt(50000.0)
    np.testing.assert_allclose(float(metrics["v_loss_normalized"]), float(metrics["v_loss"]) / scale**2, rtol=1e-5)
    expected = metrics["policy_loss"] + metrics["entropy_loss"] + metrics["v_loss_normalized"]
    np.testing.assert_allclose(float(total), float(expected), rtol=1e-6)


@pytest.mark.slow(seconds=30)
def test_skrl_trainer_updates_on_a_tiny_batch_and_writes_a_run_the_tools_read(tmp_path):
    """skrl's PPO on our env (native physics, 8 envs, 40-step episodes): its updates ran (skrl's own losses
    logged), every evaluation ran on the fixed episodes, and the run directory reads like a Brax run's."""
    pytest.importorskip("skrl")
    from crane_mjx.learn import diagnose, skrl_ppo

    logdir = tmp_path / "skrl"
    args = ["--logdir", str(logdir), "--preset", "smoke", "--num-envs", "8", "--num-eval-envs", "8"]
    args += ["--num-timesteps", "1600", "--num-evals", "3", "--set", "termination.episode_steps=40", "--no-progress"]
    # a subprocess, as the Brax trainings of these tests (conftest.subprocess_env: compiled at level 0)
    cmd = ["timeout", "600", sys.executable, "-m", "crane_mjx.skrl_ppo", *args]
    done = subprocess.run(cmd, cwd=ROOT, env=train_env(), capture_output=True, text=True, timeout=660)
    assert done.returncode == 0, (done.stdout + done.stderr)[-3000:]
    history = json.loads((logdir / "train_summary.json").read_text())["history"]
    assert [h["step"] for h in history] == [0, 800, 1600]
    assert all(0.0 <= h["success"] <= 1.0 for h in history)
    skrl_logs = diagnose.read_scalars(logdir / "skrl")
    assert len(skrl_logs["Loss / Policy loss"]) >= 2 and len(skrl_logs["Loss / Value loss"]) >= 2
    rows = diagnose.learning_rows(logdir)
    assert [r["step"] for r in rows] == [0, 800, 1600] and rows[-1]["policy_std"] is not None
    cfg = json.loads((logdir / "skrl_config.json").read_text())
    assert (
        cfg["agent"]["learning_rate_scheduler"] == "KLAdaptiveLR" and cfg["models"]["policy"]["initial_log_std"] == 0.0
    )
    assert skrl_ppo.main(args) == 2  # the directory holds a run now: one line, no second run


def test_skrl_trainer_refuses_what_it_does_not_run(tmp_path, capsys):
    from crane_mjx.learn import skrl_ppo

    base = ["--logdir", str(tmp_path / "r"), "--preset", "cpu_tcp_1s"]
    assert skrl_ppo.main(base) == 2
    assert "residual.hold_steps must be 1" in capsys.readouterr().err
    assert skrl_ppo.main(["--logdir", str(tmp_path / "r"), "--num-envs", "0"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "num_envs" in err


def test_skrl_policy_starts_at_the_zero_residual():
    from crane_mjx.learn.skrl_ppo import zero_output_layer

    layer = {"kernel": jnp.ones((4, 2)), "bias": jnp.ones(2)}
    params = {"params": {"log_std_parameter": jnp.zeros(2), "net_container": {"layers_0": layer, "layers_10": layer}}}
    out = zero_output_layer(params)["params"]
    assert float(jnp.abs(out["net_container"]["layers_10"]["kernel"]).sum()) == 0.0
    assert float(jnp.abs(out["net_container"]["layers_10"]["bias"]).sum()) == 0.0
    assert float(out["net_container"]["layers_0"]["kernel"].sum()) == 8.0  # the hidden layers keep their draw


def test_policy_io_describes_every_observation_element_in_the_envs_order():
    """78 entries with unique names whose blocks are the env's LAYOUT, newest sample first, SI units by joint
    type; the action's scales are the config's; a TCP residual names its 3 outputs and leaves 4 zeros."""
    from crane_mjx.learn import policy_io
    from crane_mjx.learn.ppo_config import cpu_tcp_1s, paper
    from crane_mjx.sim.observations import LAYOUT

    desc = policy_io.describe(paper(), step=5, commit="abc")
    obs = desc["observation"]
    assert [e["index"] for e in obs] == list(range(78)) and len({e["name"] for e in obs}) == 78
    for block, (lo, hi) in LAYOUT.items():
        assert all(e["name"].startswith(block) for e in obs[lo:hi]), block
    assert obs[0]["name"] == "crane_q[slew]@t-0" and obs[7]["name"] == "crane_q[slew]@t-1"
    assert obs[3]["unit"] == "m" and obs[0]["unit"] == "rad" and obs[24]["unit"] == "m/s"
    assert obs[56]["name"] == "ref_rel[z]@t-0" and obs[56]["unit"] == "m"
    assert [a["scale"] for a in desc["action"]] == list(paper().env.residual.scale)
    assert desc["residual_segments"] == ["B (insertion)"] and desc["decision_every_control_steps"] == 1
    tcp = policy_io.describe(cpu_tcp_1s())
    assert tcp["action_size"] == 3 and [a["name"] for a in tcp["action"]] == ["v_x", "v_y", "v_z"]
    assert tcp["observation"][71]["name"] == "prev_action[vx]" and "unused" in tcp["observation"][77]["name"]
    assert tcp["decision_every_control_steps"] == 50 and "held" in tcp["hold_note"]
    md = policy_io.to_markdown(desc)
    assert md.count("\n| ") == 78 + 7 + 2  # every element a row, plus the two tables' header rows
