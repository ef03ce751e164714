"""The benchmark CLI measures env, MJX-physics and native-MuJoCo throughput and writes its JSON."""

import json

import pytest

from crane_mjx.study import bench


@pytest.mark.slow(seconds=120)
def test_bench_writes_all_measurements(tmp_path, capsys):
    """Every row the benchmark writes, the env and training-wrapper rows through the native engine: the same
    functions (bench_env, bench_train_step) time an MJX env, whose programs compile for minutes on 2 cores; the
    MJX-only rows (physics replayed from the env's states, solver iterations) need an MJX env row and are left
    to the benchmark's runs (experiments/bench)."""
    out = tmp_path / "bench.json"
    argv = ["--backends", "native", "--batch-sizes", "2", "--steps", "3", "--repeats", "1", "--native-batch", "4"]
    assert bench.main([*argv, "--threads", "1", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    env, phys, nat = d["env"][0], d["physics"][0], d["native"]
    assert [(r["backend"], r["batch"]) for r in d["env"]] == [("native", 2)]
    assert [(r["backend"], r["batch"]) for r in d["train"]] == [("native", 2)]
    assert all(r["control_steps_per_s"] > 0 for r in d["env"] + d["train"])
    assert env["physics_steps_per_s"] == env["control_steps_per_s"] * d["physics_substeps"]
    assert phys["batch"] == 2 and phys["physics_steps_per_s"] > 0  # MJX physics alone
    assert nat["physics_steps_per_s"] > 0 and nat["threads"] == 1
    assert env["state_bytes_per_env"] > 1000  # mjx.Data + task state of one env
    assert d["environment"]["jax"] and "device" in d["environment"]
    train = d["train"][0]
    assert train["batch"] == 2 and train["reset_s"] > 0
    assert d["physics_env_states"] == [] and d["solver"] == [] and d["solver_iterations"] == 8


def test_solver_iteration_probe_leaves_the_env_alone():
    from crane_mjx.sim.env import CraneLiftEnv

    env = CraneLiftEnv()
    probe = bench.with_solver_iterations(env, 3)
    assert int(probe.mjx_model.opt.iterations) == 3 and int(env.mjx_model.opt.iterations) == 8
    assert probe.cfg == env.cfg


def test_bench_rejects_bad_values(capsys):
    assert bench.main(["--batch-sizes", "0"]) == 2
    assert "--batch-sizes must be positive" in capsys.readouterr().err
    assert bench.main(["--steps", "0"]) == 2
    assert "--steps must be >= 1" in capsys.readouterr().err
    assert bench.main(["--solver-iterations", "0"]) == 2
    assert "--solver-iterations must be >= 1" in capsys.readouterr().err
    assert bench.main(["--solver-episodes", "3"]) == 2
    assert "needs --solver-iterations" in capsys.readouterr().err
    assert bench.main(["--backends", "native", "--solver-iterations", "2"]) == 2
    assert "needs mjx in --backends" in capsys.readouterr().err
