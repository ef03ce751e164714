"""Fault injection: every bad input one line and exit 2 before anything compiles, every file the project
rewrites survives a kill, every damaged file or checkpoint is named, NaN physics ends the episode.

docs/reliability.md lists each case with what the user sees and what stays on disk; the tests here are
that table's evidence.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import time

import jax.numpy as jnp
import numpy as np
import pytest
from conftest import TINY
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from crane_mjx import fields, files
from crane_mjx.errors import ConfigError, FileContentError
from crane_mjx.learn import checkpoint, flags, progress, train
from crane_mjx.learn.ppo_config import NetworkConfig, PPOConfig
from crane_mjx.sim.config import EnvConfig, TerminationConfig

ROOT = pathlib.Path(__file__).resolve().parent.parent
POLICY = ROOT / "experiments/policies/tracking_antiswing_rrl"
FUZZ = settings(
    max_examples=300,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)


def train_cli(argv: list[str]) -> tuple[int, str]:
    """(exit code, stderr) of ``python -m crane_mjx.train ... --dry-run`` in this process (argparse errors
    included): a value that should be refused but is not ends with exit 0 and the plan, before JAX compiles
    anything."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            rc = train.main([*argv, "--dry-run"])
        except SystemExit as exit_:  # argparse
            rc = exit_.code
    return rc, err.getvalue()


def assert_one_line(rc: int, stderr: str, *fragments: str) -> str:
    lines = stderr.strip().splitlines()
    assert rc == 2, stderr
    assert len(lines) == 1 and lines[0].startswith("error: "), stderr
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
    return lines[0]


# ---- every config value: type and range from the field definitions ---------------------------------------

ENV_FIELDS = fields.leaf_fields(EnvConfig)
PPO_FIELDS = [(k, h, f) for k, h, f in fields.leaf_fields(PPOConfig, "ppo.")]


def _bounds(f):
    return f.metadata.get("bounds") or fields.Bounds()


def out_of_range(hint, b: fields.Bounds) -> st.SearchStrategy:
    """Numbers just outside the bounds (or on an open bound), integers for integer fields."""
    if hint is int:
        options = [
            st.integers(max_value=math.ceil(b.ge) - 1, min_value=-(10**6)) if b.ge is not None else None,
            st.integers(max_value=math.floor(b.gt), min_value=-(10**6)) if b.gt is not None else None,
            st.integers(min_value=math.floor(b.le) + 1, max_value=10**6) if b.le is not None else None,
        ]
    else:
        options = [
            st.floats(max_value=b.ge, exclude_max=True, min_value=b.ge - 1e6) if b.ge is not None else None,
            st.floats(max_value=b.gt, min_value=b.gt - 1e6) if b.gt is not None else None,
            st.floats(min_value=b.le, exclude_min=True, max_value=b.le + 1e6) if b.le is not None else None,
            st.floats(min_value=b.lt, max_value=b.lt + 1e6) if b.lt is not None else None,
        ]
    options = [o for o in options if o is not None]
    return st.one_of(options) if options else st.nothing()


NOT_A_NUMBER = st.sampled_from(['"abc"', "true", "false", "{}", '""', '"1.0"', "[[1]]"])


def invalid_json(key: str, hint, f) -> st.SearchStrategy[str]:
    """JSON texts that ``key`` (of type ``hint``, field ``f``) must refuse."""
    b, default = _bounds(f), f.default
    origin, args = fields.typing.get_origin(hint), fields.typing.get_args(hint)
    if origin is fields.Literal:
        return st.sampled_from(['"no-such-choice"', "1", "null", "[]", "true", '""'])
    if hint is bool:
        return st.sampled_from(["1", "0", '"true"', "null", "[]", "0.5"])
    if hint is str:
        return st.sampled_from(["1", "[]", "null", "true", '"/nonexistent/crane.xml"'])
    if origin is tuple:
        elem = args[0]
        n = len(default)
        good = list(default)
        bad_elem = (
            out_of_range(elem, b) | st.sampled_from([float("nan"), float("inf"), "a", True, None])
            if elem is not int
            else out_of_range(elem, b) | st.sampled_from([1.5, "a", True, None])
        )
        replaced = st.tuples(st.integers(0, n - 1), bad_elem).map(
            lambda ie: json.dumps(good[: ie[0]] + [ie[1]] + good[ie[0] + 1 :])
        )
        options = [replaced, st.just("[]"), st.just("1"), st.just('"a"'), st.just("null")]
        if b.length is not None or args[-1] is not Ellipsis:  # a fixed number of values: one more, one fewer
            options.append(st.just(json.dumps(good + good[:1])))
            if n > 1:
                options.append(st.just(json.dumps(good[:-1])))
        if b.ordered and default[0] != default[1]:
            options.append(st.just(json.dumps([default[1], default[0]])))
        return st.one_of(options)
    wrong = NOT_A_NUMBER | st.just("[1]")
    if hint is int:
        wrong = wrong | st.sampled_from(["1.5", "2.0", "null", "NaN", "1e400"])
    else:
        wrong = (
            wrong
            | st.sampled_from(["NaN", "Infinity", "-Infinity", "1e400"])
            | (st.just("null") if hint is float else st.nothing())
        )
    return wrong | out_of_range(hint if hint is int else float, b).map(json.dumps)


@pytest.mark.parametrize("key,hint,f", ENV_FIELDS, ids=[k for k, _, _ in ENV_FIELDS])
def test_every_env_field_refuses_a_wrong_type_in_one_line(key, hint, f):
    for raw in ('"abc"', "[[1]]") if hint is not str else ("1", "[]"):
        assert_one_line(*train_cli(["--set", f"{key}={raw}", "--logdir", "/nonexistent/x"]), key)


@FUZZ
@given(data=st.data())
def test_fuzzed_set_values_give_one_line_naming_the_key(data):
    """Hypothesis: for every EnvConfig field, wrong types, NaN/inf, empty and wrong-length lists, reversed
    ranges and values just out of range, through ``--set KEY=VALUE``."""
    key, hint, f = data.draw(st.sampled_from(ENV_FIELDS), label="field")
    raw = data.draw(invalid_json(key, hint, f), label="value")
    assert_one_line(
        *train_cli([*TINY[:1], "smoke", "--set", f"{key}={raw}", "--logdir", "/nonexistent/x"]),
        "model_path" if key == "model_path" else key,
    )


def ppo_flag_invalid(key, hint, f) -> st.SearchStrategy[list[str]]:
    name = key.removeprefix("ppo.").removeprefix("network.")
    flag = flags.flag(name)
    b = _bounds(f)
    if hint is bool:
        values = st.sampled_from(["maybe", "2", "", "nan"]).map(lambda v: [v])
    elif fields.typing.get_origin(hint) is tuple:
        values = st.lists(st.sampled_from(["0", "-3", "x", "1.5"]), min_size=1, max_size=3)
    elif hint is int:
        values = (st.sampled_from(["abc", "", "1.5", "1e3"]) | out_of_range(int, b).map(str)).map(lambda v: [v])
    else:
        values = (st.sampled_from(["abc", "", "nan", "inf", "-inf", "1e400"]) | out_of_range(float, b).map(repr)).map(
            lambda v: [v]
        )
    return values.map(lambda v: [flag, *v])


PPO_FLAG_FIELDS = [
    (k, h, f) for k, h, f in PPO_FIELDS if not k.startswith("ppo.network.") or fields.help_of(f) is not None
]


@FUZZ
@given(data=st.data())
def test_fuzzed_ppo_flags_give_one_line_naming_the_flag(data):
    key, hint, f = data.draw(st.sampled_from(PPO_FLAG_FIELDS), label="field")
    argv = data.draw(ppo_flag_invalid(key, hint, f), label="argv")
    line = assert_one_line(*train_cli([*argv, "--logdir", "/nonexistent/x"]))
    assert argv[0] in line, line  # '--num-envs: ppo.num_envs must be >= 1' or argparse's 'argument --num-envs'


@pytest.mark.parametrize(
    "argv,fragment",
    [
        # wrong types and ranges that gave tracebacks or were accepted before the checks came from the fields
        (["--set", "termination.episode_steps=abc"], "termination.episode_steps must be an integer"),
        (["--set", "admittance.mass=heavy"], "admittance.mass must be a finite number"),
        (["--set", "randomization.scale_range=1"], "randomization.scale_range must be a list of 2 finite numbers"),
        (["--set", 'randomization.scale_range=["a",1]'], "randomization.scale_range must be a list of 2"),
        (["--set", "termination.max_joint_speed=-1"], "termination.max_joint_speed must be > 0"),
        (["--set", "pid.rotator_omega=-5"], "pid.rotator_omega must be > 0"),
        (["--set", "ik.iterations=0"], "ik.iterations must be >= 1"),
        (["--set", "ik.step=-1"], "ik.step must be > 0"),
        (["--set", "termination.episode_steps=100.5"], "termination.episode_steps must be an integer"),
        (["--set", "residual.blend_lambda_max=-3"], "residual.blend_lambda_max must be >= 0 and <= 1"),
        (["--set", "randomization=5"], "randomization is a group of settings"),
        (["--set", "no.such.key=1"], "unknown config field 'no.such.key'"),
        (["--set", "task.no_such_key=1"], "unknown config field 'task.no_such_key'"),
        (["--set", "=1"], "--set needs KEY=VALUE"),
        (["--set", "novalue"], "--set needs KEY=VALUE"),
        (["--num-envs", "0"], "--num-envs: ppo.num_envs must be >= 1"),
        (["--discounting", "1.5"], "--discounting: ppo.discounting must be > 0 and <= 1"),
        (["--learning-rate", "nan"], "--learning-rate: ppo.learning_rate must be a finite number"),
        (["--num-envs", "many"], "argument --num-envs: invalid int value: 'many'"),
        (["--policy-hidden", "64", "0"], "--policy-hidden: each value of ppo.network.policy_hidden must be >= 1"),
        (["--time-budget-min", "0"], "--time-budget-min must be > 0"),
    ],
)
def test_listed_bad_values_give_one_line(argv, fragment):
    assert_one_line(*train_cli([*argv, "--logdir", "/nonexistent/x"]), fragment)


def test_field_types_come_from_the_annotations():
    """The checker itself: types, NaN, bool-is-not-int, lengths, ordering, optional values."""
    b = fields.Bounds(ge=0)
    fields.check_value("k", (1.0, 2), tuple[float, float], fields.Bounds(ordered=True))
    fields.check_value("k", None, float | None, fields.Bounds(gt=0))
    fields.check_value("k", np.int64(3), int, fields.Bounds(ge=1))  # numpy scalars are numbers
    fields.check_value("k", (np.float32(0.5), np.float64(1.5)), tuple[float, float], fields.Bounds(ordered=True))
    for value, hint, bounds, fragment in [
        (True, int, None, "must be an integer"),
        (float("nan"), float, None, "finite number"),
        (3, bool, None, "true or false"),
        ((1.0,), tuple[float, ...], fields.Bounds(length=7), "needs 7 values"),
        ((2.0, 1.0), tuple[float, float], fields.Bounds(ordered=True), "lower bound 2.0 is above upper bound 1.0"),
        (-1.0, float | None, b, "must be >= 0"),
        ("x", float | None, b, "a finite number or null"),
    ]:
        with pytest.raises(ConfigError, match=fragment) as info:
            fields.check_value("k", value, hint, bounds)
        assert info.value.key == "k"


def test_every_field_of_every_config_has_a_supported_type():
    """A new field with a type the checker does not know fails here, not in a user's hands."""
    for cls in (EnvConfig, PPOConfig, NetworkConfig):
        fields.check(cls())


# ---- files written atomically, damaged files named -------------------------------------------------------


def test_atomic_write_keeps_the_old_file_when_the_write_fails(tmp_path, monkeypatch):
    path = tmp_path / "summary.json"
    files.write_json(path, {"history": [1, 2]})

    def fail(*_):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError, match="disk full"):
        files.write_json(path, {"history": [1, 2, 3]})
    assert json.loads(path.read_text()) == {"history": [1, 2]}
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]  # no temporary file left behind


def test_atomic_write_gives_the_mode_of_a_plain_open(tmp_path):
    """mkstemp's temporary files are 0600: renamed into place as they were, results were unreadable to others."""
    files.write_json(tmp_path / "a.json", {})
    (tmp_path / "b.json").write_text("{}")
    assert (tmp_path / "a.json").stat().st_mode & 0o777 == (tmp_path / "b.json").stat().st_mode & 0o777


def test_kill_9_while_rewriting_a_json_never_leaves_a_partial_file(tmp_path):
    """A writer process rewrites a 2 MB JSON in a loop and is killed with SIGKILL at random moments; the file
    is whole every time (before atomic writes a kill in the write left it truncated)."""
    path = tmp_path / "train_summary.json"
    code = (
        "import sys; from crane_mjx import files\n"
        "data = {'history': [{'step': i, 'success': 0.5} for i in range(40000)]}\n"
        "files.write_json(sys.argv[1], data); print('ready', flush=True)\n"
        "while True: files.write_json(sys.argv[1], data)\n"
    )
    rng = np.random.default_rng(0)
    for _ in range(5):
        proc = subprocess.Popen([sys.executable, "-c", code, str(path)], stdout=subprocess.PIPE, text=True, cwd=ROOT)
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(rng.uniform(0.0, 0.3))
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        assert len(json.loads(path.read_text())["history"]) == 40000


def test_damaged_json_files_are_named_in_one_line(tmp_path):
    path = tmp_path / "best.json"
    path.write_text('{"step": 12')
    with pytest.raises(FileContentError, match=r"best.json \(x\) is not valid JSON, probably truncated"):
        files.read_json(path, "x")
    path.write_text("[1, 2]")
    with pytest.raises(FileContentError, match="holds a list, not a JSON object"):
        files.read_json_dict(path, "x")
    path.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(FileContentError, match="not a text file"):
        files.read_json(path, "x")


def fake_run(tmp_path, steps=(400, 800), best=800) -> pathlib.Path:
    """A run directory with a config and checkpoint folders (meta.json + params/; no real parameters)."""
    logdir = tmp_path / "run"
    args = train.parse_args([*TINY, "--logdir", str(logdir)])
    checkpoint.write_config(logdir, flags.build_config(args))
    for step in steps:
        (checkpoint.checkpoint_dir(logdir) / str(step) / "params").mkdir(parents=True)
        files.write_json(checkpoint.checkpoint_dir(logdir) / str(step) / "meta.json", {"step": step, "metrics": {}})
    files.write_json(checkpoint.checkpoint_dir(logdir) / "best.json", {"step": best, "score": 0.5, "metrics": {}})
    return logdir


def test_damaged_best_marker_and_incomplete_best_checkpoint(tmp_path, capsys):
    logdir = fake_run(tmp_path)
    best = checkpoint.checkpoint_dir(logdir) / "best.json"
    best.write_text("garbage")
    with pytest.raises(checkpoint.CheckpointError, match=r"best.json \(best-checkpoint marker\) is not valid JSON"):
        checkpoint.resolve(logdir, "best")
    best.write_text('{"step": "many", "score": 1}')
    with pytest.raises(checkpoint.CheckpointError, match="holds a step or score that is not a number"):
        checkpoint.resolve(logdir, "best")
    # the marked best checkpoint lost its meta.json: the latest complete one is used, and said so
    files.write_json(best, {"step": 800, "score": 0.5})
    (checkpoint.checkpoint_dir(logdir) / "800" / "meta.json").unlink()
    assert checkpoint.resolve(logdir, "best") == (logdir, 400)
    err = capsys.readouterr().err
    assert "marks step 800, whose checkpoint is incomplete" in err and "using the latest complete one, step 400" in err
    with pytest.raises(checkpoint.CheckpointError, match="checkpoint must be 'best', 'latest' or a step number"):
        checkpoint.resolve(logdir, "foo")


def test_evaluate_refuses_bad_checkpoint_and_antiswing_before_loading(monkeypatch, capsys):
    from crane_mjx.learn import policy as policy_lib
    from crane_mjx.study import evaluate

    def no_load(*_, **__):
        raise AssertionError("the policy was loaded before the arguments were checked")

    monkeypatch.setattr(policy_lib, "load", no_load)
    assert evaluate.main(["--policy", str(POLICY), "--checkpoint", "foo"]) == 2
    assert_one_line(2, capsys.readouterr().err, "checkpoint must be 'best', 'latest' or a step number, got 'foo'")
    assert evaluate.main(["--policy", str(POLICY), "--antiswing", "off"]) == 2
    assert_one_line(2, capsys.readouterr().err, "--antiswing off contradicts the policy's variant")


def test_damaged_orbax_files_give_one_line_and_no_event_loop_tracebacks(tmp_path):
    """A garbage manifest.ocdbt: one line, exit 2; before, dozens of 'Event loop is closed' tracebacks of
    TensorStore reads still in flight followed it."""
    run = tmp_path / "policy"
    shutil.copytree(POLICY, run)
    for manifest in run.rglob("manifest.ocdbt"):
        manifest.write_bytes(b"garbage")
    # its own compilation cache: an entry another test's process left in the shared one can make XLA log an
    # E-line on loading it ("Loading XLA:CPU AOT result. Target machine feature +prefer-no-gather is not
    # supported", seen in a clean-clone run on 2026-12-18), which is not what this test is about
    proc = subprocess.run(
        [sys.executable, "-m", "crane_mjx.evaluate", "--policy", str(run), "--episodes", "2"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=dict(os.environ, CRANE_MJX_CACHE=str(tmp_path / "jax_cache")),
        timeout=300,
    )
    assert_one_line(proc.returncode, proc.stderr, "could not be read")
    assert "Traceback" not in proc.stderr


# ---- train --resume after a kill in any state ------------------------------------------------------------


def stand_in_training(monkeypatch, calls: list):
    """brax's ppo.train replaced by one that evaluates once and records what it was asked to do."""
    import brax.training.agents.ppo.train as brax_ppo

    def one_evaluation(progress_fn, **kwargs):
        calls.append(kwargs)
        progress_fn(0, {progress.SUCCESS_KEY: 0.25, progress.RETURN_KEY: 3.0})
        return None, kwargs["restore_params"], {}  # Brax's (make_policy, params, metrics)

    monkeypatch.setattr(brax_ppo, "train", one_evaluation)


def test_resume_without_a_checkpoint_starts_the_run_from_its_config(tmp_path, monkeypatch, capsys):
    """Killed before its first checkpoint (minutes of compilation on 2 cores): --resume starts the run with
    its own config.json instead of failing on checkpoints/0."""
    logdir = tmp_path / "run"
    checkpoint.write_config(logdir, flags.build_config(train.parse_args([*TINY, "--num-timesteps", "800"])))
    calls = []
    stand_in_training(monkeypatch, calls)
    assert train.main(["--resume", "--logdir", str(logdir), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "no complete checkpoint yet (nothing was trained); starting the run from its config.json" in out
    assert calls[0]["restore_params"] is None and calls[0]["num_timesteps"] == 800
    assert json.loads((logdir / "train_summary.json").read_text())["history"][0]["success"] == 0.25


def test_fresh_run_refuses_a_config_only_logdir(tmp_path):
    logdir = tmp_path / "run"
    checkpoint.write_config(logdir, flags.build_config(train.parse_args(TINY)))
    before = (logdir / "config.json").read_text()
    assert_one_line(
        *train_cli([*TINY, "--num-envs", "16", "--logdir", str(logdir)]),
        "holds the config.json of a run that has no checkpoint yet",
        "pass --resume",
    )
    assert (logdir / "config.json").read_text() == before  # not overwritten
    logdir = fake_run(tmp_path / "with_checkpoints")
    assert_one_line(*train_cli([*TINY, "--logdir", str(logdir)]), "already holds checkpoints: pass --resume")


def test_resume_with_a_truncated_summary_names_the_file(tmp_path):
    logdir = fake_run(tmp_path)
    (logdir / "train_summary.json").write_text('{"history": [{"step": 0, "succ')
    assert_one_line(
        *train_cli(["--resume", "--logdir", str(logdir)]), "train_summary.json (training summary) is not valid JSON"
    )
    (logdir / "config.json").write_text('{"env": ')
    assert_one_line(*train_cli(["--resume", "--logdir", str(logdir)]), "config.json (run config) is not valid JSON")


# ---- NaN physics ---------------------------------------------------------------------------------------


def test_nan_in_qvel_alone_is_unstable():
    """|NaN| > limit is false: before the finiteness test of qvel, a NaN velocity with finite positions ran on."""
    cfg = TerminationConfig()
    finite = jnp.zeros(5)
    from crane_mjx.sim.terminations import physics_unstable

    assert not bool(physics_unstable(finite, finite, finite, cfg))
    assert bool(physics_unstable(finite, finite.at[2].set(jnp.nan), finite, cfg))
    assert bool(physics_unstable(finite.at[0].set(jnp.inf), finite, finite, cfg))
    assert bool(physics_unstable(finite, finite, finite.at[1].set(jnp.nan), cfg))
    assert bool(physics_unstable(finite, finite.at[0].set(2 * cfg.max_joint_speed), finite, cfg))


def test_unstable_episodes_are_left_out_of_the_averages_and_counted():
    from crane_mjx.study import metrics

    T, B = 10, 3
    te = np.full((T, B), 0.1)
    te[:, 2] = 5.0  # the unstable episode's (reverted) values
    alive = np.ones((T, B), bool)
    m = metrics.paper_metrics(
        te,
        np.zeros((T, B)),
        np.zeros((T, B)),
        alive,
        np.array([3, 3, 3]),
        np.array([True, False, False]),
        np.array([1.0, 1.0, -1.0]),
        (2, 8),
        unstable=np.array([False, False, True]),
    )
    assert m["unstable_episodes"] == 1 and m["success_count"] == 1 and m["episodes"] == 3
    assert m["tracking_error_m"]["mean"] == pytest.approx(0.1) and m["swing_angle_deg"]["n_lift"] == 2


@pytest.mark.slow(seconds=5)
def test_nan_velocity_injected_into_one_env_ends_only_that_episode(batched):
    """NaN in one env's qvel (positions finite): under MJX that env alone ends 'unstable' with its previous
    state kept; the other envs step on."""
    import jax
    from conftest import BATCH

    reset, step = batched
    state = reset(jax.random.split(jax.random.PRNGKey(5), BATCH), jnp.ones(BATCH))
    state = state.replace(data=state.data.replace(qvel=state.data.qvel.at[0, 3].set(jnp.nan)))
    out = step(state, jnp.zeros((BATCH, 7)))
    unstable = np.asarray(out.metrics["termination/unstable"])
    assert unstable[0] == 1 and bool(out.done[0]) and not np.any(unstable[1:])
    np.testing.assert_array_equal(np.asarray(out.data.qpos[0]), np.asarray(state.data.qpos[0]))
    assert np.all(np.isfinite(np.asarray(out.data.qvel[1:])))
