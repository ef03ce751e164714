"""Evaluation harness: the sweep writes the paper's tables/figures, pairs episodes across configurations,
reuses finished runs, and a rerun from the same seed gives identical numbers."""

import json
import pathlib

import numpy as np
import pytest

from crane_mjx.errors import ConfigError
from crane_mjx.learn import checkpoint
from crane_mjx.learn.ppo_config import TrainConfig, paper
from crane_mjx.study import conditions, evaluate, sweep

STEPS = 60  # short episodes: this tests the machinery, not the controller


def untrained_policy_run(logdir, variant="tracking_antiswing_rrl", cfg: TrainConfig | None = None):
    """A run directory with the zero-initialised residual (what training starts from): acts as 0."""
    from crane_mjx.learn.policy import build_networks, param_template

    cfg = cfg or paper(variant)
    checkpoint.write_config(logdir, cfg)
    template = param_template(build_networks(cfg), cfg.ppo.network)
    checkpoint.save(logdir, 0, template, {"eval/episode_success_at_done": 0.0}, 0.0)
    return logdir


@pytest.mark.slow(seconds=40)
def test_sweep_end_to_end(tmp_path, capsys):
    policies = tmp_path / "policies"
    untrained_policy_run(policies / "tracking_antiswing_rrl")
    untrained_policy_run(policies / "tracking_antiswing_rrl__seed1")  # a further training seed
    out = tmp_path / "results"
    args = [
        "--policies",
        str(policies),
        "--out",
        str(out),
        "--episodes",
        "2",
        "--curve-bins",
        "2",
        "--curve-episodes",
        "2",
        "--episode-steps",
        str(STEPS),
        "--skip-missing-policies",
        "--backend",
        "native",  # the study's bookkeeping is the point; MJX's own episodes are test_regression's
        "--no-progress",
    ]
    assert sweep.main(args) == 0
    for name in (
        "tables.md",
        "results.csv",
        "sweep.json",
        "robustness_curve.json",
        "robustness_curve.png",
        "fig4_trajectory.png",
        "fig5_error_delta.png",
        "fig6_swing.png",
        "tracking_antiswing_rrl__scale_0.5_1.5_traces.npz",
        "tracking_antiswing_rrl__scale_0.5_1.5__seed1_traces.npz",  # Figs. 4-6 draw a band over the seeds
    ):
        assert (out / name).is_file(), name
    full = json.loads((out / "tracking_antiswing_rrl__scale_0.5_1.5.json").read_text())
    nominal = json.loads((out / "tracking_antiswing__scale_0.5_1.5.json").read_text())
    assert full["policy"]["step"] == 0 and full["episodes"] == 2 and full["metrics"]["episodes_left"] == 1
    # same seed -> the same episodes in every configuration; a zero residual changes nothing physical
    assert full["metrics"]["tracking_error_m"] == nominal["metrics"]["tracking_error_m"]
    assert full["metrics"]["swing_angle_deg"] == nominal["metrics"]["swing_angle_deg"]
    # other scale groups draw other parameters from the same episode keys
    soft = json.loads((out / "tracking_antiswing__scale_0.1_0.49.json").read_text())
    assert soft["metrics"]["tracking_error_m"]["mean"] != nominal["metrics"]["tracking_error_m"]["mean"]
    md = (out / "tables.md").read_text()
    assert "## Table 3" in md and "scale_1.51_2.0" in md and "| • | • | – |" in md
    assert len(json.loads((out / "robustness_curve.json").read_text())) == 6  # 2 bins x (full x 2 seeds, nominal)
    assert "tracking_rrl" not in json.loads((out / "sweep.json").read_text())["runs"]

    # a second call reuses every finished run instead of simulating again (16: 3 + 3 full for two seeds,
    # 3 nominal, tracking, 6 curve), but not a training-group run whose traces are missing
    (out / "tracking_antiswing_rrl__scale_0.5_1.5__seed1_traces.npz").unlink()
    capsys.readouterr()
    assert sweep.main(args) == 0
    assert capsys.readouterr().out.count("reusing") == 15
    assert (out / "tracking_antiswing_rrl__scale_0.5_1.5__seed1_traces.npz").is_file()


@pytest.mark.slow(seconds=10)
def test_rerun_with_same_seed_is_identical():
    cfg = conditions.eval_env_config(None, antiswing=False, episode_steps=STEPS, backend="native")
    from crane_mjx.sim.env import CraneLiftEnv

    env = CraneLiftEnv(cfg)
    a, batch_a = evaluate.evaluate(cfg, None, 2, seed=3, batch_size=2, progress=False, env=env)
    b, batch_b = evaluate.evaluate(cfg, None, 2, seed=3, batch_size=2, progress=False, env=env)
    assert b["timing"]["compile_s"] == 0.0  # the second call reused the compiled functions
    assert a["metrics"] == b["metrics"]
    np.testing.assert_array_equal(batch_a.traces["tcp"], batch_b.traces["tcp"])
    c, _ = evaluate.evaluate(cfg, None, 2, seed=4, batch_size=2, progress=False, env=env)
    assert c["metrics"]["tracking_error_m"] != a["metrics"]["tracking_error_m"]
    # a batch size that does not divide the episodes: the last batch is filled up, and an episode's result
    # does not depend on the batch it ran in (same compiled program: batch 2)
    d, batch_d = evaluate.evaluate(cfg, None, 3, seed=3, batch_size=2, progress=False, env=env)
    assert d["timing"]["compile_s"] == 0.0 and len(d["success"]) == 3
    np.testing.assert_array_equal(batch_d.traces["tcp"][:, :2], batch_a.traces["tcp"])
    assert batch_d.traces["tcp"].shape[1] == 3 and not np.array_equal(
        batch_d.traces["tcp"][:, 2], batch_d.traces["tcp"][:, 1]
    )


@pytest.mark.parametrize(
    "episodes,batch", [(1, 1), (150, 150), (151, 76), (200, 100), (300, 150), (302, 101), (600, 150)]
)
def test_default_batch_is_the_fewest_equal_batches_of_at_most_150(episodes, batch):
    assert conditions.default_batch(episodes) == batch
    assert conditions.check_episodes(episodes, None) == batch


def test_sweep_refuses_a_further_policy_of_another_variant(tmp_path, capsys):
    untrained_policy_run(tmp_path / "tracking_antiswing_rrl")
    untrained_policy_run(tmp_path / "tracking_antiswing_rrl__seed1", variant="tracking_rrl")
    assert sweep.main(["--policies", str(tmp_path), "--out", str(tmp_path / "o"), "--skip-missing-policies"]) == 2
    assert "tracking_antiswing_rrl__seed1 holds a tracking_rrl policy, not tracking_antiswing_rrl" in (
        capsys.readouterr().err
    )


def test_bad_values_give_one_clear_error(tmp_path, capsys):
    assert evaluate.main(["--episodes", "4", "--batch-size", "0"]) == 2
    assert "--batch-size must be >= 1" in capsys.readouterr().err
    assert sweep.main(["--curve-episodes", "-1"]) == 2
    assert "--curve-episodes must be >= 1" in capsys.readouterr().err
    assert evaluate.main(["--policy", str(tmp_path / "missing")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert sweep.main(["--policies", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "no trained policy" in capsys.readouterr().err
    assert sweep.main(["--episodes", "3"]) == 2
    assert "must be even" in capsys.readouterr().err
    assert evaluate.main(["--sample-actions", "--episodes", "2"]) == 2
    assert "--sample-actions draws a trained policy's actions: give --policy" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="contradicts the policy's variant"):

        class FakePolicy:
            train_config = paper("tracking_antiswing_rrl")
            env_config = train_config.env

        conditions.eval_env_config(FakePolicy(), antiswing=False)


def test_a_policy_is_evaluated_under_the_conditions_it_was_trained_under_unless_set():
    from crane_mjx.fields import replace

    class HydraulicPolicy:
        train_config = paper("tracking_antiswing_rrl")
        env_config = replace(train_config.env, **{"actuator.model": "hydraulic", "perception.enabled": True})

    cfg = conditions.eval_env_config(HydraulicPolicy())
    assert cfg.actuator.model == "hydraulic" and cfg.perception.enabled and cfg.residual.enabled
    cfg = conditions.eval_env_config(HydraulicPolicy(), overrides={"actuator.model": "pid"})
    assert cfg.actuator.model == "pid" and cfg.perception.enabled


def test_the_sweep_refuses_a_policy_trained_beyond_the_papers_conditions(tmp_path, capsys):
    import shutil

    src = pathlib.Path(__file__).resolve().parents[1] / "experiments" / "policies" / "tracking_antiswing_rrl"
    dst = tmp_path / "policies" / "tracking_antiswing_rrl"
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("tb", "*.png", "eval_*"))
    cfg = json.loads((dst / "config.json").read_text())
    cfg["env"]["actuator"] = {"model": "hydraulic"}
    (dst / "config.json").write_text(json.dumps(cfg))
    assert (
        sweep.main(
            [
                "--policies",
                str(tmp_path / "policies"),
                "--out",
                str(tmp_path / "o"),
                "--paper-only",
                "--skip-missing-policies",
            ]
        )
        == 2
    )
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "trained with actuator.model=hydraulic" in err


def test_set_changes_the_evaluated_env_and_bad_items_give_one_line(capsys):
    cfg = conditions.eval_env_config(
        None, True, overrides=evaluate.parse_overrides(["perception.enabled=true", "perception.latency_steps=2"])
    )
    assert cfg.perception.enabled and cfg.perception.latency_steps == 2 and cfg.antiswing.enabled
    for item, text in (
        ("perception.latency_steps=-1", "perception.latency_steps must be >= 0"),
        ("perception", "--set needs KEY=VALUE"),
        ("no.such=1", "unknown config field"),
    ):
        assert evaluate.main(["--set", item]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and text in err


def test_compiled_episode_functions_are_kept_for_the_most_recent_configurations_only(monkeypatch):
    """The runner's cache of compiled functions is bounded (a notebook building env after env must not keep
    every executable alive) and keeps the most recently used entries."""
    import collections

    from crane_mjx.study import runner

    monkeypatch.setattr(runner, "_COMPILED", collections.OrderedDict())
    for k in range(runner._COMPILED_MAX + 5):
        runner._remember(k, (None, None, None, None))
    assert len(runner._COMPILED) == runner._COMPILED_MAX
    assert list(runner._COMPILED) == list(range(5, runner._COMPILED_MAX + 5))
    assert runner._recall(5) == (None,) * 4 and runner._recall("absent") is None  # a hit: 5 is now the newest
    runner._remember("new", (None,) * 4)
    assert 5 in runner._COMPILED and 6 not in runner._COMPILED


def test_figures_cli_redraws_a_study_from_its_files(tmp_path, capsys):
    """python -m crane_mjx.study.figures: Figs. 4-6 and the robustness curve from a study's committed files,
    with the controller named (no simulation); one clear line for a folder without them."""
    import shutil

    from crane_mjx.study import figures

    results = pathlib.Path(__file__).resolve().parent.parent / "experiments" / "results"
    for name in ("tracking_antiswing_rrl__scale_0.5_1.5_traces.npz", "robustness_curve.json"):
        shutil.copy(results / name, tmp_path / name)
    assert figures.main([str(tmp_path)]) == 0
    for name in ("fig4_trajectory.png", "fig5_error_delta.png", "fig6_swing.png", "robustness_curve.png"):
        assert (tmp_path / name).stat().st_size > 10_000, name
    assert figures.controller_name("tracking_antiswing_rrl") == "tracking + anti-swing + RRL (full system)"
    assert figures.configuration_of(tmp_path / "tracking_antiswing__scale_0.5_1.5_traces.npz") == "tracking_antiswing"
    (tmp_path / "empty").mkdir()
    capsys.readouterr()
    assert figures.main([str(tmp_path / "empty")]) == 2
    assert "holds no traces or robustness curve" in capsys.readouterr().err


def _synthetic_traces(lengths: list[int], value: float, steps: int = 10) -> dict:
    """Traces of two episodes (left, right) that run ``lengths`` steps, every trace equal to ``value``."""
    alive = np.arange(steps)[:, None] < np.asarray(lengths)[None, :]
    full = np.full((steps, 2), value, np.float32)
    return {
        "tcp": np.repeat(full[..., None], 3, axis=2),
        "ref": np.zeros((steps, 2, 3), np.float32),
        "tracking_error": full,
        "tube_delta": full,
        "swing_angle": full,
        "alive": alive,
        "success": np.array([True, False]),
        "side": np.array([1.0, -1.0], np.float32),
        "lift_step": np.array([3, -1], np.int32),
        "episode": np.array([0, 1]),
    }


def test_a_band_over_seeds_covers_the_seeds_still_running_at_each_step():
    from crane_mjx.study import figures

    seeds = [_synthetic_traces([4, 6], 1.0), _synthetic_traces([6, 2], 3.0)]
    t, mean, lo, hi = figures.band_over_seeds(seeds, "tracking_error", 0)
    np.testing.assert_allclose(t, np.arange(6) * figures.CONTROL_DT)
    np.testing.assert_allclose(mean, [2, 2, 2, 2, 3, 3])  # seed 0 ended after 4 steps
    np.testing.assert_allclose(lo, [1, 1, 1, 1, 3, 3])
    np.testing.assert_allclose(hi, [3, 3, 3, 3, 3, 3])
    assert len(figures.band_over_seeds(seeds, "tracking_error", 1)[0]) == 6  # the longest of 6 and 2
    seeds[1]["tcp"][:, 0, 2] = 5.0  # a vector trace: one coordinate of it
    np.testing.assert_allclose(figures.band_over_seeds(seeds, "tcp", 0, component=2)[1], [3, 3, 3, 3, 5, 5])
    np.testing.assert_allclose(figures.band_over_seeds(seeds, "tcp", 0, component=0)[1], [2, 2, 2, 2, 3, 3])
    never = [{**tr, "alive": np.zeros_like(tr["alive"])} for tr in seeds]
    assert all(len(a) == 0 for a in figures.band_over_seeds(never, "tracking_error", 0))
    assert figures._label(seeds, 0) == "ep 0 (left, lifted by 2/2 seeds)"
    assert figures._label(seeds[:1], 1) == "ep 1 (right, failed)"
    with pytest.raises(ValueError, match="different episodes"):
        figures._as_seeds([seeds[0], {**seeds[1], "episode": np.array([5, 6])}])


def test_study_figures_draw_a_band_over_the_seeds_of_the_same_episodes(tmp_path, monkeypatch):
    from crane_mjx.study import figures

    group = "tracking_antiswing_rrl__scale_0.5_1.5"
    for name, value, episodes in (("", 1.0, [0, 1]), ("__seed1", 2.0, [0, 1]), ("__seed2", 3.0, [7, 8])):
        np.savez(tmp_path / f"{group}{name}_traces.npz", **{**_synthetic_traces([4, 6], value), "episode": episodes})
    paths = figures.seed_traces(tmp_path, "tracking_antiswing_rrl")
    assert [p.name for p in paths] == [f"{group}{n}_traces.npz" for n in ("", "__seed1", "__seed2")]
    titles = []
    draw = figures.error_delta_figure
    monkeypatch.setattr(figures, "error_delta_figure", lambda *a, **k: titles.append(draw(*a, **k).get_suptitle()))
    written = figures.draw_study_figures(tmp_path)
    assert {p.name for p in written} == {"fig4_trajectory.png", "fig5_error_delta.png", "fig6_swing.png"}
    # seed2's traces are of other episodes: left out, so the band is over two seeds
    assert len(titles) == 1 and "mean of 2 training seeds" in titles[0]
    assert figures.seed_traces(tmp_path, "tracking_rrl") == []


@pytest.mark.slow(seconds=25)
def test_sampled_actions_are_the_exploring_policys_drawn_per_row_and_recorded(tmp_path, capsys):
    import jax
    import jax.numpy as jnp

    from crane_mjx.learn import policy as policy_lib

    run = untrained_policy_run(tmp_path / "run")
    mean = policy_lib.load(run)
    drawn = policy_lib.load(run, sampled=True)
    obs = jnp.zeros((3, 78))
    keys = jax.random.split(jax.random.PRNGKey(1), 3)
    np.testing.assert_array_equal(np.asarray(mean(obs)), 0.0)  # the zero-initialised mean
    a = np.asarray(drawn(obs, keys))
    assert a.shape == (3, 7) and np.all(np.abs(a) < 1.0)
    assert 0.15 < a.std() < 0.6  # the initial std 0.3, squashed by tanh
    np.testing.assert_array_equal(np.asarray(drawn(obs[:2], keys[:2])), a[:2])  # a row's draw is its key's only
    assert not np.allclose(a[0], a[1])
    # through the study: recorded as sampled, the same episodes again from the same seed
    out = tmp_path / "sampled.json"
    args = ["--policy", str(run), "--sample-actions", "--episodes", "2", "--episode-steps", str(STEPS)]
    args += ["--backend", "native", "--no-progress", "--json", str(out)]
    assert evaluate.main(args) == 0
    first = json.loads(out.read_text())
    assert first["policy"]["actions"] == "sampled" and first["episodes"] == 2
    assert evaluate.main(args) == 0
    assert json.loads(out.read_text())["metrics"] == first["metrics"]
