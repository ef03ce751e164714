"""Results tables: a flat CSV of every run and Markdown tables laid out like the paper's Tables 3 and 4."""

from __future__ import annotations

import csv
import io
import pathlib

from crane_mjx import files
from crane_mjx.study.metrics import mcnemar_exact
from crane_mjx.study.plan import GROUPS, NOMINAL_OF, TRAINING_GROUP

ABLATION_ROWS = (
    ("tracking", False, False),
    ("tracking_rrl", False, True),
    ("tracking_antiswing", True, False),
    ("tracking_antiswing_rrl", True, True),
)
# The paper's lifting success rates (%), Tables 3 and 4, for the configurations and groups the study runs.
# Its full system in the training group reads 90.0 % in Table 3 and 91.7 % in Table 4: both are given.
PAPER_SUCCESS = {
    ("tracking_antiswing_rrl", "scale_0.1_0.49"): "47.3",
    ("tracking_antiswing_rrl", "scale_0.5_1.5"): "90.0 (T3) / 91.7 (T4)",
    ("tracking_antiswing_rrl", "scale_1.51_2.0"): "92.3",
    ("tracking", "scale_0.5_1.5"): "57.3",
    ("tracking_rrl", "scale_0.5_1.5"): "88.3",
    ("tracking_antiswing", "scale_0.5_1.5"): "71.3",
}
CSV_COLUMNS = (
    "configuration",
    "group",
    "policy_tag",
    "scale_lo",
    "scale_hi",
    "episodes",
    "seed",
    "policy_step",
    "te_mean",
    "te_std",
    "te_mean_700_1200",
    "te_std_700_1200",
    "swing_mean_at_lift",
    "swing_std_at_lift",
    "swing_mean_700_1200",
    "swing_std_700_1200",
    "td_mean",
    "td_std",
    "td_mean_700_1200",
    "td_std_700_1200",
    "success_rate",
    "success_ci95_lo",
    "success_ci95_hi",
    "success_left",
    "success_right",
    "n_lift",
    "n_window",
)


def csv_row(result: dict) -> dict:
    m = result["metrics"]
    te, td, sw = m["tracking_error_m"], m["tube_delta_m"], m["swing_angle_deg"]
    return {
        "configuration": result["configuration"],
        "group": result.get("group", ""),
        "policy_tag": result.get("policy_tag", ""),
        "scale_lo": result["scale_range"][0],
        "scale_hi": result["scale_range"][1],
        "episodes": result["episodes"],
        "seed": result["seed"],
        "policy_step": (result.get("policy") or {}).get("step", ""),
        "te_mean": te["mean"],
        "te_std": te["std"],
        "te_mean_700_1200": te["mean_window"],
        "te_std_700_1200": te["std_window"],
        "swing_mean_at_lift": sw["mean_at_lift"],
        "swing_std_at_lift": sw["std_at_lift"],
        "swing_mean_700_1200": sw["mean_window"],
        "swing_std_700_1200": sw["std_window"],
        "td_mean": td["mean"],
        "td_std": td["std"],
        "td_mean_700_1200": td["mean_window"],
        "td_std_700_1200": td["std_window"],
        "success_rate": m["success_rate"],
        "success_ci95_lo": m["success_ci95"][0],
        "success_ci95_hi": m["success_ci95"][1],
        "success_left": m["success_left"],
        "success_right": m["success_right"],
        "n_lift": sw["n_lift"],
        "n_window": te["n_window"],
    }


def write_csv(results: list[dict], path: str | pathlib.Path) -> None:
    text = io.StringIO(newline="")
    writer = csv.DictWriter(text, fieldnames=CSV_COLUMNS)
    writer.writeheader()
    for r in results:
        writer.writerow(csv_row(r))
    files.write_text(path, text.getvalue())


def _f(x, nd=3) -> str:
    return "–" if x is None else f"{x:.{nd}f}"


def success_cell(m: dict) -> str:
    """A success rate with its Wilson 95 % interval, in %: ``93.7 % (90.3–95.9)``."""
    lo, hi = m["success_ci95"]
    return f"{100 * m['success_rate']:.1f} % ({100 * lo:.1f}–{100 * hi:.1f})"


def sides_cell(m: dict) -> str:
    """Success left / right of the truck, in %."""
    left, right = m.get("success_left"), m.get("success_right")
    return "–" if left is None or right is None else f"{100 * left:.1f} / {100 * right:.1f}"


def _error_swing(m: dict) -> list[str]:
    te, sw = m["tracking_error_m"], m["swing_angle_deg"]
    return [
        _f(te["mean"]),
        _f(te["std"]),
        _f(te["mean_window"]),
        _f(te["std_window"]),
        _f(sw["mean_at_lift"]),
        _f(sw["std_at_lift"]),
        _f(sw["mean_window"]),
        _f(sw["std_window"]),
    ]


def _delta_success(m: dict) -> list[str]:
    td = m["tube_delta_m"]
    return [_f(td["mean"]), _f(td["std"]), _f(td["mean_window"]), _f(td["std_window"]), success_cell(m)]


def markdown_row(cells: list[str]) -> str:
    return "| " + " | ".join(cells) + " |"


ERR_SWING_HEAD = [
    "TE mean (m)",
    "TE std",
    "TE mean [700,1200)",
    "TE std [700,1200)",
    "swing mean @lift (deg)",
    "swing std @lift",
    "swing mean [700,1200)",
    "swing std [700,1200)",
]
DELTA_SUCC_HEAD = [
    "tube δ mean (m)",
    "tube δ std",
    "tube δ mean [700,1200)",
    "tube δ std [700,1200)",
    "success z^c > 0.5 m (Wilson 95 % CI)",
]


def _main(results: list[dict]) -> list[dict]:
    """The runs of the study's main policies (a tagged run is a further policy's: policy_spread_lines)."""
    return [r for r in results if not r.get("policy_tag")]


def robustness_table(results: list[dict], configuration: str) -> str:
    rows = {r["group"]: r for r in _main(results) if r["configuration"] == configuration and r.get("group") in GROUPS}
    if not rows:
        return f"_no {configuration} runs_\n"
    lines = [markdown_row(["Randomization"] + ERR_SWING_HEAD), markdown_row(["---"] * 9)]
    lines += [markdown_row([g] + _error_swing(rows[g]["metrics"])) for g in GROUPS if g in rows]
    lines += ["", markdown_row(["Randomization"] + DELTA_SUCC_HEAD), markdown_row(["---"] * 6)]
    lines += [markdown_row([g] + _delta_success(rows[g]["metrics"])) for g in GROUPS if g in rows]
    return "\n".join(lines) + "\n"


def ablation_table(results: list[dict]) -> str:
    rows = {r["configuration"]: r for r in _main(results) if r.get("group") == TRAINING_GROUP}
    marks = {True: "•", False: "–"}
    lines = [markdown_row(["Traj. tracking", "Anti-swing", "RRL"] + ERR_SWING_HEAD), markdown_row(["---"] * 11)]
    for name, antiswing, rrl in ABLATION_ROWS:
        if name in rows:
            lines.append(markdown_row(["•", marks[antiswing], marks[rrl]] + _error_swing(rows[name]["metrics"])))
    lines += ["", markdown_row(["Traj. tracking", "Anti-swing", "RRL"] + DELTA_SUCC_HEAD), markdown_row(["---"] * 8)]
    for name, antiswing, rrl in ABLATION_ROWS:
        if name in rows:
            lines.append(markdown_row(["•", marks[antiswing], marks[rrl]] + _delta_success(rows[name]["metrics"])))
    return "\n".join(lines) + "\n"


def paired_lines(results: list[dict]) -> list[str]:
    """RRL vs the same nominal controller on the same episodes (exact McNemar test)."""
    by = {(r["configuration"], r.get("group")): r for r in _main(results)}
    pairs = [(rrl, nom, g) for rrl, nom in sorted(NOMINAL_OF.items(), key=lambda item: item[1]) for g in GROUPS]
    lines = []
    for rrl, nom, g in pairs:
        a, b = by.get((nom, g)), by.get((rrl, g))
        if a is None or b is None or len(a["success"]) != len(b["success"]):
            continue
        t = mcnemar_exact(a["success"], b["success"])
        lines.append(
            f"| {rrl} vs {nom} | {g} | {100 * a['metrics']['success_rate']:.1f} % → "
            f"{100 * b['metrics']['success_rate']:.1f} % | {t['b_only']} | {t['a_only']} | {t['p_value']:.2g} |"
        )
    if not lines:
        return []
    return [
        "| comparison | group | success | only RRL lifted | only nominal lifted | McNemar exact p |",
        "| --- | --- | --- | --- | --- | --- |",
    ] + lines


def policy_spread_lines(results: list[dict]) -> list[str]:
    """Every policy of an RRL configuration (the main one and the tagged ones, e.g. other training seeds) per
    scale group: success, its paired gain over the nominal controller, and the mean and spread across them."""
    import numpy as np

    nominal = {(r["configuration"], r.get("group")): r for r in _main(results)}
    lines = []
    for configuration in NOMINAL_OF:
        for g in GROUPS:
            runs = [r for r in results if r["configuration"] == configuration and r.get("group") == g]
            if len(runs) < 2:
                continue
            runs.sort(key=lambda r: r.get("policy_tag", ""))
            nom = nominal.get((NOMINAL_OF[configuration], g))
            for r in runs:
                m = r["metrics"]
                label = r.get("policy_tag") or "(main)"
                where = f"{r['policy']['path']} step {r['policy']['step']:,d}" if r.get("policy") else ""
                if nom is not None and len(nom["success"]) == len(r["success"]):
                    t = mcnemar_exact(nom["success"], r["success"])
                    vs = (
                        f"{100 * (m['success_rate'] - nom['metrics']['success_rate']):+.1f} "
                        f"({t['b_only']} / {t['a_only']}, p {t['p_value']:.2g})"
                    )
                else:
                    vs = "–"
                sides = sides_cell(m)
                paper = PAPER_SUCCESS.get((configuration, g), "–")
                lines.append(markdown_row([configuration, g, label, where, success_cell(m), sides, vs, paper]))
            rates = np.array([100 * r["metrics"]["success_rate"] for r in runs])
            lines.append(
                markdown_row(
                    [
                        configuration,
                        g,
                        f"**{len(runs)} policies**",
                        "",
                        f"mean {rates.mean():.1f} %, s.d. {rates.std(ddof=1):.1f}, {rates.min():.1f}–{rates.max():.1f}",
                        "",
                        "",
                        PAPER_SUCCESS.get((configuration, g), "–"),
                    ]
                )
            )
    if not lines:
        return []
    return [
        markdown_row(
            [
                "configuration",
                "group",
                "policy",
                "run",
                "success (Wilson 95 % CI)",
                "left / right (%)",
                "vs nominal: points (gained / lost, McNemar p)",
                "paper (%)",
            ]
        ),
        markdown_row(["---"] * 8),
    ] + lines


def markdown(results: list[dict], header: dict) -> str:
    """The study's tables; the main ones from the untagged runs, then every policy of each RRL configuration
    if the study has further (tagged) policies."""
    spread = policy_spread_lines(results)
    results = _main(results)
    env = header.get("environment", {})
    hw = f"{env.get('device', '?')} ({env.get('cpu', '?')}, {env.get('cpu_count', '?')} threads)"
    policies = sorted(
        {
            f"{r['policy']['variant']} step {r['policy']['step']:,d} ({r['policy']['path']})"
            for r in results
            if r.get("policy")
        }
    )
    out = [
        "# Evaluation results (paper Tables 3 and 4)",
        "",
        f"Produced by `{header['command']}` at commit `{header['git_commit']}`, seed {header['seed']}, "
        f"{header['episodes']} episodes per run (half left, half right of the truck), on {hw}, "
        f"jax {env.get('jax', '?')}, mujoco {env.get('mujoco', '?')}, {header.get('backend', 'mjx')} physics; "
        f"the sweep took {header['sweep_wall_time_s'] / 60:.1f} min.",
        "",
        "Policies: " + ("; ".join(policies) if policies else "none"),
        "",
        "TE = TCP tracking error (distance to the active reference segment), tube δ = r − TE (> 0 inside the "
        "tube), swing = angle of the discharge unit to gravity. Mean/std: over episodes of per-episode means; "
        "[700,1200): per-episode means over control steps 700–1199; @lift: at the first step of segment C. "
        "Definitions: `crane_mjx/study/metrics.py` and docs/evaluation.md.",
        "",
        "## Table 3 — robustness, full system (tracking + anti-swing + RRL)",
        "",
        robustness_table(results, "tracking_antiswing_rrl"),
        "### Beyond the paper — nominal controller (tracking + anti-swing) in the same groups",
        "",
        robustness_table(results, "tracking_antiswing"),
        "## Table 4 — ablations, scale_0.5_1.5",
        "",
        ablation_table(results),
    ]
    paired = paired_lines(results)
    if paired:
        out += ["## Paired comparisons (same episodes)", ""] + paired + [""]
    if spread:
        out += (
            [
                "## Every policy of each RRL configuration (e.g. training seeds)",
                "",
                "The mean and the sample standard deviation of the success rate across the policies say how "
                "much of a policy's result is its training run's luck.",
                "",
            ]
            + spread
            + [""]
        )
    return "\n".join(out)


def retabulate(folder: pathlib.Path) -> pathlib.Path:
    """Rewrite ``tables.md`` of a sweep's output folder from its run JSONs and ``sweep.json`` (no simulation):
    the numbers stay the sweep's, the text is today's. Returns the file written."""
    from crane_mjx.provenance import git_commit
    from crane_mjx.study.compare import load_study

    header, runs = load_study(folder)
    results = [r for name, r in runs.items() if not str(r.get("group", "")).startswith("curve")]
    text = markdown(results, header)
    title, _, rest = text.partition("\n")
    note = (
        f"(Rewritten from the run JSONs by `python -m crane_mjx.study.tables {folder.as_posix()}` at commit "
        f"`{(git_commit() or '?')[:7]}`; every number is the sweep's.)"
    )
    path = folder / "tables.md"
    files.write_text(path, f"{title}\n\n{note}\n{rest}")
    return path


def main(argv=None) -> int:
    import sys

    from crane_mjx import cli

    parser = cli.ArgumentParser(prog="python -m crane_mjx.study.tables", description=retabulate.__doc__)
    parser.add_argument("folders", type=pathlib.Path, nargs="+", help="sweep output folders (with sweep.json)")
    args = parser.parse_args(argv)
    for folder in args.folders:
        try:
            print(f"wrote {retabulate(folder)}")
        except (OSError, ValueError) as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
