"""Rendering (crane_mjx.viz): bad flags and a missing OpenGL library give one line; a short native episode
renders frames that are not blank, change over time, carry the episode's own values in the overlay, and come
from the same episode as evaluate's; the command writes a playable MP4 / GIF and its record.

The rendered tests use the native back-end and short episodes (a few seconds of compilation each)."""

from __future__ import annotations

import ctypes.util
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import crane_mjx  # noqa: F401
from crane_mjx.viz import gl, scene
from crane_mjx.viz import render as render_cli

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
POLICY = os.path.join(ROOT, "experiments", "policies", "tracking_antiswing_rrl")


@pytest.mark.parametrize(
    "argv, flag",
    [
        (["--fps", "7"], "--fps"),
        (["--fps", "0"], "--fps"),
        (["--width", "63"], "--width"),
        (["--height", "101"], "--height"),
        (["--episode", "300"], "--episode"),
        (["--episode", "-1"], "--episode"),
        (["--episode", "best"], "--episode"),
        (["--episode", "gained"], "--episode gained needs --compare"),
        (["--compare"], "--compare needs --policy"),
        (["--episodes", "0"], "--episodes"),
        (["--start", "5", "--end", "2"], "--end"),
        (["--start", "-1"], "--start"),
        (["--scale-range", "0", "1"], "--scale-range"),
        (["--out", "video.avi"], "--out"),
        (["--out", "no/such/folder/v.mp4"], "--out"),
        (["--view", "top"], "--view"),
        (["--backend", "gpu"], "--backend"),
        (["--set", "perception"], "--set needs KEY=VALUE"),
    ],
)
def test_bad_flags_give_one_line(argv, flag, capsys):
    try:
        code = render_cli.main(argv)
    except SystemExit as exit_:  # argparse's own checks (choices) exit
        code = exit_.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error:")
    assert flag in err


def test_compare_runs_the_nominal_under_the_policys_conditions():
    """--compare with a policy trained under hydraulics: the nominal row runs under hydraulics too (a pair
    under different conditions would say nothing), and --set changes both rows."""
    from crane_mjx.fields import replace
    from crane_mjx.learn.ppo_config import paper

    class HydraulicPolicy:
        train_config = paper("tracking_antiswing_rrl")
        env_config = replace(train_config.env, **{"actuator.model": "hydraulic"})
        fn = None

    args = render_cli.parse_args(["--compare", "--set", "perception.enabled=true", "--policy", "p"])
    rows = render_cli.build_rows(args, HydraulicPolicy())
    assert [r["name"] for r in rows] == ["nominal", "policy"]
    for row in rows:
        assert row["env"].cfg.actuator.model == "hydraulic" and row["env"].cfg.perception.enabled
    assert not rows[0]["env"].cfg.residual.enabled and rows[1]["env"].cfg.residual.enabled


def test_missing_egl_library_names_the_packages(monkeypatch):
    """Without libEGL (here: find_library answers None) prepare() stops before mujoco loads, naming the packages."""
    monkeypatch.setenv("MUJOCO_GL", "egl")
    monkeypatch.delitem(sys.modules, "mujoco", raising=False)  # as in a fresh `python -m crane_mjx.render`
    monkeypatch.setattr(ctypes.util, "find_library", lambda name: None)
    with pytest.raises(gl.RenderSetupError) as err:
        gl.prepare()
    assert "libegl1 libegl-mesa0 libgl1-mesa-dri" in str(err.value) and "\n" not in str(err.value)


@pytest.mark.skipif(ctypes.util.find_library("OSMesa") is not None, reason="libOSMesa is installed here")
def test_render_without_osmesa_fails_in_one_line(tmp_path):
    """A real missing library: MUJOCO_GL=osmesa where libosmesa6 is not installed (import mujoco itself would fail)."""
    env = dict(os.environ, MUJOCO_GL="osmesa")
    proc = subprocess.run(
        ["timeout", "120", sys.executable, "-m", "crane_mjx.render", "--out", str(tmp_path / "v.mp4")],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "libosmesa6" in lines[0] and "Traceback" not in proc.stderr
    assert not (tmp_path / "v.mp4").exists()


def test_camera_and_overlay_maths():
    # container yaw from its free-joint quaternion (w, x, y, z) about z
    yaw = 0.7
    qpos = np.zeros(7)
    qpos[:3] = (1.0, 6.0, 0.0)
    qpos[3:] = (np.cos(yaw / 2), 0, 0, np.sin(yaw / 2))
    pos, got = scene.container_pose(qpos, 0)
    assert np.allclose(pos, (1, 6, 0)) and got == pytest.approx(yaw)
    # the wide camera looks back from beyond the container: its position lies farther out than the container
    cam = scene.wide_camera(np.array([0.0, 6.0, 0.0]))
    az, el = np.radians(cam.azimuth), np.radians(cam.elevation)
    forward = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    position = np.asarray(cam.lookat) - cam.distance * forward
    assert position[1] > 6.0 and position[2] > 2.0
    traces = {
        "container_height": np.array([[0.0], [0.03], [0.6]]),
        "segment": np.array([[1.0], [2.0], [2.0]]),
        "swing_angle": np.radians([[1.0], [2.0], [3.0]]),
        "tracking_error": np.array([[0.01], [0.02], [0.03]]),
        "lifted": np.array([[False], [False], [True]]),
    }
    values = [scene.overlay_values(traces, 0, t, 0.02) for t in range(3)]
    assert [v["hooked"] for v in values] == [False, True, True]
    assert [v["lifted"] for v in values] == [False, False, True]
    assert values[2]["swing_deg"] == pytest.approx(3.0) and values[1]["time_s"] == pytest.approx(0.04)
    assert scene.overlay_lines(values[0], "t", None)[1][0].endswith("B: insertion")


@pytest.fixture(scope="module")
def short_native_episodes():
    """8 short native episodes of the nominal controller (evaluate's path) and episode 5 alone, with its qpos."""
    from crane_mjx.fields import replace
    from crane_mjx.sim.config import PRESETS, validate
    from crane_mjx.sim.env import CraneLiftEnv
    from crane_mjx.study.runner import run_episodes

    cfg = validate(replace(PRESETS["tracking_antiswing"](), backend="native", **{"termination.episode_steps": 60}))
    env = CraneLiftEnv(cfg)
    all_eight = run_episodes(env, 0, 8, progress=False)
    alone = run_episodes(env, 0, 8, episodes=[5], record_qpos=True, progress=False)
    return env, all_eight, alone


@pytest.mark.slow(seconds=20)
def test_recorded_episode_is_the_study_episode(short_native_episodes):
    """run_episodes(episodes=[5]) is episode 5 of the 8 (side, start, randomisation): traces equal to float32."""
    env, all_eight, alone = short_native_episodes
    assert alone.side[0] == all_eight.side[5] == -1.0
    for key in ("tracking_error", "swing_angle", "container_height", "segment"):
        np.testing.assert_allclose(alone.traces[key][:, 0], all_eight.traces[key][:, 5], rtol=1e-5, atol=1e-6)
    assert alone.traces["qpos"].shape == (60, 1, env.model.nq)
    assert bool(alone.traces["lifted"][-1, 0]) == bool(alone.success[0])


@pytest.mark.slow(seconds=5)
def test_frames_are_not_blank_and_change_over_time(short_native_episodes):
    env, _, alone = short_native_episodes
    gl_backend = gl.prepare()
    renderer = scene.EpisodeRenderer(
        scene.render_model(env.cfg.model_path), env.model.container_qpos, 160, 120, backend=gl_backend
    )
    try:
        qpos = alone.traces["qpos"][:, 0]
        start, yaw = scene.container_pose(qpos[0], env.model.container_qpos)
        frames = [renderer.frame(qpos[t], start, yaw) for t in (0, 30, 59)]
    finally:
        renderer.close()
    for wide, close in frames:
        assert wide.shape == close.shape == (120, 160, 3) and wide.dtype == np.uint8
        assert wide.std() > 10 and close.std() > 10  # a scene, not a blank image
    # the crane moves: later wide frames differ from the first
    assert np.mean(np.abs(frames[2][0].astype(int) - frames[0][0].astype(int))) > 0.5
    # the same state renders the same image (replaying does not depend on what was drawn before)
    renderer2 = scene.EpisodeRenderer(
        scene.render_model(env.cfg.model_path), env.model.container_qpos, 160, 120, backend=gl_backend
    )
    try:
        again = renderer2.frame(qpos[59], start, yaw)
    finally:
        renderer2.close()
    np.testing.assert_array_equal(again[0], frames[2][0])


@pytest.mark.slow(seconds=10)
def test_render_command_writes_video_and_record(tmp_path, capsys, short_native_episodes):
    import imageio.v2 as imageio

    from crane_mjx.sim import terminations

    out = tmp_path / "clip.gif"
    code = render_cli.main(
        [
            "--backend",
            "native",
            "--episode",
            "5",
            "--episodes",
            "8",
            "--episode-steps",
            "60",
            "--fps",
            "5",
            "--width",
            "128",
            "--height",
            "96",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert code == 0, capsys.readouterr().err
    record = json.loads((tmp_path / "clip.gif.json").read_text())
    frames = imageio.mimread(out)
    assert len(frames) == record["frames"] == 6  # 60 steps of 0.02 s at 5 frames/s
    assert frames[0].shape[:2] == (96, 256)  # wide | close
    # the rendered episode's outcome is episode 5's in evaluate's batch of 8 (the fixture, the same env config)
    _, all_eight, _ = short_native_episodes
    nominal = record["outcome"]["nominal"]
    assert record["side"] == "right"
    assert nominal["success"] == bool(all_eight.success[5]) and nominal["length_steps"] == int(all_eight.length[5])
    assert nominal["termination"] == list(terminations.TERMS)[int(all_eight.cause[5])]
    assert record["bytes"] == out.stat().st_size and record["frames_per_s"] > 0
    assert not [p for p in tmp_path.iterdir() if ".tmp" in p.name]


@pytest.mark.slow(seconds=20)
def test_compare_stacks_nominal_over_the_policy(tmp_path, capsys):
    import imageio.v2 as imageio

    out = tmp_path / "compare.mp4"
    code = render_cli.main(
        [
            "--policy",
            POLICY,
            "--compare",
            "--backend",
            "native",
            "--episode",
            "1",
            "--episodes",
            "8",
            "--episode-steps",
            "20",
            "--fps",
            "10",
            "--view",
            "wide",
            "--width",
            "128",
            "--height",
            "96",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert code == 0, capsys.readouterr().err
    record = json.loads((tmp_path / "compare.mp4.json").read_text())
    assert set(record["outcome"]) == {"nominal", "policy"} and record["policy"]["step"] > 0
    reader = imageio.get_reader(out)
    frames = [f for f in reader]
    reader.close()
    assert len(frames) == record["frames"] == 4 and frames[0].shape[:2] == (192, 128)  # two rows, one view
