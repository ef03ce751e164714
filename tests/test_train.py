"""Training: tiny CPU PPO runs write checkpoints the loader restores bit-for-bit; resume continues;
the networks have the stated sizes; consecutive episodes of one env differ (true auto-reset); evaluation
episodes are fixed and end once; held actions repeat exactly k control steps; the gated policy has no
gradient where the residual does not act, and its gate matches where the env applies the residual."""

import dataclasses
import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import TINY, subprocess_env

from crane_mjx import provenance
from crane_mjx.learn import checkpoint
from crane_mjx.learn.ppo_config import NetworkConfig, TrainConfig, smoke
from crane_mjx.learn.wrappers import ResamplingAutoReset

ROOT = pathlib.Path(__file__).resolve().parent.parent


def train_env(log_compiles: bool = False) -> dict:
    """The environment of a training subprocess (conftest.subprocess_env), and with ``log_compiles`` JAX
    logging every lowering to stderr ("Compiling jit(<name>) with global shapes ...")."""
    env = subprocess_env()
    if log_compiles:
        env["JAX_LOG_COMPILES"] = "1"
    return env


def run_train(*args, log_compiles=False):
    env = train_env(log_compiles)
    return subprocess.run(
        ["timeout", "900", sys.executable, "-m", "crane_mjx.train", *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
    )


def evaluator_lowerings(stderr: str) -> int:
    """How often a training process lowered (and compiled, or loaded) brax's evaluation program."""
    return stderr.count("Compiling jit(generate_eval_unroll)")


@pytest.mark.slow(seconds=20)
def test_training_wrapper_restarts_with_new_draws_and_holds_actions():
    """One training wrapper (privileged critic and gated policy: dict observation; residual.hold_steps = 2;
    5-step episodes) checked for three things, so that one compiled program serves them all:

    * Brax/Playground auto-reset would restore a cached first state; ours draws a new episode: consecutive
      episodes of one env differ in container pose and mass;
    * the env holds an action between decisions, and one wrapper step is two control steps with the sums of
      their rewards and metrics;
    * an episode ending inside a wrapper step (control step 5) stops there."""
    from crane_mjx.fields import replace
    from crane_mjx.sim.env import PRIVILEGED_FEATURES, CraneLiftEnv

    # the native engine: the wrapper's bookkeeping is the point, not MJX (which compiles for minutes)
    cfg = replace(smoke().env, backend="native", **{"termination.episode_steps": 5, "residual.hold_steps": 2})
    env = CraneLiftEnv(cfg)
    network = NetworkConfig(privileged_critic=True, gate_policy=True)
    wrapped = ResamplingAutoReset(env, network=network)
    assert wrapped.action_repeat == 2
    state = jax.jit(wrapped.reset)(jax.random.split(jax.random.PRNGKey(0), 2))
    step = jax.jit(wrapped.step)
    # the policy's part is the paper's 78 values; the critic's adds the container state
    obs, priv = np.asarray(state.obs["state"]), np.asarray(state.obs["privileged_state"])
    assert obs.shape == (2, 78) and priv.shape == (2, 78 + len(PRIVILEGED_FEATURES))
    assert priv.shape[1:] == wrapped.observation_size["privileged_state"]
    np.testing.assert_array_equal(priv[:, :78], obs)
    np.testing.assert_array_equal(np.asarray(state.obs["residual_active"]), 0.0)  # segment A: no residual
    feat = dict(zip(PRIVILEGED_FEATURES, priv[:, 78:].T))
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


def test_privileged_critic_networks_and_policy_without_its_inputs():
    import dataclasses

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
    # without the previous action (7 fewer inputs), with and without the container state
    for privileged, without_action, inputs in ((False, True, 71), (True, True, 71 + 10)):
        net = dataclasses.replace(
            cfg.ppo.network, privileged_critic=privileged, critic_without_previous_action=without_action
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
    import dataclasses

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


def test_zero_initialised_residual_mean():
    from crane_mjx.learn.policy import build_networks, inference_fn, param_template

    nets = build_networks(TrainConfig())
    params = param_template(nets)
    act = inference_fn(nets, params)
    obs = jax.random.normal(jax.random.PRNGKey(0), (16, 78)) * 3.0
    np.testing.assert_allclose(np.asarray(act(obs)), 0.0, atol=1e-6)


# The training CLI, run with Python's own Ctrl-C handler in place.  A suite started as a background job of a
# non-interactive shell (``bash .ci/run &``) runs with SIGINT ignored, which its children inherit; Python keeps an
# ignored SIGINT ignored, and the training, rightly, does not take over a signal its caller ignores.  (Setting
# it in a preexec_fn instead would fork a multithreaded JAX process.)
TRAIN_WITH_CTRL_C = (
    "import runpy, signal; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "runpy.run_module('crane_mjx.train', run_name='__main__', alter_sys=True)"
)


def start_train(*args, log: pathlib.Path, log_compiles: bool = False) -> subprocess.Popen:
    """A training process of its own group (python itself, not under `timeout`, whose child a signal to it
    would leave running) that takes Ctrl-C as from a user's shell, its output in ``log``."""
    env = train_env(log_compiles)
    with open(log, "w") as out:
        return subprocess.Popen(
            [sys.executable, "-c", TRAIN_WITH_CTRL_C, *args],
            stdout=out,
            stderr=subprocess.STDOUT,
            cwd=ROOT,
            env=env,
            start_new_session=True,
        )


def wait_for(condition, proc: subprocess.Popen, log: pathlib.Path, what: str, timeout_s: float = 800) -> None:
    """Poll ``condition`` every 2 ms while ``proc`` runs; fail, with its output, if it ends or times out first."""
    deadline = time.time() + timeout_s
    while not condition():
        if proc.poll() is not None or time.time() > deadline:
            os.killpg(proc.pid, signal.SIGKILL)
            pytest.fail(f"{what}: the training ended or stalled first\n{log.read_text()[-3000:]}")
        time.sleep(0.002)


def checkpoint_folders(logdir: pathlib.Path) -> list[int]:
    """Every checkpoint folder that exists, complete or still being written."""
    folder = checkpoint.checkpoint_dir(logdir)
    return sorted(int(p.name) for p in folder.iterdir() if p.name.isdigit()) if folder.is_dir() else []


# Three processes, one after the other, on the native engine (each compiles for about half a minute at
# level 0, where MJX takes several): a Ctrl-C, a kill -9, and the resume that ends the run
@pytest.mark.slow(seconds=100)
@pytest.mark.timeout(1800)
def test_training_lifecycle_ctrl_c_kill_9_resume_restore_export(tmp_path):
    """A tiny training run through everything a run can go through:

    1. SIGINT (Ctrl-C) after its first checkpoint: it stops at the following evaluation with exit 130, the
       message and no traceback, its summary saying where it stopped;
    2. ``--resume``, killed with SIGKILL when its next checkpoint folder appears (complete or not): every file
       on disk stays whole, the complete checkpoints stay;
    3. ``--resume --num-timesteps`` extending the run: continues from the last complete checkpoint at the
       run's own evaluation interval, one evaluation program, no compilation after its first training epoch,
       the history in order without repeats;

    then the loader restores the saved parameters bit for bit, the rollout and evaluation CLIs run the policy
    under the physics it was trained with, and the exported folder loads the same parameters."""
    from crane_mjx.learn import interrupt

    logdir = tmp_path / "run"
    args = [*TINY, "--backend", "native", "--num-timesteps", "1600", "--num-evals", "5", "--logdir", str(logdir)]

    # 1. Ctrl-C
    log = tmp_path / "1_ctrl_c.log"
    proc = start_train(*args, log=log)
    wait_for(lambda: checkpoint.complete_steps(logdir), proc, log, "first checkpoint")
    os.killpg(proc.pid, signal.SIGINT)
    try:
        proc.wait(timeout=300)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail("the training did not stop within 300 s of SIGINT")
    out = log.read_text()
    assert proc.returncode == 130, out[-3000:]
    assert interrupt.FIRST_MESSAGE in out and "Traceback" not in out, out[-3000:]
    summary = json.loads((logdir / "train_summary.json").read_text())
    assert summary["stopped_early"].startswith("interrupted (Ctrl-C) after the evaluation at step")
    assert summary["env_steps"] < 1600 and checkpoint.complete_steps(logdir)[-1] == summary["env_steps"]
    assert summary["processes"] == 1 and summary["devices"] == 1
    assert summary["git_commit"] == provenance.git_commit() and summary["environment"]["cpu"] == provenance.cpu_model()
    # Brax evaluates at step 0 before handing out parameters: checkpoints at every later evaluation
    assert (logdir / "config.json").is_file() and (logdir / "checkpoints" / "best.json").is_file()
    assert (logdir / "training_curve.png").is_file() and len(list((logdir / "tb").iterdir())) == 1
    meta = json.loads((logdir / "checkpoints" / "400" / "meta.json").read_text())
    for key in ("eval/episode_success_at_done", "eval/episode_reward/tube", "eval/episode_termination/time_limit"):
        assert key in meta["metrics"], key

    # 2. kill -9 while the resumed run works on (or writes) its next checkpoint
    before_kill = checkpoint.complete_steps(logdir)
    log = tmp_path / "2_kill_9.log"
    proc = start_train("--resume", "--logdir", str(logdir), "--no-progress", log=log)
    wait_for(lambda: checkpoint_folders(logdir)[-1] > before_kill[-1], proc, log, "next checkpoint folder")
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=60)
    steps = checkpoint.complete_steps(logdir)
    assert steps[: len(before_kill)] == before_kill
    for path in [
        logdir / "config.json",
        logdir / "train_summary.json",
        checkpoint.checkpoint_dir(logdir) / "best.json",
        *(checkpoint.checkpoint_dir(logdir) / str(s) / "meta.json" for s in steps),
    ]:
        json.loads(path.read_text())  # whole: written atomically

    # 3. resume to the end, extended by two evaluation intervals (400 steps each): at least two evaluations
    # in this process, whichever evaluation the first two processes stopped at
    log = tmp_path / "3_resume.log"
    proc = start_train(
        "--resume", "--logdir", str(logdir), "--num-timesteps", "2400", "--no-progress", log=log, log_compiles=True
    )
    assert proc.wait(timeout=900) == 0, log.read_text()[-3000:]
    out = log.read_text()
    assert f"resuming {logdir} from step {steps[-1]:,d}" in out
    # three or more evaluations, one evaluation program: its second call used to compile it again (_compat)
    assert evaluator_lowerings(out) == 1
    final = checkpoint.complete_steps(logdir)
    assert final[: len(steps)] == steps and final[-1] == 2400
    assert set(final) - set(steps) == set(range(steps[-1] + 400, 2401, 400))  # the run's own interval
    ppo_cfg = json.loads((logdir / "config.json").read_text())["ppo"]
    assert (ppo_cfg["num_timesteps"], ppo_cfg["num_evals"]) == (2400, 7)
    train_summary = json.loads((logdir / "train_summary.json").read_text())
    history = train_summary["history"]
    assert [h["step"] for h in history] == sorted({h["step"] for h in history})  # no step twice, in order
    assert history[-1]["step"] == 2400 and train_summary["stopped_early"] is None
    assert train_summary["time_to_train"]["evaluations"] == len(history)  # crane_mjx.curves on the whole run
    walls = [h["wall_time_s"] for h in history]
    assert walls == sorted(walls)  # the wall-clock adds up across the processes
    # no jit cache miss once the training epoch and the evaluator exist: every row after this process's
    # first training epoch counts 0 compilations (the second epoch recompiled the whole epoch before _compat
    # placed the initial state as the training pmap does)
    new_rows = [h for h in history if h["step"] > steps[-1]]
    assert len(new_rows) >= 2 and [h["compilations"] for h in new_rows[1:]] == [0] * (len(new_rows) - 1), history
    # the training envs' own episodes (exploring policy) are summarised beside each evaluation
    assert all(h["train_success"] is not None and 0.0 <= h["train_success"] <= 1.0 for h in history[1:])
    assert checkpoint.best_step(logdir) in final

    # the loader restores the saved parameters bit for bit
    import orbax.checkpoint as ocp

    from crane_mjx.learn import export, policy

    pi = policy.load(logdir, which="2400")
    raw = ocp.StandardCheckpointer().restore((logdir / "checkpoints" / "2400" / "params").absolute())
    saved = jax.tree.leaves(raw["policy"])
    loaded = jax.tree.leaves(checkpoint.params_to_tree(pi.params)["policy"])
    assert len(saved) == len(loaded)
    for a, b in zip(saved, loaded):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    action = pi(jnp.zeros(78))
    assert action.shape == (7,) and np.all(np.abs(np.asarray(action)) <= 1.0)

    # the rollout CLI evaluates nominal + residual with the policy's own env config (40-step episodes), the
    # evaluation CLI too; both under the physics asked for (native: MJX's programs would compile for a minute
    # more; in this process: the CLIs as subprocesses are test_config_cli's)
    from crane_mjx.study import evaluate, rollout

    out_json = tmp_path / "rollout.json"
    rollout_args = ["--policy", str(logdir), "--backend", "native", "--episodes", "2", "--json", str(out_json)]
    assert rollout.main([*rollout_args, "--no-progress"]) == 0
    summary = json.loads(out_json.read_text())
    assert summary["residual"] is True and summary["policy"]["step"] == checkpoint.best_step(logdir)
    assert summary["episode_steps"] == 40 and summary["backend"] == "native"
    out_json = tmp_path / "evaluate.json"
    evaluate_args = ["--policy", str(logdir), "--backend", "native", "--episodes", "2", "--episode-steps", "30"]
    assert evaluate.main([*evaluate_args, "--no-progress", "--json", str(out_json)]) == 0
    result = json.loads(out_json.read_text())
    assert result["backend"] == "native" and result["metrics"]["episodes"] == 2

    # export: the small folder loads the same parameters as the run it came from
    dest = export.export(logdir, tmp_path / "exported", hardware="test CPU")
    text = (dest / "POLICY.md").read_text()
    assert "test CPU" in text and f"step {checkpoint.best_step(logdir):,d}" in text
    assert "--hardware 'test CPU'" in text  # the export command is quoted so that it can be pasted back
    assert "* time-to-train: plateau " in text
    io = json.loads((dest / "policy_io.json").read_text())
    assert len(io["observation"]) == 78 and io["action_size"] == 7 and io["step"] == checkpoint.best_step(logdir)
    assert "| 77 | prev_action[ext4] |" in (dest / "policy_io.md").read_text()
    a = policy.load(logdir)
    b = policy.load(dest)
    assert a.step == b.step
    for x, y in zip(jax.tree.leaves(a.params), jax.tree.leaves(b.params)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_replicated_initial_state_is_not_recompiled_by_the_second_pmap_call():
    """brax's PPO places its initial training state with jax.device_put_replicated and feeds each epoch the
    previous epoch's pmap output: with _compat's replacement the second call hits the first one's compile."""
    from crane_mjx import _xla
    from crane_mjx.learn import _compat

    counter = _xla.CompilationCounter()
    epoch = jax.pmap(lambda s, k: s * 0.5 + k.sum(), axis_name=_compat.BRAX_PMAP_AXIS, donate_argnums=(0,))
    state = _compat._device_put_replicated(jnp.arange(5.0), jax.local_devices()[:1])
    keys = jnp.ones((1, 2))
    new_compiles = []
    for _ in range(3):
        before = counter.lowerings
        state = jax.block_until_ready(epoch(state, keys))
        new_compiles.append(counter.lowerings - before)
    assert new_compiles[0] >= 1 and new_compiles[1:] == [0, 0], new_compiles
    np.testing.assert_allclose(np.asarray(state)[0], np.arange(5.0) / 8 + 2.0 * (1 + 0.5 + 0.25))
    # strong-typed like every later epoch's state, so that the evaluator fed its parameters does not retrace
    weak = jnp.asarray(2.0)
    assert weak.weak_type and not _compat._device_put_replicated(weak, jax.local_devices()[:1]).weak_type


def test_bad_checkpoints_give_one_clear_error(tmp_path):
    from crane_mjx.learn import policy

    with pytest.raises(checkpoint.CheckpointError, match="does not exist"):
        policy.load(tmp_path / "nope")
    (tmp_path / "run").mkdir()
    with pytest.raises(checkpoint.CheckpointError, match="not a crane_mjx training run"):
        policy.load(tmp_path / "run")
    checkpoint.write_config(tmp_path / "run", TrainConfig())
    with pytest.raises(checkpoint.CheckpointError, match="no complete checkpoint"):
        policy.load(tmp_path / "run")
    partial = tmp_path / "run" / "checkpoints" / "100"
    (partial / "params").mkdir(parents=True)
    with pytest.raises(checkpoint.CheckpointError, match="incomplete"):
        policy.load(partial)
    (partial / "meta.json").write_text("{}")
    with pytest.raises(checkpoint.CheckpointError, match="could not be read"):
        policy.load(tmp_path / "run", which="100")


def test_train_cli_rejects_bad_values(tmp_path):
    proc = run_train("--num-envs", "6", "--batch-size", "4", "--num-minibatches", "1", "--logdir", str(tmp_path / "x"))
    assert proc.returncode == 2 and "must be divisible by ppo.num_envs" in proc.stderr
    proc = run_train("--learning-rate", "-1", "--logdir", str(tmp_path / "x"))
    assert proc.returncode == 2 and "ppo.learning_rate must be > 0" in proc.stderr
    smoke_preset = ["--preset", "smoke"]
    proc = run_train(*smoke_preset, "--set", "residual.hold_steps=4", "--logdir", str(tmp_path / "x"))  # 450 % 4
    assert proc.returncode == 2 and "must be divisible by residual.hold_steps (4)" in proc.stderr
    proc = run_train("--logdir", str(tmp_path / "missing"), "--resume")
    assert proc.returncode == 2 and "not a crane_mjx training run" in proc.stderr
    proc = run_train("--logdir", str(tmp_path / "missing"), "--resume", "--num-envs", "64")
    assert proc.returncode == 2 and "these flags would be ignored: --num-envs" in proc.stderr
    assert "Traceback" not in proc.stderr
    proc = run_train("--logdir", str(tmp_path / "y"), "--init-from", str(tmp_path / "missing"))
    assert proc.returncode == 2 and "checkpoint path does not exist" in proc.stderr
    # the committed policy has a TCP-space residual and a gated policy; the smoke preset has neither
    committed = str(ROOT / "experiments/policies/tracking_antiswing_rrl")
    proc = run_train(*smoke_preset, "--logdir", str(tmp_path / "y"), "--init-from", committed)
    assert proc.returncode == 2 and "network or residual space differs" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_device_count_checks():
    from crane_mjx.learn.ppo_config import validate_train

    cfg = smoke()
    validate_train(dataclasses.replace(cfg, ppo=dataclasses.replace(cfg.ppo, num_envs=8, batch_size=8)), device_count=2)
    with pytest.raises(Exception, match=r"ppo.num_envs \(6\) must be divisible by the device count \(4\)"):
        validate_train(
            dataclasses.replace(cfg, ppo=dataclasses.replace(cfg.ppo, num_envs=6, batch_size=6, num_minibatches=1)),
            device_count=4,
        )
    with pytest.raises(Exception, match=r"ppo.batch_size \(6\) must be divisible by the device count \(4\)"):
        validate_train(
            dataclasses.replace(cfg, ppo=dataclasses.replace(cfg.ppo, num_envs=4, batch_size=6, num_minibatches=2)),
            device_count=4,
        )


def free_port() -> int:
    import socket

    with socket.socket() as sock:
        sock.bind(("localhost", 0))
        return sock.getsockname()[1]


# three training processes (native physics): about 90 s on 2 cores, nothing else running
@pytest.mark.slow(seconds=90)
def test_training_across_two_processes_then_resume_on_two_host_devices(tmp_path):
    """A multi-host run on one machine (jax.distributed over gloo, two processes of one CPU device each, one
    shared --logdir): both train, process 0 alone writes the run's files (no TensorBoard events file of
    process 1 beside its own) and records both processes. The run then resumes in a single process that
    splits the CPU into two XLA devices (--host-devices 2, data-parallel), and its policy loads in this one.
    Fails on jax 0.9.2 without the host-local pmap outputs (Brax's epoch metrics) and without process-local
    checkpointers (orbax's barrier: a deadlock, caught by timeout)."""
    logdir = tmp_path / "run"
    hosts = ["--coordinator", f"localhost:{free_port()}", "--num-processes", "2"]
    args = [*TINY, "--backend", "native", "--num-timesteps", "400", "--num-evals", "2", "--logdir", str(logdir), *hosts]
    env = train_env()
    cmd = ["timeout", "800", sys.executable, "-m", "crane_mjx.train", *args, "--process-id"]
    other = subprocess.Popen(
        [*cmd, "1"], cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    first = subprocess.run([*cmd, "0"], cwd=ROOT, env=env, capture_output=True, text=True)
    other_out, _ = other.communicate(timeout=800)
    assert first.returncode == 0, first.stderr[-3000:]
    assert other.returncode == 0 and "process 1 of 2: done" in other_out, other_out[-3000:]
    summary = json.loads((logdir / "train_summary.json").read_text())
    assert (summary["processes"], summary["devices"], summary["env_steps"]) == (2, 1, 400)
    assert len(list((logdir / "tb").iterdir())) == 1  # process 1 wrote no events file beside process 0's

    proc = run_train(
        "--logdir", str(logdir), "--resume", "--num-timesteps", "800", "--host-devices", "2", "--no-progress"
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "resuming" in proc.stdout
    summary = json.loads((logdir / "train_summary.json").read_text())
    assert (summary["processes"], summary["devices"]) == (1, 2)
    assert [h["step"] for h in summary["history"]] == [0, 400, 800]
    from crane_mjx.learn import policy

    pi = policy.load(logdir, "latest")  # the run's last checkpoint, written by the two-device process
    assert pi.step == 800 and pi.fn(jnp.zeros((3, 78))).shape == (3, 7)
    assert policy.load(logdir).step in (0, 400, 800)  # its best, whichever process wrote it


def test_device_and_host_flags_give_one_line(tmp_path):
    """The three multi-host flags go together, the process index must be in range, the host device count
    positive: one line each, before JAX starts."""
    proc = run_train("--host-devices", "-1", "--logdir", str(tmp_path / "x"))
    assert proc.returncode == 2 and proc.stderr.strip() == "error: --host-devices must be >= 1, got -1"
    proc = run_train("--coordinator", "localhost:1", "--logdir", str(tmp_path / "x"))
    assert proc.returncode == 2
    assert (
        proc.stderr.strip() == "error: --coordinator, --num-processes and --process-id go together (a multi-host run)"
    )
    hosts = ["--coordinator", "localhost:1", "--num-processes", "2", "--process-id", "2"]
    proc = run_train(*hosts, "--logdir", str(tmp_path / "x"))
    assert (
        proc.returncode == 2 and proc.stderr.strip() == "error: --process-id must be in [0, --num-processes=2), got 2"
    )


def test_ctrl_c_stops_with_a_summary_and_no_traceback(tmp_path, monkeypatch, capsys):
    """Ctrl-C (KeyboardInterrupt out of brax's loop, here raised by a stand-in for ppo.train after one
    evaluation) ends the CLI with exit code 130, the summary of what was done and how to resume."""
    import brax.training.agents.ppo.train as brax_ppo

    from crane_mjx.learn import progress, train

    def interrupted_train(progress_fn, **_):
        progress_fn(0, {progress.SUCCESS_KEY: 0.25, progress.RETURN_KEY: 3.0})
        raise KeyboardInterrupt

    monkeypatch.setattr(brax_ppo, "train", interrupted_train)
    logdir = tmp_path / "run"
    try:
        rc = train.main([*TINY, "--num-timesteps", "800", "--num-evals", "3", "--logdir", str(logdir)])
    except KeyboardInterrupt:  # would otherwise stop the whole pytest session
        pytest.fail("KeyboardInterrupt escaped train.main")
    assert rc == 130
    summary = json.loads((logdir / "train_summary.json").read_text())
    assert summary["stopped_early"].startswith("interrupted (Ctrl-C) after the evaluation at step 0")
    assert [h["success"] for h in summary["history"]] == [0.25]
    err = capsys.readouterr().err
    assert f"--resume --logdir {logdir}" in err and "Traceback" not in err


def test_a_real_ctrl_c_stops_at_the_next_evaluation(tmp_path, capsys):
    """A real SIGINT while the training loop runs (sent from inside a jitted loop's pure_callback, where
    the native back-end's physics runs and where the default handler's KeyboardInterrupt was lost) only
    sets the flag; the next evaluation saves its checkpoint and then stops the run: exit 130, both rows in
    the summary, the handler restored afterwards."""
    import signal as sig
    from unittest import mock

    import brax.training.agents.ppo.train as brax_ppo

    from crane_mjx.learn import interrupt, progress, train

    def send_sigint(x):
        os.kill(os.getpid(), sig.SIGINT)
        return np.asarray(x)

    @jax.jit
    def physics_like(x):
        return jax.pure_callback(send_sigint, jax.ShapeDtypeStruct(x.shape, x.dtype), x)

    def train_with_ctrl_c(progress_fn, policy_params_fn, **_):
        progress_fn(0, {progress.SUCCESS_KEY: 0.25, progress.RETURN_KEY: 3.0})
        physics_like(jnp.zeros(3)).block_until_ready()  # the "epoch": Ctrl-C lands inside it
        policy_params_fn(400, None, None)
        progress_fn(400, {progress.SUCCESS_KEY: 0.5, progress.RETURN_KEY: 4.0})
        pytest.fail("the evaluation after the Ctrl-C did not stop the run")

    logdir = tmp_path / "run"
    # the handler an interactive Python starts with: a suite run as a background job of a non-interactive
    # shell inherits SIGINT ignored, and the training then rightly leaves it so (interrupt.deferred)
    inherited = sig.signal(sig.SIGINT, sig.default_int_handler)
    try:
        with mock.patch.object(brax_ppo, "train", train_with_ctrl_c):
            rc = train.main([*TINY, "--num-timesteps", "1200", "--num-evals", "4", "--logdir", str(logdir)])
        assert sig.getsignal(sig.SIGINT) is sig.default_int_handler
    finally:
        sig.signal(sig.SIGINT, inherited)
    assert rc == 130
    summary = json.loads((logdir / "train_summary.json").read_text())
    assert summary["stopped_early"].startswith("interrupted (Ctrl-C) after the evaluation at step 400")
    assert [h["success"] for h in summary["history"]] == [0.25, 0.5]
    err = capsys.readouterr().err
    assert interrupt.FIRST_MESSAGE in err and "Traceback" not in err


def test_cpu_tcp_1s_preset_is_the_committed_run():
    """The preset reproduces the configs of the committed CPU runs that raised success (full system and
    tracking + RRL, 2026-12-14); a change to the preset or to the defaults below it would no longer train
    what the README reports."""
    import dataclasses

    from crane_mjx.fields import replace
    from crane_mjx.learn.ppo_config import cpu_tcp_1s, extend_run

    for variant, run_name in (
        ("tracking_antiswing_rrl", "cpu_tcp_hold50_gate_rs001"),
        ("tracking_rrl", "cpu_trk_tcp_1s_rs0003"),
    ):
        run = checkpoint.read_config(ROOT / "experiments" / "training_cpu" / run_name)
        # the runs were extended or ended early by `--resume --num-timesteps N`: same config, other N
        preset = extend_run(cpu_tcp_1s(variant), run.ppo.num_timesteps)
        # the MJCF path is this checkout's; the run names the file of the checkout it was trained in
        assert dataclasses.replace(preset, env=replace(preset.env, model_path=run.env.model_path)) == run, variant
        assert pathlib.Path(run.env.model_path).name == pathlib.Path(preset.env.model_path).name
        assert run.env.residual.space == "tcp" and run.env.residual.hold_steps == 50 and run.ppo.network.gate_policy
    assert cpu_tcp_1s("tracking_rrl").ppo.reward_scaling == 0.003 and cpu_tcp_1s().ppo.reward_scaling == 0.01
    assert extend_run(cpu_tcp_1s(), 6_000_000) == cpu_tcp_1s()
    # the first run (quick, the CLI's default preset) is this recipe under native physics, shorter
    from crane_mjx.learn import flags
    from crane_mjx.learn.ppo_config import quick

    for variant in ("tracking_antiswing_rrl", "tracking_rrl"):
        short = quick(variant)
        assert short.env == replace(cpu_tcp_1s(variant).env, backend="native")
        assert dataclasses.replace(short.ppo, num_timesteps=0, num_evals=2) == dataclasses.replace(
            cpu_tcp_1s(variant).ppo, num_timesteps=0, num_evals=2
        )
        assert (short.ppo.num_timesteps, short.ppo.num_evals) == (5_120_000, 11)
    assert flags.build_config(flags.parser("").parse_args([])) == quick()


def test_the_end_of_a_run_says_what_it_reached_against_the_nominal():
    from crane_mjx.learn.train import against_the_nominal

    history = [{"step": 0, "success": 0.75}, {"step": 512, "success": 0.9}, {"step": 1024, "success": 0.85}]
    assert against_the_nominal(history, started_from_zero=True) == (
        "eval success: best 90.0 % at step 512, last 85.0 %; the nominal controller (step 0: zero residual) 75.0 % "
        "on the same episodes (+15.0 points)"
    )
    assert "; step 0 75.0 %" in against_the_nominal(history, started_from_zero=False)
    assert against_the_nominal(history[1:], started_from_zero=True) is None  # a resumed run's part: no step 0


def test_the_beyond_paper_presets_are_the_committed_runs():
    """--preset cpu_tcp_1s_hydraulic / _perception reproduce the configs of the runs trained with --set."""
    from crane_mjx.fields import replace
    from crane_mjx.learn.ppo_config import TRAIN_PRESETS

    for name in ("hydraulic", "perception"):
        run = checkpoint.read_config(ROOT / "experiments" / "training_cpu" / f"native_cpu_tcp_1s_{name}")
        preset = TRAIN_PRESETS[f"cpu_tcp_1s_{name}"]("tracking_antiswing_rrl")
        preset = dataclasses.replace(preset, env=replace(preset.env, model_path=run.env.model_path, backend="native"))
        assert preset == run, name
    assert TRAIN_PRESETS["cpu_tcp_1s_hydraulic"]().env.actuator.model == "hydraulic"
    assert TRAIN_PRESETS["cpu_tcp_1s_perception"]().env.perception.enabled


def test_e8s_recipe_is_the_committed_run_that_learnt_and_its_policy_loads():
    """e8's recipe (the ``paper_plain`` preset with a privileged critic and observations clipped at 5, the
    command of experiments/learning/README.md) builds the config of experiments/learning/e8_paper_privileged_clip5
    (trained to 10.24M, extended to 20.48M); its best checkpoint loads as a policy of the paper's 78 observations."""
    from crane_mjx.fields import replace
    from crane_mjx.learn import flags, policy

    path = ROOT / "experiments" / "learning" / "e8_paper_privileged_clip5"
    run = checkpoint.read_config(path)
    argv = ["--preset", "paper_plain", "--backend", "native", "--privileged-critic", "true", "--observation-clip", "5"]
    argv += ["--num-timesteps", "20480000", "--num-evals", "11"]
    cfg = flags.build_config(flags.parser("").parse_args(argv))
    assert dataclasses.replace(cfg, env=replace(cfg.env, model_path=run.env.model_path)) == run
    pi = policy.load(path)
    assert pi.step == 18_432_000
    action = np.asarray(pi(np.zeros((2, 78), np.float32)))
    assert action.shape == (2, 7) and np.all(np.isfinite(action))


def test_the_paper_preset_is_the_committed_runs_that_learnt_and_held():
    """``--preset paper`` with a seed and e18's budget builds the config of experiments/learning/e18s1_* (the
    paper's formulation with the PPO settings of ours that the preset's docstring lists, trained to 20.48M), so
    the preset's README numbers belong to it; ``paper_plain`` differs from it in exactly those settings."""
    from crane_mjx.fields import replace
    from crane_mjx.learn import diagnose, flags

    path = ROOT / "experiments" / "learning" / "e18s1_paper_gate_privileged_clip5_noprevaction_window80_lambda099_seed1"
    run = checkpoint.read_config(path)
    argv = ["--preset", "paper", "--backend", "native", "--seed", "1", "--num-timesteps", "20480000"]
    cfg = flags.build_config(flags.parser("").parse_args(argv + ["--num-evals", "11"]))
    assert dataclasses.replace(cfg, env=replace(cfg.env, model_path=run.env.model_path)) == run
    assert diagnose.setting(path) == (
        "brax: batch_size=64, gae_lambda=0.99, critic_without_previous_action=True, gate_policy=True, "
        "observation_clip=5.0, privileged_critic=True, num_envs=1024, unroll_length=80, env.backend=native"
    )
    assert diagnose.setting(path, preset="paper") == "brax: env.backend=native"


def test_the_tracking_rrl_command_is_the_committed_run_and_its_export_loads():
    """docs/training.md's tracking + RRL command (``--preset paper --variant tracking_rrl``, 40.96M steps) builds
    the config of experiments/learning/e19s0_paper_trackingrrl (trained in three resumed parts), and the export in
    experiments/policies_paper/tracking_rrl loads its 40.96M checkpoint, without anti-swing, with the 78
    observations of the paper."""
    from crane_mjx.fields import replace
    from crane_mjx.learn import flags, policy

    path = ROOT / "experiments" / "learning" / "e19s0_paper_trackingrrl"
    run = checkpoint.read_config(path)
    argv = ["--preset", "paper", "--variant", "tracking_rrl", "--backend", "native"]
    argv += ["--num-timesteps", "40960000", "--num-evals", "21"]
    cfg = flags.build_config(flags.parser("").parse_args(argv))
    assert dataclasses.replace(cfg, env=replace(cfg.env, model_path=run.env.model_path)) == run
    assert not run.env.antiswing.enabled
    pi = policy.load(ROOT / "experiments" / "policies_paper" / "tracking_rrl")
    assert pi.step == 40_960_000
    action = np.asarray(pi(np.zeros((2, 78), np.float32)))
    assert action.shape == (2, 7) and np.all(np.isfinite(action))


def test_config_names_the_packaged_model_relative_to_the_checkout(tmp_path):
    # a run directory copied to another clone or machine must name that clone's MJCF, not the trainer's path
    from crane_mjx.fields import replace
    from crane_mjx.sim.config import DEFAULT_MODEL

    cfg = TrainConfig()
    checkpoint.write_config(tmp_path / "run", cfg)
    stored = json.loads((tmp_path / "run" / checkpoint.CONFIG_FILE).read_text())["env"]["model_path"]
    assert stored == "models/loader_crane.xml"
    assert checkpoint.read_config(tmp_path / "run") == cfg
    # an MJCF outside the checkout keeps its absolute path
    own = tmp_path / "my_crane.xml"
    own.write_text(DEFAULT_MODEL.read_text())
    cfg = dataclasses.replace(cfg, env=replace(cfg.env, model_path=str(own)))
    checkpoint.write_config(tmp_path / "run2", cfg)
    assert checkpoint.read_config(tmp_path / "run2").env.model_path == str(own)


def test_progress_eta_leaves_out_compilation_and_status_lines_say_what_runs(tmp_path):
    """The ETA of an evaluation line comes from the interval since the previous evaluation without its XLA
    compile time (the first epoch compiles after the step-0 evaluation); status lines between evaluations
    say what the process is doing."""
    import io

    from crane_mjx.learn import progress

    cfg = dataclasses.replace(smoke(), ppo=dataclasses.replace(smoke().ppo, num_timesteps=1000, num_evals=3))
    logger = progress.Logger(tmp_path, cfg, step_offset=0, progress=False)
    try:
        assert logger.eta_text(0, 10.0, 0.0) == "--"  # nothing measured yet
        logger.previous_eval = (0, 10.0, 0.0)
        # 500 steps in 110 s of which 100 s were XLA compiles: 10 s per 500 steps -> 500 more take 10 s
        assert logger.eta_text(500, 120.0, 100.0) == f"{10 / 60:.1f} min"
        assert logger.eta_text(1000, 130.0, 100.0) == "0.0 min"
    finally:
        logger.close()
    out = io.StringIO()
    status = progress.StatusLine(logger.compilations, interval_s=3600, stream=out)
    assert "compiling" in status.line() and "programs traced" in status.line()
    status.evaluated(500)
    assert "towards the evaluation at step 500" in status.line()
    status.start()
    status.stop()
    assert "compiling the training and evaluation programs" in out.getvalue()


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


def test_dry_run_checks_and_prints_the_plan_without_writing_or_compiling(tmp_path, capsys):
    from crane_mjx import _xla, cli
    from crane_mjx.learn import train

    counter = _xla.CompilationCounter()
    logdir = tmp_path / "run"
    assert train.main([*TINY, "--num-timesteps", "800", "--num-evals", "3", "--logdir", str(logdir), "--dry-run"]) == 0
    out = capsys.readouterr().out
    engine = cli.resolve_backend("auto")  # no --backend: the machine's engine (native on a CPU)
    assert out.startswith(
        f"new run: {logdir}, tracking_antiswing_rrl, {engine} physics, 800 env steps to 800 in 8 envs"
    )
    assert "3 evaluations of 8 episodes" in out
    assert not logdir.exists() and counter.lowerings == 0
    # a resumed run's plan starts at its last complete checkpoint
    checkpoint.write_config(logdir, smoke())
    assert train.main(["--resume", "--logdir", str(logdir), "--dry-run"]) == 0
    assert capsys.readouterr().out.startswith(f"resume: {logdir}, tracking_antiswing_rrl, mjx physics, 300,000 env")
