"""The paper-table metrics on synthetic trajectories with answers worked out by hand."""

import pathlib

import numpy as np
import pytest

from crane_mjx.study import metrics, tables
from crane_mjx.study.runner import split_sides


def test_two_stage_mean_std_weights_episodes_equally():
    # episode 0: 10 alive steps of 1.0; episode 1: 2 alive steps of 3.0 (then done) -> means 1 and 3
    T = 10
    x = np.zeros((T, 2))
    x[:, 0] = 1.0
    x[:2, 1] = 3.0
    x[2:, 1] = 99.0  # after done: must be ignored
    alive = np.zeros((T, 2), bool)
    alive[:, 0] = True
    alive[:2, 1] = True
    out = metrics.two_stage(x, alive, window=(3, 7))
    assert out["mean"] == pytest.approx(2.0)  # (1 + 3) / 2, not the step-weighted 1.33
    assert out["std"] == pytest.approx(1.0)  # population std of {1, 3}
    # window [3, 7) = 1-based steps 3..6 = rows 2..5: only episode 0 is alive there
    assert out["n_window"] == 1
    assert out["mean_window"] == pytest.approx(1.0)
    assert out["std_window"] == pytest.approx(0.0)


def test_window_is_one_based_half_open():
    alive = np.ones((10, 1), bool)
    mask = metrics.window_mask(alive, (3, 5))
    assert np.nonzero(mask[:, 0])[0].tolist() == [2, 3]  # steps 3 and 4
    x = np.arange(1, 11, dtype=float)[:, None]  # value = step number
    assert metrics.two_stage(x, alive, (3, 5))["mean_window"] == pytest.approx(3.5)


def test_swing_at_lift_and_degrees():
    T, B = 20, 3
    swing = np.zeros((T, B))
    swing[5, 0] = np.radians(2.0)
    swing[7, 1] = np.radians(4.0)
    alive = np.ones((T, B), bool)
    lift = np.array([5, 7, -1])  # episode 2 never reached segment C
    m = metrics.paper_metrics(
        np.zeros((T, B)),
        swing,
        np.zeros((T, B)),
        alive,
        lift,
        np.array([True, False, False]),
        np.array([1.0, -1.0, -1.0]),
        window=(1, 21),
    )
    sw = m["swing_angle_deg"]
    assert sw["n_lift"] == 2
    assert sw["mean_at_lift"] == pytest.approx(3.0)
    assert sw["std_at_lift"] == pytest.approx(1.0)
    assert m["success_rate"] == pytest.approx(1 / 3)
    assert m["success_left"] == 1.0 and m["success_right"] == 0.0
    assert (m["episodes_left"], m["episodes_right"]) == (1, 2)


def test_no_episode_in_window_gives_none():
    alive = np.zeros((10, 2), bool)
    alive[:3] = True
    out = metrics.two_stage(np.ones((10, 2)), alive, (5, 8))
    assert out["n_window"] == 0 and out["mean_window"] is None and out["std_window"] is None


def test_wilson_interval_known_values():
    lo, hi = metrics.wilson_interval(0, 10)
    assert lo == pytest.approx(0.0, abs=1e-12) and hi == pytest.approx(0.2775, abs=1e-4)
    lo, hi = metrics.wilson_interval(150, 300)
    assert lo == pytest.approx(0.4437, abs=1e-4) and hi == pytest.approx(0.5563, abs=1e-4)
    assert metrics.wilson_interval(0, 0) == (0.0, 1.0)


def test_mcnemar_exact():
    a = np.array([True] * 10 + [False] * 10)
    b = np.array([True] * 10 + [True] * 8 + [False] * 2)  # b lifts 8 episodes a missed, a none that b missed
    t = metrics.mcnemar_exact(a, b)
    assert (t["a_only"], t["b_only"]) == (0, 8)
    assert t["p_value"] == pytest.approx(2 / 2**8)
    assert metrics.mcnemar_exact(a, a)["p_value"] == 1.0
    with pytest.raises(ValueError):
        metrics.mcnemar_exact(a, b[:5])


def test_left_right_split():
    sides = split_sides(300, "both")
    assert (sides[:150] > 0).all() and (sides[150:] < 0).all()
    assert (split_sides(7, "left") > 0).all() and (split_sides(7, "right") < 0).all()


def _fake_result(configuration, group, rate):
    n = 10
    success = [i < int(rate * n) for i in range(n)]
    stats = {"mean": 0.05, "std": 0.01, "mean_window": 0.02, "std_window": 0.005, "n_window": n}
    return {
        "configuration": configuration,
        "group": group,
        "scale_range": [0.5, 1.5],
        "episodes": n,
        "seed": 0,
        "policy": None,
        "success": success,
        "metrics": {
            "tracking_error_m": stats,
            "tube_delta_m": stats,
            "swing_angle_deg": {
                "mean_at_lift": 2.0,
                "std_at_lift": 1.0,
                "mean_window": 3.0,
                "std_window": 1.5,
                "n_lift": n,
                "n_window": n,
            },
            "success_rate": rate,
            "success_ci95": list(metrics.wilson_interval(int(rate * n), n)),
            "success_left": rate,
            "success_right": rate,
        },
    }


def test_tables_layout(tmp_path):
    results = [
        _fake_result(c, "scale_0.5_1.5", r)
        for c, r in (
            ("tracking", 0.5),
            ("tracking_rrl", 0.8),
            ("tracking_antiswing", 0.6),
            ("tracking_antiswing_rrl", 0.9),
        )
    ]
    results.append(_fake_result("tracking_antiswing_rrl", "scale_0.1_0.49", 0.4))
    md = tables.markdown(
        results,
        {"command": "x", "git_commit": "abc", "seed": 0, "episodes": 10, "environment": {}, "sweep_wall_time_s": 60},
    )
    assert "## Table 3" in md and "## Table 4" in md
    assert "| • | – | • |" in md  # tracking + RRL row of the ablation table
    assert "50.0 % (" in md and "90.0 % (" in md
    assert "tracking_rrl vs tracking | scale_0.5_1.5 | 50.0 % → 80.0 % | 3 | 0 |" in md
    tables.write_csv(results, tmp_path / "r.csv")
    lines = (tmp_path / "r.csv").read_text().splitlines()
    assert len(lines) == 6 and lines[0].startswith("configuration,group")


def test_summary_of_the_residual_covers_only_its_alive_steps():
    from crane_mjx.study.runner import EpisodeBatch, summarize

    T, B = 6, 2
    zeros = np.zeros((T, B))
    applied = zeros.copy()
    applied[2:5, :] = 1.0  # the residual acts on steps 2..4 of both episodes
    vz = np.where(applied > 0, 0.01, 0.0)
    vz[4, 1] = 0.07  # episode 1 has ended before step 4: must not count
    alive = np.ones((T, B), bool)
    alive[4:, 1] = False
    traces = {
        "tracking_error": zeros,
        "tube_delta": zeros,
        "swing_angle": zeros,
        "residual_applied": applied,
        "residual_tcp_vz": vz,
    }
    batch = EpisodeBatch(
        traces=traces,
        alive=alive,
        success=np.array([True, False]),
        length=np.array([6, 4]),
        cause=np.zeros(B, int),
        side=np.array([1, -1]),
        lift_step=np.array([5, -1]),
        wall_time=1.0,
        compile_time=0.0,
    )
    s = summarize(batch)
    assert s["residual_tcp_vz_mean_mps"] == pytest.approx(0.01)  # 5 alive acting steps, all 0.01
    assert s["residual_steps_share"] == pytest.approx(5 / 10)
    traces["residual_applied"] = zeros
    assert summarize(batch)["residual_tcp_vz_mean_mps"] is None  # no residual: no number


def _study(folder, runs):
    """A minimal sweep output: sweep.json and one JSON per run (configuration, group, successes)."""
    import json

    folder.mkdir()
    names = []
    for configuration, group, success in runs:
        n = len(success)
        k = sum(success)
        metric = {"mean": 0.05, "mean_at_lift": 3.0, "mean_window": 2.0}
        result = {
            "configuration": configuration,
            "group": group,
            "seed": 0,
            "episodes": n,
            "scale_range": [0.5, 1.5],
            "success": success,
            "metrics": {
                "success_rate": k / n,
                "success_ci95": list(metrics.wilson_interval(k, n)),
                "tracking_error_m": metric,
                "tube_delta_m": metric,
                "swing_angle_deg": metric,
            },
        }
        names.append(f"{configuration}__{group}")
        (folder / f"{names[-1]}.json").write_text(json.dumps(result))
    (folder / "sweep.json").write_text(
        json.dumps(
            {"runs": names, "seed": 0, "episodes": 4, "command": "x", "git_commit": "abc", "sweep_wall_time_s": 60.0}
        )
    )


def test_backend_comparison_counts_paired_outcomes(tmp_path, capsys):
    from crane_mjx.study import compare

    g = "scale_0.5_1.5"
    _study(
        tmp_path / "a",
        [
            ("tracking_antiswing", g, [True, True, False, False]),
            ("tracking_antiswing_rrl", g, [True, True, True, False]),
        ],
    )
    _study(
        tmp_path / "b",
        [
            ("tracking_antiswing", g, [True, False, True, False]),
            ("tracking_antiswing_rrl", g, [True, True, True, True]),
        ],
    )
    report = compare.compare(tmp_path / "a", tmp_path / "b")
    nominal, rrl = report["agreement"]
    assert (nominal["same_outcome"], nominal["only_a"], nominal["only_b"]) == (2, 1, 1)
    assert (rrl["same_outcome"], rrl["only_a"], rrl["only_b"]) == (3, 0, 1)
    (transfer,) = report["transfer"]
    assert transfer["a"]["gain"] == pytest.approx(0.25) and transfer["b"]["gain"] == pytest.approx(0.5)
    assert (transfer["b"]["only_rrl"], transfer["b"]["only_nominal"]) == (2, 0)
    assert "| tracking_antiswing_rrl | scale_0.5_1.5 |" in compare.markdown(report)
    pair = [
        str(tmp_path / "a" / f"tracking_antiswing__{g}.json"),
        str(tmp_path / "b" / f"tracking_antiswing_rrl__{g}.json"),
    ]
    line = compare.paired_runs(*map(pathlib.Path, pair))
    assert "only by the first: 0, only by the second: 2" in line
    assert compare.main([*pair, "--out", str(tmp_path / "pair.md")]) == 0  # two runs' JSONs: the line in --out
    assert (tmp_path / "pair.md").read_text() == line + "\n"
    assert compare.main([*pair, "--json", str(tmp_path / "pair.json")]) == 2 and not (tmp_path / "pair.json").exists()
    assert "--json needs two sweep folders" in capsys.readouterr().err
    assert compare.main([str(tmp_path / "a"), str(tmp_path / "missing")]) == 2
    assert "holds no sweep.json" in capsys.readouterr().err


def test_tables_list_every_policy_of_a_configuration_apart_from_the_main_tables():
    g = "scale_0.5_1.5"

    def run(configuration, success, tag=""):
        n, k = len(success), sum(success)
        m = {"success_rate": k / n, "success_ci95": list(metrics.wilson_interval(k, n))}
        m["success_left"], m["success_right"] = sum(success[:2]) / 2, sum(success[2:]) / 2
        policy = {"path": f"p/{configuration}{'__' + tag if tag else ''}", "step": 10, "variant": configuration}
        return {
            "configuration": configuration,
            "group": g,
            "policy_tag": tag,
            "success": success,
            "metrics": m,
            "policy": policy if configuration.endswith("_rrl") else None,
        }

    nominal = run("tracking_antiswing", [True, False, False, False])
    results = [
        nominal,
        run("tracking_antiswing_rrl", [True, True, False, False]),
        run("tracking_antiswing_rrl", [True, True, True, True], "seed1"),
        run("tracking_antiswing_rrl", [True, True, True, False], "seed2"),
    ]
    lines = tables.policy_spread_lines(results)
    body = "\n".join(lines)
    assert "| tracking_antiswing_rrl | scale_0.5_1.5 | seed1 | p/tracking_antiswing_rrl__seed1 step 10 |" in body
    assert "+75.0 (3 / 0, p 0.25)" in body  # seed1 against the nominal: 4 of 4 vs 1 of 4
    assert "| 100.0 / 50.0 | +50.0 (2 / 0, p 0.5) | 90.0 (T3) / 91.7 (T4) |" in body  # seed2: sides, the paper
    assert "mean 75.0 %, s.d. 25.0, 50.0–100.0" in body
    assert tables.policy_spread_lines(results[:2]) == []  # one policy: nothing to spread
    # the main tables ignore the tagged runs
    assert tables.paired_lines(results) == tables.paired_lines(results[:2])


def test_sweep_plans_the_rrl_runs_of_further_policies(tmp_path):
    from crane_mjx.study import plan, sweep

    for name in (
        "tracking_antiswing_rrl",
        "tracking_antiswing_rrl__seed1",
        "tracking_antiswing_rrl__seed2",
        "tracking_rrl__seed7",
        "unrelated",
    ):
        (tmp_path / name).mkdir()
    tags = {v: sweep.policy_tags(tmp_path, v) for v in ("tracking_rrl", "tracking_antiswing_rrl")}
    assert tags == {"tracking_rrl": ["seed7"], "tracking_antiswing_rrl": ["seed1", "seed2"]}
    base = {r.name for r in plan.plan(300, 0, 40, False)}
    extra = [r for r in plan.plan(300, 0, 40, False, tags) if r.name not in base]
    assert sorted(r.name for r in extra) == sorted(
        [f"tracking_antiswing_rrl__{g}__seed{k}" for k in (1, 2) for g in tables.GROUPS]
        + ["tracking_rrl__scale_0.5_1.5__seed7"]
    )
    # with a robustness curve, every further full-system policy gets the curve's bins too
    base = {r.name for r in plan.plan(300, 2, 40, False)}
    extra = [r for r in plan.plan(300, 2, 40, False, tags) if r.name not in base and r.group.startswith("curve")]
    assert sorted(r.name for r in extra) == [
        f"tracking_antiswing_rrl__curve0{i}__seed{k}" for i in (0, 1) for k in (1, 2)
    ]
    assert {r.episodes for r in extra} == {40}


def test_robustness_figure_draws_the_seeds_mean_and_range_or_one_policys_wilson_band():
    from crane_mjx.study import figures

    def row(configuration, lo, rate, tag=""):
        m = {"success_rate": rate, "success_ci95": [rate - 0.1, rate + 0.05], "tracking_error_m": {"mean": 0.05}}
        return {"configuration": configuration, "policy_tag": tag, "scale_range": [lo, lo + 0.5], "metrics": m}

    curve = [row("tracking_antiswing", lo, 0.5) for lo in (0.5, 1.0)]
    curve += [row("tracking_antiswing_rrl", lo, r, tag) for lo in (0.5, 1.0) for r, tag in ((0.8, ""), (1.0, "seed1"))]
    fig = figures.robustness_figure(curve)
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("mean of 2 seeds" in t for t in labels) and any("Wilson 95 %" in t for t in labels)
    lines = {line.get_label(): line.get_ydata() for line in ax.get_lines()}
    (full,) = [y for label, y in lines.items() if "mean of 2 seeds" in label]
    np.testing.assert_allclose(full, [90.0, 90.0])  # the mean of 80 and 100 in each bin
    bands = [c.get_paths()[0].vertices[:, 1] for c in ax.collections if c.get_paths()]
    assert any(np.isclose(v.min(), 80.0) and np.isclose(v.max(), 100.0) for v in bands)  # the seeds' range
    figures._plt().close(fig)


def test_tables_are_rewritten_from_a_studys_jsons_with_the_same_numbers(tmp_path, capsys):
    import re
    import shutil

    study = pathlib.Path(__file__).resolve().parents[1] / "experiments" / "results_paper_native"
    copy = tmp_path / "study"
    copy.mkdir()
    for path in study.glob("*.json"):
        shutil.copy(path, copy / path.name)
    assert tables.main([str(copy)]) == 0
    text = (copy / "tables.md").read_text()
    assert "Rewritten from the run JSONs by `python -m crane_mjx.study.tables" in text
    rates = sorted(re.findall(r"\d+\.\d % \(\d+\.\d–\d+\.\d\)", text))
    assert rates == sorted(re.findall(r"\d+\.\d % \(\d+\.\d–\d+\.\d\)", (study / "tables.md").read_text()))
    assert tables.main([str(tmp_path / "missing")]) == 2
    assert "holds no sweep.json" in capsys.readouterr().err
