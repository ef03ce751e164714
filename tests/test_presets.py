"""The presets are the committed runs: each preset (or documented command) builds the config of the run that
learnt, and the committed policies load."""

import dataclasses
import pathlib

import numpy as np
from test_train import ROOT

from crane_mjx.learn import checkpoint


def test_cpu_tcp_1s_preset_is_the_committed_run():
    """The preset reproduces the configs of the committed CPU runs that raised success (full system and
    tracking + RRL, 2026-12-14); a change to the preset or to the defaults below it would no longer train
    what the README reports."""
    import dataclasses

    from crane_mjx.fields import replace
    from crane_mjx.learn.ppo_config import cpu_tcp_1s, extend_run

    for variant, run_name in (
        ("tracking_antiswing_rrl", "cpu_tcp_hold50_gate_rs001"),
        ("tracking_rrl", "cpu_trk_tcp_1s_rs0003"),
    ):
        run = checkpoint.read_config(ROOT / "experiments" / "training_cpu" / run_name)
        # the runs were extended or ended early by `--resume --num-timesteps N`: same config, other N (and
        # the count of evaluations extend_run gave them then)
        preset = cpu_tcp_1s(variant)
        length = {"num_timesteps": run.ppo.num_timesteps, "num_evals": run.ppo.num_evals}
        preset = dataclasses.replace(preset, ppo=dataclasses.replace(preset.ppo, **length))
        # the MJCF path is this checkout's; the run names the file of the checkout it was trained in
        assert dataclasses.replace(preset, env=replace(preset.env, model_path=run.env.model_path)) == run, variant
        assert pathlib.Path(run.env.model_path).name == pathlib.Path(preset.env.model_path).name
        assert run.env.residual.space == "tcp" and run.env.residual.hold_steps == 50 and run.ppo.network.gate_policy
    assert cpu_tcp_1s("tracking_rrl").ppo.reward_scaling == 0.003 and cpu_tcp_1s().ppo.reward_scaling == 0.01
    assert extend_run(cpu_tcp_1s(), 6_000_000) == cpu_tcp_1s()
    # the first run (quick, the CLI's default preset) is this recipe under native physics, shorter
    from crane_mjx.learn import flags
    from crane_mjx.learn.ppo_config import quick

    for variant in ("tracking_antiswing_rrl", "tracking_rrl"):
        short = quick(variant)
        assert short.env == replace(cpu_tcp_1s(variant).env, backend="native")
        assert dataclasses.replace(short.ppo, num_timesteps=0, num_evals=2) == dataclasses.replace(
            cpu_tcp_1s(variant).ppo, num_timesteps=0, num_evals=2
        )
        assert (short.ppo.num_timesteps, short.ppo.num_evals) == (5_120_000, 11)
    assert flags.build_config(flags.parser("").parse_args([])) == quick()


def test_an_extended_run_keeps_its_epoch():
    """``--resume --num-timesteps N`` keeps the run's evaluation steps: Brax's epoch, derived from num_timesteps
    and num_evals, is the run's own for every N (N rounded up to whole epochs where no num_evals gives it)."""
    from crane_mjx.learn.ppo_config import cpu_tcp_1s, epoch_env_steps, extend_run, paper

    for cfg in (paper(), paper("tracking_rrl"), cpu_tcp_1s()):
        hold = cfg.env.residual.hold_steps
        epoch = epoch_env_steps(cfg.ppo, hold)
        for n in (41_000_000, 60_000_000, 51_200_000, 20_480_000, 12_345_678, epoch + 1):
            p = extend_run(cfg, n).ppo
            assert epoch_env_steps(p, hold) == epoch, (cfg.variant, n)
            assert n <= p.num_timesteps < n + epoch, (cfg.variant, n)
            # Brax trains (num_evals - 1) epochs, at least n steps, at most one epoch more than it needs
            assert n <= (p.num_evals - 1) * epoch < n + 2 * epoch, (cfg.variant, n)
    assert extend_run(paper(), 41_000_000).ppo.num_timesteps == 43_008_000  # no num_evals gives 2,048,000


def test_the_evaluation_runs_on_its_own_engine_where_one_is_named():
    from crane_mjx.fields import replace
    from crane_mjx.learn.ppo_config import eval_env_config, paper

    cfg = paper()
    mjx = dataclasses.replace(cfg, env=replace(cfg.env, backend="mjx"))
    assert eval_env_config(mjx) == mjx.env  # default: the training env's engine
    native_eval = dataclasses.replace(mjx, ppo=replace(mjx.ppo, eval_backend="native"))
    assert eval_env_config(native_eval) == replace(mjx.env, backend="native")  # only the engine differs
    assert eval_env_config(native_eval).backend == "native" and native_eval.env.backend == "mjx"


def test_the_beyond_paper_presets_are_the_committed_runs():
    """--preset cpu_tcp_1s_hydraulic / _perception reproduce the configs of the runs trained with --set."""
    from crane_mjx.fields import replace
    from crane_mjx.learn.ppo_config import TRAIN_PRESETS

    for name in ("hydraulic", "perception"):
        run = checkpoint.read_config(ROOT / "experiments" / "training_cpu" / f"native_cpu_tcp_1s_{name}")
        preset = TRAIN_PRESETS[f"cpu_tcp_1s_{name}"]("tracking_antiswing_rrl")
        preset = dataclasses.replace(preset, env=replace(preset.env, model_path=run.env.model_path, backend="native"))
        assert preset == run, name
    assert TRAIN_PRESETS["cpu_tcp_1s_hydraulic"]().env.actuator.model == "hydraulic"
    assert TRAIN_PRESETS["cpu_tcp_1s_perception"]().env.perception.enabled


def test_e8s_recipe_is_the_committed_run_that_learnt_and_its_policy_loads():
    """e8's recipe (the ``paper_plain`` preset with a privileged critic and observations clipped at 5, the
    command of experiments/learning/README.md) builds the config of experiments/learning/e8_paper_privileged_clip5
    (trained to 10.24M, extended to 20.48M); its best checkpoint loads as a policy of the paper's 78 observations."""
    from crane_mjx.fields import replace
    from crane_mjx.learn import flags, policy

    path = ROOT / "experiments" / "learning" / "e8_paper_privileged_clip5"
    run = checkpoint.read_config(path)
    argv = ["--preset", "paper_plain", "--backend", "native", "--privileged-critic", "true", "--observation-clip", "5"]
    argv += ["--num-timesteps", "20480000", "--num-evals", "11"]
    cfg = flags.build_config(flags.parser("").parse_args(argv))
    assert dataclasses.replace(cfg, env=replace(cfg.env, model_path=run.env.model_path)) == run
    pi = policy.load(path)
    assert pi.step == 18_432_000
    action = np.asarray(pi(np.zeros((2, 78), np.float32)))
    assert action.shape == (2, 7) and np.all(np.isfinite(action))


def test_the_paper_preset_is_the_committed_runs_that_learnt_and_held():
    """``--preset paper`` with a seed and e18's budget builds the config of experiments/learning/e18s1_* (the
    paper's formulation with the PPO settings of ours that the preset's docstring lists, trained to 20.48M), so
    the preset's README numbers belong to it; ``paper_plain`` differs from it in exactly those settings."""
    from crane_mjx.fields import replace
    from crane_mjx.learn import diagnose, flags

    path = ROOT / "experiments" / "learning" / "e18s1_paper_gate_privileged_clip5_noprevaction_window80_lambda099_seed1"
    run = checkpoint.read_config(path)
    argv = ["--preset", "paper", "--backend", "native", "--seed", "1", "--num-timesteps", "20480000"]
    cfg = flags.build_config(flags.parser("").parse_args(argv + ["--num-evals", "11"]))
    assert dataclasses.replace(cfg, env=replace(cfg.env, model_path=run.env.model_path)) == run
    assert diagnose.setting(path) == (
        "brax: batch_size=64, gae_lambda=0.99, critic_without_previous_action=True, gate_policy=True, "
        "observation_clip=5.0, privileged_critic=True, num_envs=1024, unroll_length=80, env.backend=native"
    )
    assert diagnose.setting(path, preset="paper") == "brax: env.backend=native"


def test_the_tracking_rrl_command_is_the_committed_run_and_its_export_loads():
    """docs/training.md's tracking + RRL command (``--preset paper --variant tracking_rrl``, 40.96M steps) builds
    the config of experiments/learning/e19s0_paper_trackingrrl (trained in three resumed parts), and the export in
    experiments/policies_paper/tracking_rrl loads its 40.96M checkpoint, without anti-swing, with the 78
    observations of the paper."""
    from crane_mjx.fields import replace
    from crane_mjx.learn import flags, policy

    path = ROOT / "experiments" / "learning" / "e19s0_paper_trackingrrl"
    run = checkpoint.read_config(path)
    argv = ["--preset", "paper", "--variant", "tracking_rrl", "--backend", "native"]
    argv += ["--num-timesteps", "40960000", "--num-evals", "21"]
    cfg = flags.build_config(flags.parser("").parse_args(argv))
    assert dataclasses.replace(cfg, env=replace(cfg.env, model_path=run.env.model_path)) == run
    assert not run.env.antiswing.enabled
    pi = policy.load(ROOT / "experiments" / "policies_paper" / "tracking_rrl")
    assert pi.step == 40_960_000
    action = np.asarray(pi(np.zeros((2, 78), np.float32)))
    assert action.shape == (2, 7) and np.all(np.isfinite(action))
