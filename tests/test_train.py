"""Training runs: tiny CPU PPO runs write checkpoints the loader restores bit-for-bit; Ctrl-C, kill -9 and resume;
several devices and processes; no recompilation; progress and status lines; the command line's checks and
--dry-run. The networks and the wrapper: test_networks_and_wrapper.py; the presets: test_presets.py."""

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
from crane_mjx.errors import ConfigError
from crane_mjx.learn import checkpoint
from crane_mjx.learn.ppo_config import TrainConfig, smoke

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


def test_a_critic_burn_in_needs_the_gated_policy():
    from crane_mjx.learn.ppo_config import paper, validate_train

    cfg = smoke()
    burn_in = dataclasses.replace(cfg.ppo, critic_burn_in_steps=1000)
    with pytest.raises(ConfigError, match="ppo.critic_burn_in_steps needs ppo.network.gate_policy = true"):
        validate_train(dataclasses.replace(cfg, ppo=burn_in))
    paper_cfg = paper()  # gated: accepted
    validate_train(dataclasses.replace(paper_cfg, ppo=dataclasses.replace(paper_cfg.ppo, critic_burn_in_steps=1000)))


def free_port() -> int:
    import socket

    with socket.socket() as sock:
        sock.bind(("localhost", 0))
        return sock.getsockname()[1]


# three training processes (native physics, four epochs and a learning-rate switch): about 110 s on 2 cores,
# nothing else running
@pytest.mark.slow(seconds=130)
def test_training_across_two_processes_then_resume_on_two_host_devices(tmp_path):
    """A multi-host run on one machine (jax.distributed over gloo, two processes of one CPU device each, one
    shared --logdir): both train, process 0 alone writes the run's files (no TensorBoard events file of
    process 1 beside its own) and records both processes; both switch the learning rate at step 400
    (--learning-rate-switch-step) and go on together. The run then resumes in a single process that
    splits the CPU into two XLA devices (--host-devices 2, data-parallel), and its policy loads in this one.
    Fails on jax 0.9.2 without the host-local pmap outputs (Brax's epoch metrics) and without process-local
    checkpointers (orbax's barrier: a deadlock, caught by timeout)."""
    logdir = tmp_path / "run"
    hosts = ["--coordinator", f"localhost:{free_port()}", "--num-processes", "2"]
    switch = ["--learning-rate-switch-step", "400", "--learning-rate-after-switch", "1e-4"]  # smoke: 1e-3 before
    args = [*TINY, "--backend", "native", "--num-timesteps", "800", "--num-evals", "3", *switch, *hosts]
    args += ["--logdir", str(logdir)]
    env = train_env()
    cmd = ["timeout", "800", sys.executable, "-m", "crane_mjx.train", *args, "--process-id"]
    other = subprocess.Popen(
        [*cmd, "1"], cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    first = subprocess.run([*cmd, "0"], cwd=ROOT, env=env, capture_output=True, text=True)
    other_out, _ = other.communicate(timeout=800)
    assert first.returncode == 0, first.stderr[-3000:]
    assert other.returncode == 0 and "process 1 of 2: done" in other_out, other_out[-3000:]
    for out in (first.stdout, other_out):
        assert "step 400: learning rate 0.001 -> 0.0001" in out, out[-3000:]
    summary = json.loads((logdir / "train_summary.json").read_text())
    assert (summary["processes"], summary["devices"], summary["env_steps"]) == (2, 1, 800)
    assert [h["step"] for h in summary["history"]] == [0, 400, 800]  # the second part's step-0 row not again
    assert summary["steps_this_run"] == 800  # the process's, both parts
    assert len(list((logdir / "tb").iterdir())) == 1  # process 1 wrote no events file beside process 0's

    def learning_rate(step: int) -> float:  # Brax's metric of the epoch that ended at that checkpoint
        meta = json.loads((checkpoint.checkpoint_dir(logdir) / str(step) / "meta.json").read_text())
        return meta["metrics"]["training/learning_rate"]

    assert learning_rate(400) == pytest.approx(1e-3) and learning_rate(800) == pytest.approx(1e-4)

    proc = run_train(
        "--logdir", str(logdir), "--resume", "--num-timesteps", "1200", "--host-devices", "2", "--no-progress"
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "resuming" in proc.stdout and "learning rate 0.001 ->" not in proc.stdout
    summary = json.loads((logdir / "train_summary.json").read_text())
    assert (summary["processes"], summary["devices"]) == (1, 2)
    assert [h["step"] for h in summary["history"]] == [0, 400, 800, 1200]
    assert learning_rate(1200) == pytest.approx(1e-4)  # resumed after the switch: the second rate
    from crane_mjx.learn import policy

    pi = policy.load(logdir, "latest")  # the run's last checkpoint, written by the two-device process
    assert pi.step == 1200 and pi.fn(jnp.zeros((3, 78))).shape == (3, 7)
    assert policy.load(logdir).step in (0, 400, 800, 1200)  # its best, whichever process wrote it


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


def test_the_end_of_a_run_says_what_it_reached_against_the_nominal():
    from crane_mjx.learn.train import against_the_nominal

    history = [{"step": 0, "success": 0.75}, {"step": 512, "success": 0.9}, {"step": 1024, "success": 0.85}]
    assert against_the_nominal(history, started_from_zero=True) == (
        "eval success: best 90.0 % at step 512, last 85.0 %; the nominal controller (step 0: zero residual) 75.0 % "
        "on the same episodes (+15.0 points)"
    )
    assert "; step 0 75.0 %" in against_the_nominal(history, started_from_zero=False)
    assert against_the_nominal(history[1:], started_from_zero=True) is None  # a resumed run's part: no step 0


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


def brax_epoch_steps(kwargs: dict) -> int:
    """The env steps between two evaluations that brax.training.agents.ppo.train (0.14) makes of its keywords."""
    training_step = kwargs["batch_size"] * kwargs["unroll_length"] * kwargs["num_minibatches"] * kwargs["action_repeat"]
    return int(np.ceil(kwargs["num_timesteps"] / (max(kwargs["num_evals"] - 1, 1) * training_step))) * training_step


def test_a_resumed_run_evaluates_at_the_steps_of_one_never_stopped(tmp_path):
    from crane_mjx.learn.ppo_config import paper
    from crane_mjx.learn.train import RunPlan

    cfg = paper("tracking_rrl")  # 50,000,000 steps, 26 evaluations: Brax makes 25 epochs of 2,048,000
    fresh = RunPlan(cfg, tmp_path).brax_kwargs()
    assert brax_epoch_steps(fresh) == 2_048_000 and fresh["num_evals"] == 26
    for offset in (2_048_000, 10_240_000, 22_528_000, 49_152_000):  # checkpoints of that run
        part = RunPlan(cfg, tmp_path, offset=offset).brax_kwargs()
        assert brax_epoch_steps(part) == 2_048_000, offset
        assert offset + part["num_timesteps"] == 51_200_000
        assert part["num_evals"] == 1 + part["num_timesteps"] // 2_048_000
        assert part["seed"] == cfg.ppo.seed + offset  # fresh randomness after a resume
    # a checkpoint off that grid (a part trained before the epoch was kept): the same epoch, to the end or past it
    part = RunPlan(cfg, tmp_path, offset=24_494_080).brax_kwargs()
    assert brax_epoch_steps(part) == 2_048_000 and 24_494_080 + part["num_timesteps"] >= 50_000_000


def test_a_learning_rate_switch_splits_the_run_at_its_evaluation(tmp_path):
    """ppo.learning_rate_switch_step: the part before the switch ends there at the first rate, the part after it
    continues from there at the second, on the run's evaluation grid; a resume lands on the right side."""
    from crane_mjx.learn.ppo_config import paper_two_phase, validate_train
    from crane_mjx.learn.train import RunPlan

    cfg = validate_train(paper_two_phase("tracking_rrl"))  # 1e-3 to 8,192,000, then 3e-4; 2,048,000 per epoch
    first = RunPlan(cfg, tmp_path)
    kwargs = first.brax_kwargs()
    assert (kwargs["num_timesteps"], kwargs["num_evals"], kwargs["learning_rate"]) == (8_192_000, 5, 1e-3)
    assert brax_epoch_steps(kwargs) == 2_048_000 and kwargs["seed"] == cfg.ppo.seed
    second = first.after_switch()
    kwargs = second.brax_kwargs()
    assert second.offset == 8_192_000 and second.resume and second.switch_ahead is None
    assert (kwargs["num_timesteps"], kwargs["learning_rate"]) == (51_200_000 - 8_192_000, 3e-4)
    assert brax_epoch_steps(kwargs) == 2_048_000 and kwargs["seed"] == cfg.ppo.seed + 8_192_000
    # resumed before the switch: to the switch at 1e-3; after it: to the end at 3e-4
    kwargs = RunPlan(cfg, tmp_path, offset=4_096_000).brax_kwargs()
    assert (kwargs["num_timesteps"], kwargs["learning_rate"]) == (4_096_000, 1e-3)
    kwargs = RunPlan(cfg, tmp_path, offset=10_240_000).brax_kwargs()
    assert (kwargs["num_timesteps"], kwargs["learning_rate"]) == (51_200_000 - 10_240_000, 3e-4)
    assert "learning rate 0.001 to step 8,192,000, then 0.0003" in first.describe()
    assert "26 evaluations" in first.describe()  # 0, then 4 + 21 epochs


def test_a_learning_rate_switch_off_the_evaluation_grid_is_refused():
    from crane_mjx.learn.ppo_config import paper_two_phase, validate_train

    cfg = paper_two_phase()
    for change, message in [
        ({"learning_rate_switch_step": 1_000_000}, "whole number of evaluation intervals"),
        ({"learning_rate_switch_step": 51_200_000}, "below ppo.num_timesteps"),
        ({"learning_rate_after_switch": None}, "go together"),
        ({"learning_rate_schedule": "ADAPTIVE_KL"}, "needs learning_rate_schedule NONE"),
    ]:
        with pytest.raises(ConfigError, match=message):
            validate_train(dataclasses.replace(cfg, ppo=dataclasses.replace(cfg.ppo, **change)))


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
