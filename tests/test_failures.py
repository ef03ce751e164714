"""crane_mjx.study.failures: each episode in one outcome category, from the runner's traces (no simulation)."""

import numpy as np
import pytest

from crane_mjx.sim import terminations
from crane_mjx.study import failures
from crane_mjx.study.runner import EpisodeBatch


def _batch() -> EpisodeBatch:
    """Five episodes of 10 steps, one per category: segments A 0-2, B 3-5, C 6-9 where they get that far."""
    steps, n = 10, 5
    segment = np.repeat(np.array([0, 0, 0, 1, 1, 1, 2, 2, 2, 2], np.float32)[:, None], n, axis=1)
    lengths = np.array([10, 3, 5, 10, 10])  # ep 1 ends in A, ep 2 in B
    alive = np.arange(steps)[:, None] < lengths[None, :]
    height = np.zeros((steps, n), np.float32)
    height[6:, 0] = 0.8  # lifted level
    height[6:, 4] = 0.7  # lifted, but tilted
    tilt = np.zeros((steps, n), np.float32)
    tilt[6:, 4] = np.radians(20.0)
    ref = np.zeros((steps, n, 3), np.float32)
    tcp = np.zeros((steps, n, 3), np.float32)
    tcp[3:6, :, 2] = -0.01  # 10 mm below the reference in B
    tcp[5, 0, 2] = -0.02  # ep 0: 20 mm below at the end of B
    tcp[3:6, :, 0] = 0.003  # 3 mm off horizontally
    swing = np.full((steps, n), np.radians(2.0), np.float32)
    swing[4, 2] = np.radians(7.0)
    names = list(terminations.TERMS)
    cause = np.array([names.index(c) for c in ("time_limit", "reference_out_of_range", "tube_violations")] + [4, 4])
    return EpisodeBatch(
        traces={
            "segment": segment,
            "container_height": height,
            "container_tilt": tilt,
            "tcp": tcp,
            "ref": ref,
            "swing_angle": swing,
        },
        alive=alive,
        success=np.array([True, False, False, False, False]),
        length=lengths,
        cause=cause,
        side=np.array([1, 1, -1, -1, 1], np.float32),
        lift_step=np.array([6, -1, -1, 6, 6]),
        wall_time=0.0,
        compile_time=0.0,
    )


def test_every_episode_falls_in_the_category_its_traces_show():
    f = failures.episode_features(_batch())
    assert [failures.CATEGORIES[i] for i in f["category"]] == [
        "lifted",
        "ended_in_a",
        "ended_in_b",
        "rings_missed",
        "lifted_unlevel",
    ]
    np.testing.assert_allclose(f["sag_end_of_b_m"], [-0.02, np.nan, -0.01, -0.01, -0.01], atol=1e-7)
    np.testing.assert_allclose(f["sag_b_mean_m"][[0, 3]], [-0.04 / 3, -0.01], atol=1e-7)
    assert np.isnan(f["sag_b_mean_m"][1])  # never in B
    np.testing.assert_allclose(f["xy_error_b_mean_m"][[0, 2]], 0.003, atol=1e-7)
    np.testing.assert_allclose(f["swing_max_deg"], [2, 2, 7, 2, 2], atol=1e-5)
    np.testing.assert_allclose(f["container_tilt_at_max_height_deg"][[0, 4]], [0, 20], atol=1e-4)
    np.testing.assert_allclose(f["length_s"][1], 3 * failures.CONTROL_DT)

    summary = failures.summarize(f)
    cats = summary["categories"]
    assert summary["episodes"] == 5 and sum(c["count"] for c in cats.values()) == 5
    assert cats["ended_in_a"]["causes"] == {"reference_out_of_range": 1}
    assert cats["ended_in_b"]["causes"] == {"tube_violations": 1} and cats["ended_in_b"]["right"] == 1
    assert cats["lifted_unlevel"]["container_height_max_m"] == pytest.approx(0.7)
    table = failures.markdown(
        [
            {
                "controller": "c",
                "group": "scale_0.1_0.49",
                "summary": summary,
                "sag_end_of_b_mm": failures._sag_by_outcome(f),
            }
        ]
    )
    assert (
        "| c | 0.1–0.49 (soft) | 1 | 1 (reference_out_of_range 1) | 1 (tube_violations 1) | 1 | 1 | -20 / -10 |"
        in table
    )


def test_no_full_system_policy_gives_one_line(tmp_path, capsys):
    assert failures.main(["--policies", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "holds no tracking_antiswing_rrl* policy" in err
    assert failures.main(["--policies", str(tmp_path), "--lift-bias", "-0.01"]) == 2
    assert "--lift-bias" in capsys.readouterr().err


@pytest.mark.slow(seconds=25)
def test_failures_cli_classifies_the_sweeps_episodes(tmp_path, capsys):
    """Two episodes of the training group, the nominal controller, an untrained (zero-residual) policy and a
    zero lift bias: the same episodes, so the same outcomes; the files it writes."""
    import json

    from test_evaluate import STEPS, untrained_policy_run

    untrained_policy_run(tmp_path / "policies" / "tracking_antiswing_rrl")
    out = tmp_path / "out"
    args = ["--policies", str(tmp_path / "policies"), "--episodes", "2", "--episode-steps", str(STEPS)]
    args += ["--groups", "scale_0.5_1.5", "--lift-bias", "0", "--out", str(out), "--no-progress"]
    assert failures.main(args) == 0
    report = json.loads((out / "failures.json").read_text())
    assert [r["kind"] for r in report["results"]] == ["nominal", "policy", "scripted"]
    outcomes = {tuple(r["episode_category"]) for r in report["results"]}
    assert len(outcomes) == 1 and all(c in failures.CATEGORIES for c in outcomes.pop())
    assert (out / "failures.png").stat().st_size > 10_000 and "| tracking_antiswing (nominal) |" in (
        out / "failures.md"
    ).read_text()
