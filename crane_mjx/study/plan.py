"""The study's plan: which runs the paper's evaluation study makes (sections 4-5, and the nominal runs and the
robustness curve beyond the paper), named as ``crane_mjx.sweep`` writes them and as the tables and figures
read them back."""

from __future__ import annotations

import dataclasses

import numpy as np

from crane_mjx.sim.config import SCALE_GROUPS

TRAINING_GROUP = "scale_0.5_1.5"
GROUPS = tuple(SCALE_GROUPS)  # the scale groups in the order the tables give them: soft, training, stiff
# what each group stands for (the paper's Table 3): a compliant crane with heavy sag, the training range, a stiff one
GROUP_ROLE = {"scale_0.1_0.49": "soft", "scale_0.5_1.5": "training", "scale_1.51_2.0": "stiff"}

ABLATIONS = ("tracking", "tracking_rrl", "tracking_antiswing", "tracking_antiswing_rrl")
FULL = "tracking_antiswing_rrl"
NOMINAL = "tracking_antiswing"
# each configuration with a residual policy -> the nominal controller it wraps (the pairs of the comparisons)
NOMINAL_OF = {"tracking_rrl": "tracking", "tracking_antiswing_rrl": "tracking_antiswing"}


def group_label(group: str) -> str:
    """'0.1–0.49 (soft)' for a scale group, the name itself for anything else (a curve point)."""
    if group not in SCALE_GROUPS:
        return group
    lo, hi = (f"{x:.1f}" if x == round(x) else f"{x:g}" for x in SCALE_GROUPS[group])  # 2.0, not 2
    return f"{lo}–{hi} ({GROUP_ROLE[group]})"


@dataclasses.dataclass(frozen=True)
class Run:
    configuration: str  # one of ABLATIONS
    scale_range: tuple[float, float]
    group: str  # scale group name, or curve_<i>
    episodes: int
    policy_tag: str = ""  # "" = <policies>/<configuration>; else <policies>/<configuration>__<policy_tag>

    @property
    def name(self) -> str:
        base = f"{self.configuration}__{self.group}"
        return f"{base}__{self.policy_tag}" if self.policy_tag else base

    @property
    def uses_policy(self) -> bool:
        return self.configuration in NOMINAL_OF


def plan(
    episodes: int,
    curve_bins: int,
    curve_episodes: int,
    paper_only: bool,
    extra_policies: dict[str, list[str]] | None = None,
) -> list[Run]:
    """The study's runs; ``extra_policies`` (variant -> tags of its further policies) adds their RRL runs, and
    for further full-system policies their robustness-curve runs too."""
    runs = [Run(FULL, SCALE_GROUPS[g], g, episodes) for g in SCALE_GROUPS]
    if not paper_only:
        runs += [Run(NOMINAL, SCALE_GROUPS[g], g, episodes) for g in SCALE_GROUPS]
    runs += [Run(c, SCALE_GROUPS[TRAINING_GROUP], TRAINING_GROUP, episodes) for c in ABLATIONS]
    if curve_bins:
        edges = np.linspace(0.1, 2.0, curve_bins + 1)
        for i in range(curve_bins):
            for c in (FULL, NOMINAL):
                runs.append(
                    Run(c, (round(float(edges[i]), 4), round(float(edges[i + 1]), 4)), f"curve{i:02d}", curve_episodes)
                )
    for variant, tags in sorted((extra_policies or {}).items()):
        groups = list(SCALE_GROUPS) if variant == FULL else [TRAINING_GROUP]
        runs += [Run(variant, SCALE_GROUPS[g], g, episodes, tag) for tag in tags for g in groups]
        if variant == FULL and curve_bins:  # the curve of every full-system policy: a band over the seeds
            runs += [
                Run(FULL, r.scale_range, r.group, r.episodes, tag)
                for tag in tags
                for r in runs
                if r.configuration == FULL and r.group.startswith("curve") and not r.policy_tag
            ]
    unique, seen = [], set()
    for r in runs:
        if r.name not in seen:
            seen.add(r.name)
            unique.append(r)
    return unique
