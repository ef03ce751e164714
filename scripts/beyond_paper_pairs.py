"""Paired comparisons between rows of different beyond-the-paper studies (same 300 episodes, seed 0).

    python scripts/beyond_paper_pairs.py [--out experiments/beyond_paper/pairs.md]

Every study of ``python -m crane_mjx.beyond_paper`` runs the same episodes, so two rows of different studies pair
episode by episode. This table pairs what the studies did not put side by side: the policy fine-tuned under
hydraulics against the policy it started from, and the policies trained under a condition against the
ideal-trained policy of the same recipe and back-end. It also checks that the nominal controller's rows, run in
every study, agree episode for episode (the studies are deterministic). No simulation: it reads study.json files.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import shlex
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
STUDIES = ROOT / "experiments" / "beyond_paper"

# (label, (study folder, configuration) of A, (study folder, configuration) of B): B against A, per condition
PAIRS = [
    (
        "fine-tuned under hydraulics vs the policy it started from",
        ("hydraulic_effects", "tracking_antiswing_rrl"),
        ("trained_under_conditions_2", "hydraulic_from_ideal"),
    ),
    (
        "trained under hydraulics vs trained ideal (same recipe, native)",
        ("trained_under_conditions_2", "ideal_trained_native"),
        ("trained_under_conditions", "hydraulic_trained"),
    ),
    (
        "trained under perception vs trained ideal (same recipe, native)",
        ("trained_under_conditions_2", "ideal_trained_native"),
        ("trained_under_conditions", "perception_trained"),
    ),
]
CONDITIONS = ("paper", "hydraulic", "perception level 1")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=pathlib.Path, default=STUDIES / "pairs.md")
    args = p.parse_args(argv)
    from crane_mjx import files
    from crane_mjx.study.metrics import mcnemar_exact

    studies = {}

    def rows_of(folder: str) -> dict:
        if folder not in studies:
            path = STUDIES / folder / "study.json"
            if not path.exists():
                raise SystemExit(f"error: no study at {path} (run crane_mjx.beyond_paper first)")
            studies[folder] = {(r["configuration"], r["condition"]): r for r in json.loads(path.read_text())["rows"]}
        return studies[folder]

    lines = [
        f"`{shlex.join(['python', 'scripts/beyond_paper_pairs.py', *(sys.argv[1:] if argv is None else argv)])}`"
        " (reads the studies' study.json; 300 episodes, seed 0)",
        "",
        "| comparison | condition | A | B | B gains / loses (McNemar p) |",
        "|---|---|---|---|---|",
    ]
    for label, (fa, ca), (fb, cb) in PAIRS:
        for cond in CONDITIONS:
            a, b = rows_of(fa).get((ca, cond)), rows_of(fb).get((cb, cond))
            if a is None or b is None:
                continue
            m = mcnemar_exact(a["success"], b["success"])
            lines.append(
                f"| {label} | {cond} | {ca} {100 * a['success_rate']:.1f} % | {cb} "
                f"{100 * b['success_rate']:.1f} % | {m['b_only']} / {m['a_only']} ({m['p_value']:.2g}) |"
            )
    lines += ["", "Nominal controller (tracking_antiswing) rows across the studies, episode for episode:", ""]
    for cond in CONDITIONS:
        found = {
            f: s[("tracking_antiswing", cond)]["success"]
            for f, s in sorted(studies.items())
            if ("tracking_antiswing", cond) in s
        }
        same = len({tuple(v) for v in found.values()}) == 1
        lines.append(f"* {cond}: {len(found)} studies, {'identical' if same else 'DIFFERENT'}")
    text = "\n".join(lines) + "\n"
    files.write_text(args.out, text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
