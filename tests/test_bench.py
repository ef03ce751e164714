"""The benchmark CLI measures env, MJX-physics and native-MuJoCo throughput and writes its JSON."""

import json

import pytest

from crane_mjx.study import bench


@pytest.mark.slow
def test_bench_writes_all_measurements(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert (
        bench.main(
            [
                "--batch-sizes",
                "2",
                "--steps",
                "3",
                "--repeats",
                "1",
                "--native-batch",
                "4",
                "--threads",
                "1",
                "--solver-iterations",
                "2",
                "--json",
                str(out),
            ]
        )
        == 0
    )
    d = json.loads(out.read_text())
    env, phys, nat = d["env"][0], d["physics"][0], d["native"]
    assert [(r["backend"], r["batch"]) for r in d["env"]] == [("mjx", 2), ("native", 2)]
    assert [(r["backend"], r["batch"]) for r in d["train"]] == [("mjx", 2), ("native", 2)]
    assert all(r["control_steps_per_s"] > 0 for r in d["env"] + d["train"])
    assert env["batch"] == 2 and env["control_steps_per_s"] > 0
    assert env["physics_steps_per_s"] == env["control_steps_per_s"] * d["physics_substeps"]
    assert phys["physics_steps_per_s"] > 0 and nat["physics_steps_per_s"] > 0 and nat["threads"] == 1
    assert env["state_bytes_per_env"] > 1000  # mjx.Data + task state of one env
    assert d["environment"]["jax"] and "device" in d["environment"]
    train = d["train"][0]
    assert train["batch"] == 2 and train["control_steps_per_s"] > 0 and train["reset_s"] > 0
    replay = d["physics_env_states"][0]
    assert replay["batch"] == 2 and replay["physics_steps_per_s"] > 0
    assert replay["env_over_physics"] == pytest.approx(env["wall_s"] / replay["wall_s"])
    solver = d["solver"][0]
    assert d["solver_iterations"] == 8 and solver["iterations"] == 2 and solver["control_steps_per_s"] > 0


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
