"""The value normalisation's statistics (``--normalize-values true``) in a run's checkpoints: the running mean
and std of the discounted return summed since the episode's start, as Brax's observation normaliser kept
them (raw reward units), checkpoint by checkpoint.

    python scripts/diagnostics/return_statistics.py RUN      # default experiments/learning/e6_paper_gate_valnorm

Output (stdout): committed as experiments/diagnostics/return_statistics.txt.
"""

import crane_mjx  # noqa: F401  (XLA flags before JAX)

# isort: split
import pathlib
import shlex
import sys

import numpy as np

from crane_mjx.learn import checkpoint
from crane_mjx.learn.policy import build_networks, param_template
from crane_mjx.learn.ppo_config import RETURN_KEY
from crane_mjx.provenance import git_commit

run = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else pathlib.Path("experiments/learning/e6_paper_gate_valnorm")
cfg = checkpoint.read_config(run)
template = param_template(build_networks(cfg), cfg.ppo.network)
print(f"`python {shlex.join(sys.argv)}` at commit {git_commit()}")
print(f"run {run}: reward_scaling {cfg.ppo.reward_scaling}, discounting {cfg.ppo.discounting}\n")
print("| checkpoint | mean (reward units) | std (reward units) |")
print("|---|---|---|")
for step in checkpoint.complete_steps(run):
    (normalizer, _, _), _ = checkpoint.restore(run, step, template)
    mean, std = float(np.asarray(normalizer.mean[RETURN_KEY])[0]), float(np.asarray(normalizer.std[RETURN_KEY])[0])
    print(f"| {step:,d} | {mean:.0f} | {std:.0f} |")
