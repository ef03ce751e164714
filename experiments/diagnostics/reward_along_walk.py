"""Does the training reward pay for the walk?  A run's checkpoints (and the nominal controller with the first
checkpoint's exploration noise) on the run's fixed evaluation episodes, deterministic and stochastic: success,
the residual's mean upward TCP velocity, the episode return and each reward term's weighted episode sum.

If the stochastic policy's return rises along the checkpoints while success falls, PPO is climbing the
reward it is given and the reward (for the exploring policy) prefers the walk; if its return falls, PPO's
gradient estimate is wrong, not the objective.  Brax's evaluator, the run's env config under native physics.

    python scripts/diagnostics/reward_along_walk.py RUN [STEP ...]   # default: every checkpoint

Output (stdout): committed as experiments/diagnostics/reward_along_walk_e1.txt for experiments/learning/e1_paper_rs0003.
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
from crane_mjx.sim import rewards

run = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else pathlib.Path("experiments/learning/e1_paper_rs0003")
steps = [int(s) for s in sys.argv[2:]] or checkpoint.complete_steps(run)
cfg = checkpoint.read_config(run)
env_cfg = replace(cfg.env, backend="native")
p = cfg.ppo
nets = build_networks(cfg)
template = param_template(nets, p.network)
weights = {k: getattr(env_cfg.reward, k) for k in rewards.TERMS if getattr(env_cfg.reward, k) != 0.0}
print(f"`python {shlex.join(sys.argv)}` at commit {git_commit()}")
print(f"{environment_info()}")
print(
    f"run {run}: {cfg.variant}, residual {cfg.env.residual.space}; "
    f"{p.num_eval_envs} fixed episodes (seed {p.eval_seed}); reward weights {weights}"
)


evaluators = evaluators_of(env_cfg, p, nets)


def row(label: str, params, deterministic: bool) -> str:
    m = evaluators[deterministic].run_evaluation(params, training_metrics={})
    applied = float(m["eval/episode_residual_applied"])
    vz = 1e3 * float(m["eval/episode_residual_tcp_vz"]) / applied if applied else 0.0
    terms = " | ".join(f"{weights[k] * float(m[f'eval/episode_reward/{k}']):.1f}" for k in weights)
    kind = "mean" if deterministic else "mean + noise"
    return (
        f"| {label} | {kind} | {100.0 * float(m['eval/episode_success_at_done']):.1f} | {vz:+.1f} | "
        f"{float(m['eval/episode_reward']):.1f} | {terms} |"
    )


print("\n| policy | actions | success % | vz mm/s | return | " + " | ".join(weights) + " |")
print("|---|---|---|---|---|" + "---|" * len(weights))
for i, step in enumerate(steps):
    (normalizer, policy_params, _), _ = checkpoint.restore(run, step, template)
    if i == 0:
        for det in (True, False):
            print(row(f"zero mean (std of {step:,d})", (normalizer, zero_mean(policy_params)), det), flush=True)
    for det in (True, False):
        print(row(f"step {step:,d}", (normalizer, policy_params), det), flush=True)
