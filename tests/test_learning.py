"""The Brax options the configs pass and the networks' changes: the new flags' bad values in one line, the
observation clip, the retired options of old runs' configs; ``crane_mjx.diagnose``'s table from known events;
skrl's PPO on a tiny batch."""

import json
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import TINY
from test_train import ROOT, train_env

from crane_mjx.learn import checkpoint, train


@pytest.mark.parametrize(
    ("flags", "named"),
    [
        (["--learning-rate-schedule", "LINEAR"], "--learning-rate-schedule"),
        (["--desired-kl", "0"], "--desired-kl"),
        (["--clipping-epsilon-value", "-0.2"], "--clipping-epsilon-value"),
        (["--vf-loss-coefficient", "0"], "--vf-loss-coefficient"),
        (["--observation-clip", "-5"], "--observation-clip"),
    ],
)
def test_new_flags_bad_values_give_one_line(tmp_path, capsys, flags, named):
    assert train.main([*TINY, *flags, "--logdir", str(tmp_path / "r"), "--dry-run"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"error: {named}:"), err
    assert not (tmp_path / "r").exists()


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

    from crane_mjx.learn.networks import network_factory
    from crane_mjx.learn.ppo_config import NetworkConfig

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


def test_skrl_trainer_updates_on_a_tiny_batch_and_writes_a_run_the_tools_read(tmp_path):
    """skrl's PPO on our env (native physics, 8 envs, 40-step episodes): its updates ran (skrl's own losses
    logged), every evaluation ran on the fixed episodes, and the run directory reads like a Brax run's."""
    pytest.importorskip("skrl")
    from crane_mjx.learn import checkpoint, diagnose, skrl_ppo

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
    # config.json names what skrl trained by, not the preset's Brax settings it replaced
    trained = checkpoint.read_config(logdir).ppo
    assert (trained.network.activation, trained.network.init_noise_std, trained.network.observation_clip) == (
        "elu",
        1.0,
        5.0,
    )
    assert (trained.learning_rate, trained.unroll_length, trained.num_updates_per_batch) == (1e-4, 24, 8)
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


@pytest.mark.parametrize(
    ("run", "option"),
    [
        ("e2_paper_warmup2m", "ppo.critic_warmup_steps = 2048000"),
        ("e6_paper_gate_valnorm", "ppo.network.normalize_values = true"),
        ("e10_paper_privileged_clip5_hold20", "ppo.network.noise_hold_steps = 20"),
    ],
)
def test_a_run_trained_with_a_retired_option_is_refused_naming_it_and_reported_with_it(run, option):
    """The committed runs that used a retired option: loading (evaluate, resume, export) names the option and
    the commit that still has it; the diagnose report still reads the run, the option among its changes."""
    from crane_mjx.learn import diagnose
    from crane_mjx.learn.checkpoint import RETIRED_AFTER, CheckpointError

    logdir = ROOT / "experiments" / "learning" / run
    with pytest.raises(CheckpointError, match=f"trained with {option}, .* at commit {RETIRED_AFTER}"):
        checkpoint.read_config(logdir)
    key, value = option.split(" = ")
    assert f"{key.split('.')[-1]}={json.loads(value)}" in diagnose.setting(logdir)


def test_the_run_trained_with_the_episodes_parameters_in_its_critic_loads_again():
    """critic_episode_params was retired after da44537 and is an option again, with the same 23 values in the
    same place of the critic's input: e11's checkpoint restores into the networks its config builds."""
    from crane_mjx.learn import policy

    loaded = policy.load(ROOT / "experiments" / "learning" / "e11_paper_privileged_clip5_params", "latest")
    net = loaded.train_config.ppo.network
    assert net.critic_episode_params and net.privileged_critic and not net.critic_without_previous_action
    value_kernels = [leaf.shape for leaf in jax.tree.leaves(loaded.params[2]) if np.ndim(leaf) == 2]
    assert value_kernels[0] == (78 + 10 + 23, 256)
    assert loaded.fn(jnp.zeros((2, 78))).shape == (2, 7)


def test_a_config_with_the_retired_options_off_reads_as_todays(tmp_path):
    """A run written before the options were retired holds each at its "off" value: it loads unchanged."""
    from crane_mjx.learn.checkpoint import RETIRED_OPTIONS, config_to_dict, write_config
    from crane_mjx.learn.ppo_config import paper

    cfg = paper()
    write_config(tmp_path, cfg)
    data = json.loads((tmp_path / checkpoint.CONFIG_FILE).read_text())
    for dotted, off in RETIRED_OPTIONS.items():
        *parents, name = dotted.split(".")
        section = data
        for k in parents:
            section = section[k]
        section[name] = off
    (tmp_path / checkpoint.CONFIG_FILE).write_text(json.dumps(data))
    assert config_to_dict(checkpoint.read_config(tmp_path)) == config_to_dict(cfg)
