"""The residual policy as ONNX (crane_mjx.learn.onnx_export) and its JAX-free runtime (crane_mjx.deploy)."""

import json
import shutil
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_train import ROOT

from crane_mjx import deploy
from crane_mjx.learn import export, onnx_export, policy

POLICIES = {
    "joint": ROOT / "experiments" / "learning" / "e8_paper_privileged_clip5",  # paper formulation, privileged critic
    "tcp": ROOT / "experiments" / "policies" / "tracking_antiswing_rrl",  # TCP space, gated, held 1 s
}


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = {}
    for space, path in POLICIES.items():
        dest = tmp_path_factory.mktemp(space)
        onnx_export.export_onnx(path, dest)
        out[space] = dest
    return out


@pytest.mark.parametrize("space", sorted(POLICIES))
def test_onnx_residual_matches_the_jax_policy(exported, space):
    """onnxruntime against the JAX policy, scaled and clipped as the env adds it, on observations far outside
    the training range too (the clip and the observation clip are in the file)."""
    pi = policy.load(POLICIES[space])
    rt = deploy.ResidualPolicy(exported[space])
    obs = np.random.default_rng(0).normal(size=(256, 78)).astype(np.float32)
    obs[:8] *= 50.0
    r = pi.env_config.residual
    scale = jnp.asarray(r.tcp_scale if r.space == "tcp" else r.scale)
    expected = np.asarray(scale * jnp.clip(pi.fn(obs), -1.0, 1.0))
    got = rt.residual(obs)
    assert got.shape == (256, 3 if space == "tcp" else 7)
    np.testing.assert_allclose(got, expected, atol=1e-6, rtol=1e-5)
    np.testing.assert_allclose(rt.residual(obs[3]), expected[3], atol=1e-6, rtol=1e-5)  # one observation
    assert np.all(np.abs(rt.action(obs)) <= 1.0 + 1e-6)
    io = json.loads((exported[space] / "policy_io.json").read_text())
    assert io["onnx"]["opset"] == onnx_export.OPSET and io["step"] == pi.step and io["residual_space"] == space


def test_the_runtime_imports_without_jax_mujoco_or_brax():
    code = (
        "import sys; import crane_mjx.deploy; "
        "bad = [m for m in ('jax', 'jaxlib', 'mujoco', 'brax', 'flax') if m in sys.modules]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr


def test_bad_or_mismatched_files_give_one_clear_error(exported, tmp_path):
    with pytest.raises(deploy.DeployError, match="has no policy.onnx"):
        deploy.ResidualPolicy(tmp_path)
    mixed = tmp_path / "mixed"
    shutil.copytree(exported["joint"], mixed)
    shutil.copy2(exported["tcp"] / "policy_io.json", mixed / "policy_io.json")  # another policy's interface
    with pytest.raises(deploy.DeployError, match="different policies"):
        deploy.ResidualPolicy(mixed)
    (mixed / "policy.onnx").write_bytes(b"not a model")
    with pytest.raises(deploy.DeployError, match="not a loadable ONNX model"):
        deploy.ResidualPolicy(mixed)
    rt = deploy.ResidualPolicy(exported["joint"])
    with pytest.raises(deploy.DeployError, match="observation of 77 values"):
        rt.residual(np.zeros(77, np.float32))
    with pytest.raises(deploy.DeployError, match="crane_q has 6 values"):
        deploy.ObservationBuilder().reset(np.zeros(6), np.zeros(7), np.zeros(2), np.zeros(2), np.zeros(3))
    with pytest.raises(deploy.DeployError, match="before reset"):
        deploy.ObservationBuilder().observation(0.0, np.zeros(7), np.zeros(7))
    # the same step number, other parameters: the fingerprint tells them apart
    io = json.loads((exported["joint"] / "policy_io.json").read_text())
    io["onnx"]["params_sha256"] = "0" * 64
    (mixed / "policy.onnx").write_bytes((exported["joint"] / "policy.onnx").read_bytes())
    (mixed / "policy_io.json").write_text(json.dumps(io))
    with pytest.raises(deploy.DeployError, match="different policies"):
        deploy.ResidualPolicy(mixed)


def test_export_cli_onnx_writes_the_files_and_refuses_a_bad_run_in_one_line(tmp_path, capsys):
    assert export.main(["--format", "onnx", str(POLICIES["tcp"]), "--out", str(tmp_path / "o")]) == 0
    assert {p.name for p in (tmp_path / "o").iterdir()} == {"policy.onnx", "policy_io.json", "policy_io.md"}
    capsys.readouterr()
    assert export.main(["--format", "onnx", str(tmp_path / "nothing"), "--out", str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: "), err


def test_observation_builder_reproduces_the_envs_observation():
    """The runtime's builder fed with the env's own signals gives the env's 78 values, at the reset and over a
    few steps (history shift, newest first, padding of a 3-d action)."""
    from crane_mjx.fields import replace
    from crane_mjx.learn.ppo_config import smoke
    from crane_mjx.sim.env import CraneLiftEnv

    env = CraneLiftEnv(replace(smoke().env, backend="native"))
    state = env.reset(jax.random.PRNGKey(3))
    builder = deploy.ObservationBuilder()

    def newest(h):
        return [np.asarray(x[0]) for x in (h.crane_q, h.crane_qd, h.unit_q, h.unit_qd, h.ref_rel)]

    builder.reset(*newest(state.task.history))
    obs = builder.observation(state.obs[63], state.task.prev_u_nor, state.task.prev_action)
    np.testing.assert_array_equal(obs, np.asarray(state.obs))
    step = jax.jit(env.step)
    for i in range(3):
        state = step(state, jnp.full(7, 0.3 * (i + 1)))
        builder.push(*newest(state.task.history))
        obs = builder.observation(state.metrics["tube_delta"], state.task.prev_u_nor, state.task.prev_action)
        np.testing.assert_allclose(obs, np.asarray(state.obs), rtol=0, atol=1e-7)


def test_evaluate_runs_the_onnx_policy_in_the_loop_as_the_jax_one(exported, tmp_path, capsys):
    """crane_mjx.evaluate --policy-onnx: the same episodes, residual from onnxruntime through a host callback,
    give the JAX policy's outcome and tracking error; --policy with --policy-onnx, or a bad folder, one line."""
    from crane_mjx.study import evaluate

    common = ["--backend", "native", "--episodes", "2", "--episode-steps", "40", "--no-progress"]
    out = {}
    for name, flag in (
        ("onnx", ["--policy-onnx", str(exported["joint"])]),
        ("jax", ["--policy", str(POLICIES["joint"])]),
    ):
        assert evaluate.main([*flag, *common, "--json", str(tmp_path / f"{name}.json")]) == 0
        out[name] = json.loads((tmp_path / f"{name}.json").read_text())
    assert out["onnx"]["policy"]["runtime"] == "onnxruntime" and out["jax"]["policy"]["runtime"] == "jax"
    assert out["onnx"]["success"] == out["jax"]["success"]
    te = [out[k]["metrics"]["tracking_error_m"]["mean"] for k in ("onnx", "jax")]
    assert te[0] == pytest.approx(te[1], rel=1e-4)
    capsys.readouterr()
    both = ["--policy", str(POLICIES["joint"]), "--policy-onnx", str(exported["joint"])]
    for argv in (both, ["--policy-onnx", str(tmp_path)]):
        assert evaluate.main([*argv, *common]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and err.startswith("error: "), err
