"""Bad values fail early with one readable message; the package sets the XLA CPU flag."""

import json
import os
import pathlib
import subprocess
import sys

import pytest
from conftest import subprocess_env

from crane_mjx.errors import ConfigError
from crane_mjx.fields import replace
from crane_mjx.sim.config import EnvConfig, validate

ROOT = pathlib.Path(__file__).resolve().parent.parent


@pytest.mark.parametrize(
    "changes,fragment",
    [
        ({"pid.omega": (-1.0,) * 7}, "each value of pid.omega must be > 0"),
        ({"admittance.kp": -3.0}, "admittance.kp must be >= 0"),
        ({"randomization.scale_range": (1.5, 0.5)}, "lower bound 1.5 is above upper bound 0.5"),
        ({"randomization.scale_range": (0.0, 1.0)}, "must be > 0 \\(a zero gain is no crane\\)"),
        ({"model_path": "/nonexistent/crane.xml"}, "model file not found"),
        ({"task.side": "middle"}, "task.side must be"),
        ({"physics_substeps": 1}, "too coarse"),
        ({"residual.space": "cartesian"}, "residual.space must be"),
        ({"residual.space": "tcp", "residual.mode": "blend"}, "needs residual.mode 'add'"),
        ({"residual.tcp_scale": (0.05, -0.05, 0.05)}, "each value of residual.tcp_scale must be >= 0"),
        ({"residual.hold_steps": 0}, "residual.hold_steps must be >= 1, got 0"),
    ],
)
def test_validate_rejects(changes, fragment):
    with pytest.raises(ConfigError, match=fragment):
        validate(replace(EnvConfig(), **changes))


def test_unknown_field():
    with pytest.raises(ConfigError, match="unknown config field"):
        replace(EnvConfig(), **{"antiswing.gain": 1.0})


def run_cli(*args, env=None):
    return subprocess.run(
        [sys.executable, "-m", "crane_mjx.rollout", *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env or dict(os.environ),
        timeout=900,
    )


@pytest.mark.parametrize(
    "args,fragment",
    [
        (["--episodes", "0"], "--episodes must be >= 1"),
        (["--episodes", "10", "--batch-size", "0"], "--batch-size must be >= 1"),
        (["--scale-range", "2", "1"], "lower bound 2.0 is above upper bound 1.0"),
        (["--json", "/nonexistent/dir/out.json"], "output folder does not exist"),
    ],
)
def test_cli_bad_values_one_line_error(args, fragment):
    proc = run_cli(*args)
    assert proc.returncode == 2
    assert fragment in proc.stderr
    assert "Traceback" not in proc.stderr


def test_xla_flag_set_unless_user_chose():
    code = "import os, crane_mjx; print(os.environ['XLA_FLAGS'])"
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env).stdout
    assert "--xla_cpu_use_fusion_emitters=false" in out
    env["XLA_FLAGS"] = "--xla_cpu_use_fusion_emitters=true --xla_dump_to=/tmp/x"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env).stdout
    assert out.strip() == "--xla_cpu_use_fusion_emitters=true --xla_dump_to=/tmp/x"
    env["XLA_FLAGS"] = "--xla_dump_to=/tmp/x"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env).stdout
    assert out.strip() == "--xla_dump_to=/tmp/x --xla_cpu_use_fusion_emitters=false"


def test_float32_matmuls_in_float32_unless_user_chose():
    """crane_mjx sets JAX's matmul precision to "highest" (no TF32 on a GPU) whether JAX was imported before it
    or after; a JAX_DEFAULT_MATMUL_PRECISION of the user's own wins."""
    env = {k: v for k, v in os.environ.items() if k != "JAX_DEFAULT_MATMUL_PRECISION"}
    for code in ("import crane_mjx, jax", "import jax, crane_mjx"):
        code += "; print(jax.config.jax_default_matmul_precision)"
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env).stdout
        assert out.strip() == "highest", (code, out)
    env["JAX_DEFAULT_MATMUL_PRECISION"] = "default"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env).stdout
    assert out.strip() == "default"


@pytest.mark.slow(seconds=15)
def test_rollout_cli_end_to_end(tmp_path):
    out = tmp_path / "summary.json"
    png = tmp_path / "episode.png"
    env = subprocess_env()
    proc = run_cli(
        "--episodes",
        "2",
        "--episode-steps",
        "60",
        "--backend",
        "native",
        "--json",
        str(out),
        "--plot",
        str(png),
        "--no-progress",
        env=env,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads(out.read_text())
    assert summary["episodes"] == 2 and 0.0 <= summary["success_rate"] <= 1.0
    assert summary["episode_steps"] == 60
    assert png.stat().st_size > 10_000
    assert "success rate" in proc.stdout


def test_recorded_command_lines_can_be_pasted_back_into_a_shell():
    import shlex

    from crane_mjx.provenance import command_line

    args = [
        "runs/a b",
        "experiments/policies/x",
        "--hardware",
        "one NVIDIA H100 (80 GB)",
        "--set",
        'residual.space="tcp"',
    ]
    line = command_line("crane_mjx.export", args)
    assert line.startswith("python -m crane_mjx.export ")
    assert shlex.split(line)[3:] == args
    assert command_line("crane_mjx.sweep", []) == "python -m crane_mjx.sweep"
