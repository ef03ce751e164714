"""Is it the exploring policy that PPO improves?  A run's checkpoints evaluated on its fixed evaluation episodes
twice: deterministic (the mean, what every evaluation and the study measure) and stochastic (mean + the
policy's own Gaussian exploration noise, what the training episodes run), plus the nominal controller with
that noise alone (the first checkpoint's std around a zero mean).  Brax's evaluator, the run's env config
under native physics, ``num_eval_envs`` episodes of seed ``eval_seed`` (the training evaluations' episodes).

    python scripts/diagnostics/stochastic_vs_deterministic.py RUN [STEP ...]   # default: every checkpoint

Output (stdout): committed as experiments/diagnostics/stochastic_vs_deterministic.txt for
experiments/learning/e1_paper_rs0003.
"""

import crane_mjx  # noqa: F401  (XLA flags before JAX)

# isort: split
import pathlib
import shlex
import sys

from fixed_episode_evaluators import evaluators as evaluators_of  # this folder's helper
from fixed_episode_evaluators import zero_mean

from crane_mjx.fields import replace
from crane_mjx.learn import checkpoint
from crane_mjx.learn.policy import build_networks, param_template
from crane_mjx.provenance import environment_info, git_commit

run = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else pathlib.Path("experiments/learning/e1_paper_rs0003")
steps = [int(s) for s in sys.argv[2:]] or checkpoint.complete_steps(run)
cfg = checkpoint.read_config(run)
env_cfg = replace(cfg.env, backend="native")
p = cfg.ppo
nets = build_networks(cfg)
template = param_template(nets, p.network)
print(f"`python {shlex.join(sys.argv)}` at commit {git_commit()}")
print(f"{environment_info()}")
print(
    f"run {run}: {cfg.variant}, residual {cfg.env.residual.space}; "
    f"{p.num_eval_envs} fixed episodes (seed {p.eval_seed})"
)


evaluators = evaluators_of(env_cfg, p, nets)


def success(params, deterministic: bool) -> tuple[float, float]:
    m = evaluators[deterministic].run_evaluation(params, training_metrics={})
    applied = float(m["eval/episode_residual_applied"])
    vz = 1e3 * float(m["eval/episode_residual_tcp_vz"]) / applied if applied else 0.0
    return 100.0 * float(m["eval/episode_success_at_done"]), vz


print("\n| policy | deterministic success % (vz mm/s) | stochastic success % (vz mm/s) |")
print("|---|---|---|")
first = True
for step in steps:
    (normalizer, policy_params, _), _ = checkpoint.restore(run, step, template)
    if first:
        nominal = (normalizer, zero_mean(policy_params))
        d, s = success(nominal, True), success(nominal, False)
        print(
            f"| zero mean, the std of {step:,d} (nominal + noise) | {d[0]:.1f} ({d[1]:+.1f}) | "
            f"{s[0]:.1f} ({s[1]:+.1f}) |"
        )
        first = False
    d, s = success((normalizer, policy_params), True), success((normalizer, policy_params), False)
    print(f"| step {step:,d} | {d[0]:.1f} ({d[1]:+.1f}) | {s[0]:.1f} ({s[1]:+.1f}) |")
