"""The PPO changes of ``crane_mjx.learn.losses`` and the Brax options the configs pass: the critic warm-up
trains the value network alone (the policy's parameters bit-identical through a real run), the run's
phases and their step accounting, and the new flags' bad values in one line."""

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
from crane_mjx.learn.ppo_config import trained_steps


def _tiny_batch(networks, params, normalizer, key, batch=4, steps=6):
    """A Brax transition batch [batch, steps] sampled from the policy, with rewards that depend on the action."""
    from brax.training import types

    k_obs, k_act = jax.random.split(key)
    obs = jax.random.normal(k_obs, (batch, steps + 1, 5))
    logits = networks.policy_network.apply(normalizer, params.policy, obs[:, :-1])
    dist = networks.parametric_action_distribution
    raw = dist.sample_no_postprocessing(logits, k_act)
    return types.Transition(
        observation=obs[:, :-1],
        action=raw,
        reward=jnp.sum(raw, axis=-1) + obs[:, :-1, 0],
        discount=jnp.ones((batch, steps)),
        next_observation=obs[:, 1:],
        extras={
            "state_extras": {"truncation": jnp.zeros((batch, steps))},
            "policy_extras": {
                "raw_action": raw,
                "log_prob": dist.log_prob(logits, raw),
                "distribution_params": logits,
            },
        },
    )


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

    def same(a, b):
        return all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))

    after = train_steps(warm)
    assert same(after.policy, params.policy) and not same(after.value, params.value)
    both = train_steps(ppo_losses.compute_ppo_loss)
    assert not same(both.policy, params.policy)  # the check above can fail: Brax's loss does move the policy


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
    ],
)
def test_new_flags_bad_values_give_one_line(tmp_path, capsys, flags, named):
    assert train.main([*TINY, *flags, "--logdir", str(tmp_path / "r"), "--dry-run"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"error: {named}:"), err
    assert not (tmp_path / "r").exists()


@pytest.mark.slow(seconds=120)
def test_critic_warmup_run_keeps_the_policy_bit_identical_then_trains_it(tmp_path):
    """A real tiny run (native physics) with a warm-up of 160 env steps: the checkpoint at its end holds the
    policy Brax initialised, bit for bit, and a trained value network; after it the policy trains; one
    history row per evaluation, the warm-up's last shared by both calls."""
    logdir = tmp_path / "run"
    args = [*TINY, "--backend", "native", "--num-timesteps", "480", "--num-evals", "4"]
    args += ["--critic-warmup-steps", "160", "--logdir", str(logdir)]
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
    (_, policy_480, _), _ = checkpoint.restore(logdir, 480, template)

    def same(a, b):
        return all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))

    assert same(policy_160, initial_policy)
    assert not same(value_160, initial_value)
    assert not same(policy_480, initial_policy)
