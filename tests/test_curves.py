"""Time-to-train (crane_mjx.curves) on hand-made histories: plateau = mean of the last evaluations,
first evaluation reaching 90 % of the plateau and of the gain, 'never', and clear CLI errors."""

import json

import pytest

from crane_mjx.learn import curves


def _history(successes, dt=60.0, steps=1000):
    return [{"step": i * steps, "wall_time_s": (i + 1) * dt, "success": s} for i, s in enumerate(successes)]


def test_plateau_is_the_mean_of_the_last_fifth_but_at_least_three():
    h = _history([0.5, 0.6, 0.7, 0.8, 0.9, 0.8, 0.9, 1.0, 0.9, 0.8])  # 10 evals -> last 3 (20 % = 2 < 3)
    mean, sd, n = curves.plateau(h)
    assert n == 3 and mean == pytest.approx(0.9) and sd == pytest.approx((2 / 3 * 0.01) ** 0.5)
    mean, _, n = curves.plateau(_history([0.1] * 15 + [0.5] * 5), window=0.25)  # 20 evals, 25 % -> 5
    assert n == 5 and mean == pytest.approx(0.5)


def test_time_to_fraction_of_plateau_and_of_gain():
    h = _history([0.5, 0.6, 0.7, 0.8, 0.9, 0.8, 0.9, 1.0, 0.9, 0.8])
    t = curves.time_to_train(h)
    # 90 % of the 0.9 plateau = 0.81: first reached by the 0.9 at index 4 (0.8 < 0.81)
    assert t["of_plateau"]["threshold"] == pytest.approx(0.81)
    assert (t["of_plateau"]["step"], t["of_plateau"]["wall_time_s"]) == (4000, 300.0)
    # gain: 0.5 + 0.9 * (0.9 - 0.5) = 0.86: also index 4
    assert t["of_gain"]["threshold"] == pytest.approx(0.86) and t["of_gain"]["step"] == 4000
    assert t["initial_success"] == 0.5 and t["enough_evaluations"]
    # the absolute goal: the first evaluation at or above 95 % (index 7, the 1.0), and never in h2 below
    assert (t["to_goal"]["threshold"], t["to_goal"]["step"], t["to_goal"]["wall_time_s"]) == (0.95, 7000, 480.0)
    # a threshold hit exactly counts as reached; rows without a success are skipped
    h2 = [{"step": 0, "wall_time_s": 1.0, "success": None}] + _history([0.0, 0.45, 0.5, 0.5, 0.5])
    t2 = curves.time_to_train(h2)
    assert t2["evaluations"] == 5 and t2["of_plateau"]["step"] == 1000  # 0.45 = 0.9 * 0.5
    assert t2["to_goal"]["step"] is None and t2["to_goal"]["wall_time_s"] is None


def test_never_reached_and_too_few_evaluations():
    # a run that got worse: the plateau is below the start, its 90 % is reached at once, the gain at once too
    t = curves.time_to_train(_history([0.8, 0.2, 0.2, 0.2]))
    assert t["of_plateau"]["step"] == 0 and not t["enough_evaluations"]
    assert curves.first_reaching(_history([0.1, 0.2]), 0.5) is None
    with pytest.raises(ValueError):
        curves.time_to_train(_history([0.5]), fraction=0.0)
    with pytest.raises(ValueError):
        curves.plateau([{"step": 0, "wall_time_s": 0.0, "success": None}])


def test_cli_table_json_and_errors(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "train_summary.json").write_text(
        json.dumps(
            {
                "device": "cpu:cpu",
                "environment": {"cpu": "AMD EPYC", "cpu_count": 2},
                "history": _history([0.5, 0.6, 0.7, 0.8, 0.9, 0.8, 0.9, 1.0, 0.9, 0.8]),
            }
        )
    )
    out = tmp_path / "t.json"
    assert curves.main([str(run), "--json", str(out)]) == 0
    table = capsys.readouterr().out
    assert "| 90.0 % (" in table and "| 5.0 (4,000) |" in table  # plateau, minutes to 90 % of it (300 s)
    assert "| AMD EPYC, 2 cores |" in table and "| 8.0 (7,000) |" in table  # the CPU; first eval >= 95 % (1.0)
    written = json.loads(out.read_text())
    assert written["runs"][str(run)]["of_gain"]["step"] == 4000
    assert written["runs"][str(run)]["device"] == "AMD EPYC, 2 cores"
    assert curves.device_name({"device": "gpu:NVIDIA H100 80GB HBM3"}) == "NVIDIA H100 80GB HBM3"
    assert written["command"].startswith("python -m crane_mjx.curves")
    assert curves.main([str(tmp_path / "missing")]) == 2
    assert "no train_summary.json" in capsys.readouterr().err
    assert curves.main([str(run), "--fraction", "1.5"]) == 2
