"""Two studies of the same episodes side by side: a back-end against another (``sweep --backend``), episode by episode.

    python -m crane_mjx.study.compare experiments/results experiments/results_native \\
        --out experiments/results_native/backend_comparison.md
    python -m crane_mjx.study.compare experiments/results_native/tracking_antiswing__scale_0.5_1.5.json \\
        experiments/training_cpu/native_cpu_tcp_1s/eval_300_native.json        # two runs of the same episodes

Both folders hold ``python -m crane_mjx.sweep`` outputs of the same seed and episode counts, so run ``X`` of
one and run ``X`` of the other simulate the same episodes (same container pose, TCP start and randomised
parameters). Writes a Markdown report (and ``--json``) with

* agreement -- per run: success with 95 % CIs under each study, how many episodes end with the same outcome,
  the discordant ones each way with an exact McNemar test, and tracking error / swing / tube delta side by side;
* transfer -- per RRL configuration and scale group: its gain over the same nominal controller on the same
  episodes (paired, exact McNemar) under each study, so that a policy trained under one engine is judged
  under the other.

Given two result files (``evaluate --json`` or a sweep's run JSON) instead of two folders, it prints their
paired comparison: success of each, the episodes only one of them lifted, the exact McNemar p.
"""

from __future__ import annotations

import argparse
import pathlib
import sys

from crane_mjx import cli, files
from crane_mjx.study.metrics import mcnemar_exact
from crane_mjx.study.plan import GROUPS, NOMINAL_OF


def load_study(folder: pathlib.Path) -> tuple[dict, dict]:
    """(sweep.json header, run name -> result) of a sweep's output folder."""
    header_path = folder / "sweep.json"
    if not header_path.is_file():
        raise FileNotFoundError(f"{folder} holds no sweep.json (not a python -m crane_mjx.sweep output)")
    header = files.read_json_dict(header_path, "sweep header", required=("runs",))
    runs = {}
    for name in header["runs"]:
        path = folder / f"{name}.json"
        if path.is_file():
            runs[name] = files.read_json_dict(path, "evaluation result")
    return header, runs


def _pct(x) -> str:
    return "n/a" if x is None else f"{100 * x:.1f}"


def _num(x, nd=3) -> str:
    return "n/a" if x is None else f"{x:.{nd}f}"


def agreement(a: dict, b: dict) -> dict:
    """Outcome agreement of one run under two studies (same episodes)."""
    sa, sb = a["success"], b["success"]
    if len(sa) != len(sb):
        raise ValueError(f"{a['configuration']}: {len(sa)} vs {len(sb)} episodes")
    test = mcnemar_exact(sa, sb)
    same = sum(x == y for x, y in zip(sa, sb, strict=True))
    ma, mb = a["metrics"], b["metrics"]
    side = {}
    for key, path in (
        ("tracking_error_mean_m", ("tracking_error_m", "mean")),
        ("tube_delta_mean_m", ("tube_delta_m", "mean")),
        ("swing_at_lift_deg", ("swing_angle_deg", "mean_at_lift")),
        ("swing_window_deg", ("swing_angle_deg", "mean_window")),
    ):
        side[key] = [ma[path[0]][path[1]], mb[path[0]][path[1]]]
    return {
        "configuration": a["configuration"],
        "group": a.get("group"),
        "policy_tag": a.get("policy_tag", ""),
        "episodes": len(sa),
        "success": [ma["success_rate"], mb["success_rate"]],
        "success_ci95": [ma["success_ci95"], mb["success_ci95"]],
        "same_outcome": same,
        "only_a": test["a_only"],
        "only_b": test["b_only"],
        "p_value": test["p_value"],
        **side,
    }


def transfer(runs: dict) -> list[dict]:
    """Gain of each RRL run over its nominal controller on the same episodes, per scale group."""
    out = []
    for configuration, nominal in sorted(NOMINAL_OF.items(), key=lambda item: item[1]):
        for group in GROUPS:
            nom, rrl = runs.get(f"{nominal}__{group}"), runs.get(f"{configuration}__{group}")
            if nom is None or rrl is None:
                continue
            test = mcnemar_exact(nom["success"], rrl["success"])
            out.append(
                {
                    "configuration": configuration,
                    "group": group,
                    "nominal": nom["metrics"]["success_rate"],
                    "rrl": rrl["metrics"]["success_rate"],
                    "gain": rrl["metrics"]["success_rate"] - nom["metrics"]["success_rate"],
                    "only_rrl": test["b_only"],
                    "only_nominal": test["a_only"],
                    "p_value": test["p_value"],
                }
            )
    return out


def compare(folder_a: pathlib.Path, folder_b: pathlib.Path) -> dict:
    header_a, runs_a = load_study(folder_a)
    header_b, runs_b = load_study(folder_b)
    if (header_a.get("seed"), header_a.get("episodes")) != (header_b.get("seed"), header_b.get("episodes")):
        raise ValueError("the two studies differ in seed or episodes: their runs are not the same episodes")
    common = [name for name in header_a["runs"] if name in runs_a and name in runs_b]
    rows = [agreement(runs_a[n], runs_b[n]) for n in common]
    ta, tb = {(t["configuration"], t["group"]): t for t in transfer(runs_a)}, transfer(runs_b)
    transfers = [
        {
            "configuration": t["configuration"],
            "group": t["group"],
            "a": ta.get((t["configuration"], t["group"])),
            "b": t,
        }
        for t in tb
    ]

    def about(h, folder):
        return {
            "folder": str(folder),
            "backend": h.get("backend", "mjx"),
            "command": h.get("command"),
            "git_commit": h.get("git_commit"),
            "environment": h.get("environment"),
            "sweep_wall_time_s": h.get("sweep_wall_time_s"),
        }

    return {"a": about(header_a, folder_a), "b": about(header_b, folder_b), "agreement": rows, "transfer": transfers}


def markdown(report: dict) -> str:
    a, b = report["a"], report["b"]

    def hw(s):
        env = s.get("environment") or {}
        return f"{env.get('cpu', '?')}, {env.get('cpu_count', '?')} threads"

    if a["backend"] != b["backend"]:  # columns named by back-end
        la, lb = a["backend"], b["backend"]
        title = f"# The study under {la} and under {lb} physics"
    else:  # the same back-end, e.g. on two machines: columns A and B
        la, lb = "A", "B"
        title = f"# The study twice under {a['backend']} physics: {a['folder']} (A) and {b['folder']} (B)"
    out = [
        title,
        "",
        f"Produced by `python -m crane_mjx.study.compare {a['folder']} {b['folder']}` from two sweeps of the same "
        "episodes (same seed and counts):",
        "",
        f"- {la}: `{a['command']}` at commit `{a['git_commit']}` on {hw(a)}, {a['backend']} physics, "
        f"{(a['sweep_wall_time_s'] or 0) / 60:.1f} min",
        f"- {lb}: `{b['command']}` at commit `{b['git_commit']}` on {hw(b)}, {b['backend']} physics, "
        f"{(b['sweep_wall_time_s'] or 0) / 60:.1f} min",
        "",
        "## Agreement, run by run",
        "",
        f"Success in % (95 % Wilson CI); *same*: episodes with the same outcome under both; *only {la}* / "
        f"*only {lb}*: lifted under one only; p: exact McNemar test of the two studies on the discordant "
        f"episodes; TE: mean tracking error (m), swing at the lift (deg), tube δ: mean (m), {la} / {lb}.",
        "",
        f"| run | episodes | success {la} | success {lb} | same | only {la} | only {lb} | p | TE | swing @lift | "
        "tube δ |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in report["agreement"]:
        (ca, cb) = r["success_ci95"]
        out.append(
            f"| {r['configuration']} {r['group']}{' ' + r['policy_tag'] if r['policy_tag'] else ''} | "
            f"{r['episodes']} | {_pct(r['success'][0])} ({_pct(ca[0])}–"
            f"{_pct(ca[1])}) | {_pct(r['success'][1])} ({_pct(cb[0])}–{_pct(cb[1])}) | {r['same_outcome']} | "
            f"{r['only_a']} | {r['only_b']} | {r['p_value']:.2g} | {_num(r['tracking_error_mean_m'][0])} / "
            f"{_num(r['tracking_error_mean_m'][1])} | {_num(r['swing_at_lift_deg'][0], 2)} / "
            f"{_num(r['swing_at_lift_deg'][1], 2)} | {_num(r['tube_delta_mean_m'][0])} / "
            f"{_num(r['tube_delta_mean_m'][1])} |"
        )
    out += [
        "",
        "## Transfer: each policy's gain over its nominal controller",
        "",
        "Success of the nominal controller → with the residual policy on the same episodes, the gain in "
        "percentage points, the discordant episodes (only RRL lifted / only nominal lifted) and the exact "
        "McNemar p, under each back-end.",
        "",
        f"| policy | group | {la}: success | {la}: gain (pp) | {la}: +/− | {la}: p | {lb}: success | "
        f"{lb}: gain (pp) | {lb}: +/− | {lb}: p |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for t in report["transfer"]:
        cells = []
        for s in (t["a"], t["b"]):
            if s is None:
                cells += ["n/a"] * 4
            else:
                cells += [
                    f"{_pct(s['nominal'])} → {_pct(s['rrl'])}",
                    f"{100 * s['gain']:+.1f}",
                    f"{s['only_rrl']}/{s['only_nominal']}",
                    f"{s['p_value']:.2g}",
                ]
        out.append(f"| {t['configuration']} | {t['group']} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def paired_runs(path_a: pathlib.Path, path_b: pathlib.Path) -> str:
    """One line per run and the paired test of two evaluations of the same episodes."""
    a, b = (files.read_json_dict(x, "evaluation result") for x in (path_a, path_b))
    if (a.get("seed"), a.get("episodes"), a.get("scale_range")) != (
        b.get("seed"),
        b.get("episodes"),
        b.get("scale_range"),
    ):
        raise ValueError("the two runs differ in seed, episodes or scale range: they are not the same episodes")
    test = mcnemar_exact(a["success"], b["success"])
    lines = []
    for path, r in ((path_a, a), (path_b, b)):
        m = r["metrics"]
        lines.append(
            f"{path}: {r['configuration']} ({r.get('backend', 'mjx')} physics), success "
            f"{_pct(m['success_rate'])} % ({_pct(m['success_ci95'][0])}-{_pct(m['success_ci95'][1])})"
        )
    lines.append(
        f"lifted only by the first: {test['a_only']}, only by the second: {test['b_only']}, "
        f"exact McNemar p = {test['p_value']:.2g}"
    )
    return "\n".join(lines)


def main(argv=None) -> int:
    p = cli.ArgumentParser(
        prog="python -m crane_mjx.study.compare",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "study_a",
        type=pathlib.Path,
        help="a sweep's output folder (e.g. experiments/results), or one run's result JSON",
    )
    p.add_argument("study_b", type=pathlib.Path, help="another one of the same episodes (folder or JSON)")
    p.add_argument("--out", type=pathlib.Path, default=None, help="write the Markdown report here (default: print)")
    p.add_argument("--json", type=pathlib.Path, default=None, help="write the report's numbers here")
    args = p.parse_args(argv)
    try:
        for path in (args.out, args.json):
            if path is not None and not path.parent.exists():
                raise FileNotFoundError(f"output folder does not exist: {path.parent}")
        if args.study_a.is_file() and args.study_b.is_file():
            if args.json is not None:
                raise ValueError("--json needs two sweep folders; for two runs' JSONs use --out")
            text = paired_runs(args.study_a, args.study_b)
            if args.out:
                files.write_text(args.out, text + "\n")
                print(f"wrote {args.out}")
            else:
                print(text)
            return 0
        report = compare(args.study_a, args.study_b)
    except (FileNotFoundError, ValueError, KeyError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    text = markdown(report)
    if args.out:
        files.write_text(args.out, text)
        print(f"wrote {args.out}")
    else:
        print(text)
    if args.json:
        files.write_json(args.json, report)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
