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
import functools
import pathlib
import shlex
import sys

import jax
import jax.numpy as jnp

from crane_mjx.fields import replace
from crane_mjx.learn import checkpoint
from crane_mjx.learn._brax import acting, ppo_networks
from crane_mjx.learn.policy import build_networks, param_template
from crane_mjx.learn.wrappers import FixedEpisodes, wrap_for_brax_training
from crane_mjx.provenance import environment_info, git_commit
from crane_mjx.sim.env import CraneLiftEnv

run = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else pathlib.Path("experiments/learning/e1_paper_rs0003")
steps = [int(s) for s in sys.argv[2:]] or checkpoint.complete_steps(run)
cfg = checkpoint.read_config(run)
env_cfg = replace(cfg.env, backend="native")
p = cfg.ppo
nets = build_networks(cfg)
template = param_template(nets, p.network)
make_policy = ppo_networks.make_inference_fn(nets)
print(f"`python {shlex.join(sys.argv)}` at commit {git_commit()}")
print(f"{environment_info()}")
print(
    f"run {run}: {cfg.variant}, residual {cfg.env.residual.space}; "
    f"{p.num_eval_envs} fixed episodes (seed {p.eval_seed})"
)


def evaluator(deterministic: bool):
    env = wrap_for_brax_training(FixedEpisodes(CraneLiftEnv(env_cfg), p.eval_seed), network=p.network)
    return acting.Evaluator(
        env,
        functools.partial(make_policy, deterministic=deterministic),
        num_eval_envs=p.num_eval_envs,
        episode_length=env_cfg.termination.episode_steps,
        action_repeat=env_cfg.residual.hold_steps,
        key=jax.random.PRNGKey(1),
    )


evaluators = {True: evaluator(True), False: evaluator(False)}


def success(params, deterministic: bool) -> tuple[float, float]:
    m = evaluators[deterministic].run_evaluation(params, training_metrics={})
    applied = float(m["eval/episode_residual_applied"])
    vz = 1e3 * float(m["eval/episode_residual_tcp_vz"]) / applied if applied else 0.0
    return 100.0 * float(m["eval/episode_success_at_done"]), vz


def zero_mean(policy_params):
    """The policy with its mean layer (Brax's ``Dense_0`` after the MLP) at zero: the nominal controller plus the
    policy's exploration noise."""

    def zero(path, leaf):
        return jnp.zeros_like(leaf) if "'Dense_0'" in jax.tree_util.keystr(path) else leaf

    return jax.tree_util.tree_map_with_path(zero, policy_params)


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
