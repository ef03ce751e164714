"""``python -m crane_mjx.grid``: the grid file's checks (no Ray), and a tiny grid on a local Ray of 2 CPUs
through a killed worker, its retry, and a restart that skips what is done."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from conftest import ROOT, TINY, subprocess_env

from crane_mjx.cluster import grid as grid_cli
from crane_mjx.cluster import spec, summary, tasks
from crane_mjx.learn import checkpoint, flags, train

TINY_FLAGS = [f for f in TINY if f != "--no-progress"]


def write_grid(path, body: str):
    path.write_text(body)
    return path


def one_line_error(capsys, argv) -> str:
    rc = grid_cli.main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("error: "), (rc, err)
    return err[0]


BASE = """
[grid]
out = "{out}"
[train]
backend = "native"
flags = {flags}
[axes]
seed = [0, 1]
"""


@pytest.mark.parametrize(
    ("extra", "fragment"),
    [
        ("[gird]\n", "unknown section [gird]"),
        ("[study]\nepisods = 4\n", "unknown key study.episods"),
        ("[study]\nepisodes = 0\n", "study.episodes must be >= 1"),
        ("[study]\nepisodes = true\n", "study.episodes must be int"),
        ("[study]\nscale_range = [0.5]\n", "study.scale_range must be [lo, hi]"),
        ("[study.conditions]\nbad = [1]\n", "study.conditions.bad must be a list of KEY=VALUE strings"),
    ],
)
def test_bad_grid_file_gives_one_line_naming_the_key(tmp_path, capsys, extra, fragment):
    body = BASE.format(out=tmp_path / "g", flags=json.dumps(TINY_FLAGS)) + extra
    line = one_line_error(capsys, [str(write_grid(tmp_path / "g.toml", body)), "--dry-run"])
    assert fragment in line and "g.toml" in line, line


@pytest.mark.parametrize(
    ("body", "fragment"),
    [
        ("[grid]\nmax_retries = -1\n", "grid.max_retries must be >= 0"),
        ("[grid]\ntrain_cpus = 0\n", "grid.train_cpus must be > 0"),
        ("[grid]\nout = 3\n", "grid.out must be str"),
        ("[axes]\nsed = [0]\n", "unknown key axes.sed"),
        ("[axes]\nseed = []\n", "axes.seed must be a non-empty list"),
        ("[axes]\nseed = ['a']\n", "axes.seed values must be int"),
        ("[train]\nflags = ['--logdir', 'x']\n", "--logdir is the grid's to set"),
        ("[train]\nvariant = 'tracking'\n", "run run: "),  # not an RRL variant: train's own check, naming the run
        ("[train]\nflags = ['--num-envs', 'x']\n", "argument --num-envs: invalid int value"),
        ("[train]\nflags = ['--learning-rate', '-1']\n", "--learning-rate"),
        ("[axes.set]\n'residual.scale' = ['x']\n", "residual.scale"),
        ("[axes]\nseed = [0, 0]\n", "the same folder name"),
        ("x = = 1\n", "not TOML"),
    ],
)
def test_bad_values_name_the_key_or_the_flag(tmp_path, capsys, body, fragment):
    line = one_line_error(capsys, [str(write_grid(tmp_path / "g.toml", body)), "--dry-run"])
    assert fragment in line, line


def test_missing_grid_file_and_bad_flags(tmp_path, capsys):
    assert "grid file not found" in one_line_error(capsys, [str(tmp_path / "none.toml")])
    path = write_grid(tmp_path / "g.toml", "")
    assert "--num-cpus must be >= 1" in one_line_error(capsys, [str(path), "--num-cpus", "0"])
    assert "--num-cpus sizes a local Ray" in one_line_error(capsys, [str(path), "--num-cpus", "2", "--address", "auto"])


def test_axes_expand_into_runs_with_trains_own_config(tmp_path):
    body = (
        f'[grid]\nout = "{tmp_path / "g"}"\n[train]\npreset = "quick"\nflags = ["--num-evals", "3"]\n'
        '[axes]\nvariant = ["tracking_rrl", "tracking_antiswing_rrl"]\nseed = [0, 2]\n'
        '[axes.set]\n"perception.enabled" = [true]\n"termination.episode_steps" = [1000]\n'
        "[study]\nepisodes = 10\n[study.conditions]\nideal = []\n"
        'hydraulic = ["actuator.model=\\"hydraulic\\""]\n'
    )
    grid = spec.load(write_grid(tmp_path / "g.toml", body))
    names = [j.name for j in grid.trains]
    assert names == [
        "tracking_rrl__seed0__perception.enabled=true__termination.episode_steps=1000",
        "tracking_rrl__seed2__perception.enabled=true__termination.episode_steps=1000",
        "tracking_antiswing_rrl__seed0__perception.enabled=true__termination.episode_steps=1000",
        "tracking_antiswing_rrl__seed2__perception.enabled=true__termination.episode_steps=1000",
    ]
    job = grid.trains[1]
    assert (
        job.logdir == (tmp_path / "g" / "runs" / job.name) and job.backend == "auto"
    )  # no --backend: each process picks its machine's
    cfg = flags.build_config(train.parse_args([*job.args, "--logdir", "x"]))
    assert (cfg.variant, cfg.ppo.seed, cfg.ppo.num_evals) == ("tracking_rrl", 2, 3)
    assert cfg.env.perception.enabled and cfg.env.termination.episode_steps == 1000
    assert tasks.train_state(job) == "new" and tasks.train_command(job)[-2:] == [str(job.logdir), "--no-progress"]
    # 4 policies x 2 conditions, and one nominal controller per variant and condition, under the run's
    # conditions (perception) but on the paper's task, as the policy's evaluation
    assert len([s for s in grid.studies if s.run]) == 8
    nominal = sorted(s.name for s in grid.studies if s.run is None)
    assert nominal == [
        "nominal__tracking__perception.enabled=true__hydraulic",
        "nominal__tracking__perception.enabled=true__ideal",
        "nominal__tracking_antiswing__perception.enabled=true__hydraulic",
        "nominal__tracking_antiswing__perception.enabled=true__ideal",
    ]
    study = grid.study_of(job.name, "hydraulic")
    assert study.args[:2] == ("--policy", str(job.logdir)) and 'actuator.model="hydraulic"' in study.args
    assert grid.nominal_of(job, "ideal").args[:2] == ("--antiswing", "off")


def test_summary_of_a_grid_with_nothing_run_yet(tmp_path):
    body = BASE.format(out=tmp_path / "g", flags=json.dumps(TINY_FLAGS)) + "[study]\nepisodes = 4\n"
    grid = spec.load(write_grid(tmp_path / "g.toml", body))
    table = summary.write(grid)
    assert [r["state"] for r in table] == ["pending", "pending"]
    assert json.loads((tmp_path / "g" / "summary.json").read_text())["runs"][0]["run"] == "seed0"
    assert "| seed1 | pending | 0 / " in (tmp_path / "g" / "summary.md").read_text()


def _pids(out, name):
    text = tasks.pid_path(out, name).read_text().split()
    return int(text[0]), int(text[1])


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie (exited, not yet reaped by its parent) counts as gone
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(") ", 1)[1][0] != "Z"
    except OSError:
        return False


@pytest.mark.slow(seconds=130)
@pytest.mark.timeout(1500)
def test_grid_on_local_ray_survives_a_killed_worker_and_skips_finished_work_on_restart(tmp_path):
    """Two tiny runs and their evaluations on a local Ray of 2 CPUs. When seed 0 has its first checkpoint, its
    training is stopped (SIGSTOP, so that it cannot finish meanwhile) and its Ray worker killed (SIGKILL): the
    training dies with the worker, Ray retries the task, and the retry resumes the run from its checkpoint
    (steps continue, no evaluation twice). Every run folder is the one ``crane_mjx.train`` writes for the same
    flags; the summary has both runs with their evaluations beside the nominal controller. The same command
    again skips everything and starts no Ray."""
    out = tmp_path / "g"
    body = BASE.format(out=out, flags=json.dumps([*TINY_FLAGS, "--num-timesteps", "1600", "--num-evals", "5"]))
    body += "[study]\nepisodes = 4\n"
    path = write_grid(tmp_path / "g.toml", body)
    grid = spec.load(path)
    cmd = ["timeout", "1200", sys.executable, "-m", "crane_mjx.grid", str(path), "--num-cpus", "2"]
    env = subprocess_env()
    log = tmp_path / "grid.log"
    seed0 = grid.trains[0]
    with open(log, "w") as f:
        proc = subprocess.Popen([*cmd, "--status-every", "2"], stdout=f, stderr=subprocess.STDOUT, cwd=ROOT, env=env)
    deadline = time.time() + 900
    while not checkpoint.complete_steps(seed0.logdir):
        assert proc.poll() is None and time.time() < deadline, log.read_text()[-3000:]
        time.sleep(0.002)
    worker, child = _pids(out, seed0.name)
    os.kill(child, signal.SIGSTOP)
    stopped_at = json.loads((seed0.logdir / tasks.TRAIN_SUMMARY).read_text())["env_steps"]
    assert stopped_at < 1600, "the run finished before it could be stopped"
    os.kill(worker, signal.SIGKILL)
    assert proc.wait(timeout=1000) == 0, log.read_text()[-4000:]
    text = log.read_text()
    assert not _alive(child), "the killed worker's training survived it"

    run_log = tasks.log_path(out, seed0.name).read_text()
    attempts = [line for line in run_log.splitlines() if line.startswith("== 20")]
    assert len(attempts) == 2 and "--resume" in attempts[1] and "--resume" not in attempts[0], run_log[-3000:]
    assert all(" at commit " in a and " CPUs) " in a for a in attempts), attempts
    assert "resuming" in run_log
    for job in grid.trains:
        s = json.loads((job.logdir / tasks.TRAIN_SUMMARY).read_text())
        steps = [h["step"] for h in s["history"]]
        assert steps == [0, 400, 800, 1200, 1600], (job.name, steps)
        assert s["stopped_early"] is None and s["processes"] == 1
        # the folder crane_mjx.train writes for these flags: its config, its files
        assert checkpoint.read_config(job.logdir) == flags.build_config(
            train.parse_args([*job.args, "--logdir", str(job.logdir)])
        )
        # (a kill -9 during an atomic write leaves its hidden temporary file, .<name>.<random>.tmp, beside)
        written = {p.name for p in job.logdir.iterdir() if not (p.name.startswith(".") and p.name.endswith(".tmp"))}
        assert written == {
            ".lock",  # the run folder's writer lock (files.FolderLock), left for the next process to take
            "config.json",
            "train_summary.json",
            "training_curve.png",
            "tb",
            "checkpoints",
        }
        assert checkpoint.complete_steps(job.logdir)[-1] == 1600
    table = json.loads((out / "summary.json").read_text())
    assert [r["state"] for r in table["runs"]] == ["finished", "finished"]
    (invocation,) = table["invocations"]
    assert invocation["wall_time_s"] > 0 and invocation["num_cpus"] == 2 and not invocation["failed"]
    assert invocation["tasks_run"] == sorted([*(j.name for j in grid.trains), *(s.name for s in grid.studies)])
    for row in table["runs"]:
        cell = row["studies"]["ideal"]
        assert cell["episodes"] == 4 and 0 <= cell["success"] <= 1 and cell["backend"] == "native"
        assert cell["step"] == row["best_step"] and "p_value" in cell["mcnemar"]
    assert "runs 2/2 done" in text and "evaluations 3/3 done" in text

    # the same command again: everything is finished or current; no Ray, no process
    mtimes = {p: p.stat().st_mtime_ns for p in out.rglob("*.json") if p.name != "summary.json"}
    again = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=env, timeout=300)
    assert again.returncode == 0 and "nothing to do" in again.stdout, again.stdout + again.stderr
    assert "2 finished, skipped" in again.stdout and "3 current, skipped" in again.stdout
    assert mtimes == {p: p.stat().st_mtime_ns for p in mtimes}

    # moved elsewhere (a clone, another mount of the shared folder): its results are still its own
    moved = tmp_path / "moved"
    out.rename(moved)
    states = subprocess.run(
        [sys.executable, "-m", "crane_mjx.grid", str(path), "--out", str(moved), "--dry-run"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        timeout=300,
    ).stdout.splitlines()
    assert len(states) == 5 and all("[finished]" in s or "[current]" in s for s in states), states


def test_a_run_folder_of_another_config_is_refused_before_ray(tmp_path, capsys):
    """The grid file's flags changed after a run started: a resume would go on with the folder's config."""
    body = BASE.format(out=tmp_path / "g", flags=json.dumps([*TINY_FLAGS, "--num-timesteps", "800"]))
    path = write_grid(tmp_path / "g.toml", body)
    job = spec.load(path).trains[0]
    job.logdir.mkdir(parents=True)
    # the same run with a longer budget is the grid's own (a resume extends it); another learning rate is not
    shorter = flags.build_config(train.parse_args([*job.args[:-2], "--num-timesteps", "400"]))
    checkpoint.write_config(job.logdir, shorter)
    assert grid_cli.main([str(path), "--dry-run"]) == 0
    assert "seed0 [started]" in capsys.readouterr().out
    checkpoint.write_config(job.logdir, flags.build_config(train.parse_args([*job.args, "--learning-rate", "0.01"])))
    line = one_line_error(capsys, [str(path), "--dry-run"])
    assert "run seed0:" in line and "holds a run of another config" in line, line


def test_without_ray_the_grid_says_which_extra_to_install(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError, as without the [grid] extra
    path = write_grid(tmp_path / "g.toml", BASE.format(out=tmp_path / "g", flags=json.dumps(TINY_FLAGS)))
    assert "needs Ray: pip install -e '.[grid]'" in one_line_error(capsys, [str(path)])
    assert not (tmp_path / "g").exists()  # refused before anything was written


def test_only_the_runner_imports_ray():
    """Ray is an optional extra: no other module of the package imports it (at the top or in a function)."""
    import ast

    importers = []
    for path in sorted((ROOT / "crane_mjx").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            if any(n == "ray" or n.startswith("ray.") for n in names):
                importers.append(str(path.relative_to(ROOT)))
    assert sorted(set(importers)) == ["crane_mjx/cluster/runner.py"]


def test_a_tasks_process_dies_with_its_worker():
    """The command a task starts gets SIGKILL when the worker process that started it dies (PR_SET_PDEATHSIG,
    set by a wrapper before exec, not in a preexec_fn of the multithreaded worker)."""
    worker_code = (
        "import subprocess, sys, time; from crane_mjx.cluster.tasks import _dies_with_worker; "
        "p = subprocess.Popen(_dies_with_worker(['sleep', '300'])); print(p.pid, flush=True); time.sleep(300)"
    )
    worker = subprocess.Popen([sys.executable, "-c", worker_code], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    child = int(worker.stdout.readline())
    deadline = time.time() + 30
    while not open(f"/proc/{child}/cmdline").read().startswith("sleep"):  # the wrapper has exec'd
        assert time.time() < deadline
        time.sleep(0.01)
    worker.kill()
    worker.wait()
    while _alive(child):
        assert time.time() < deadline, "the child outlived its worker"
        time.sleep(0.01)
