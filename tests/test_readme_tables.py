"""The README's study tables are generated from the committed study's JSONs (crane_mjx.study.readme)."""

from __future__ import annotations

import json
import pathlib

from crane_mjx.study import metrics, readme

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_the_readme_tables_are_the_committed_studys():
    assert (
        readme.main(["--check", "--study", str(ROOT / readme.DEFAULT_STUDY), "--readme", str(ROOT / "README.md")]) == 0
    )


def _result(configuration, group, success, tag=""):
    n, k = len(success), sum(success)
    half = n // 2
    return {
        "configuration": configuration,
        "group": group,
        "policy_tag": tag,
        "success": success,
        "metrics": {
            "success_rate": k / n,
            "success_ci95": list(metrics.wilson_interval(k, n)),
            "success_left": sum(success[:half]) / half,
            "success_right": sum(success[half:]) / (n - half),
            "swing_angle_deg": {"mean_at_lift": 2.5},
            "tracking_error_m": {"mean": 0.05},
        },
    }


def _study(folder: pathlib.Path) -> pathlib.Path:
    g = "scale_0.5_1.5"
    runs = {
        f"tracking_antiswing__{g}": _result("tracking_antiswing", g, [True, False, False, False]),
        f"tracking_antiswing_rrl__{g}": _result("tracking_antiswing_rrl", g, [True, True, True, False]),
        f"tracking_antiswing_rrl__{g}__seed1": _result("tracking_antiswing_rrl", g, [True, True, True, True], "seed1"),
    }
    folder.mkdir()
    for name, result in runs.items():
        (folder / f"{name}.json").write_text(json.dumps(result))
    header = {
        "runs": list(runs),
        "command": "python -m crane_mjx.sweep",
        "git_commit": "0123456789abcdef",
        "backend": "native",
        "episodes": 4,
        "environment": {"cpu": "CPU", "cpu_count": 2},
        "sweep_wall_time_s": 60.0,
    }
    (folder / "sweep.json").write_text(json.dumps(header))
    return folder


def test_check_fails_on_a_hand_edited_number_and_rewrite_fixes_it(tmp_path, capsys):
    study = _study(tmp_path / "study")
    page = tmp_path / "README.md"
    page.write_text(f"# title\n\n{readme.BEGIN}\n{readme.END}\n\nafter\n")
    assert readme.main(["--study", str(study), "--readme", str(page)]) == 0
    text = page.read_text()
    assert text.startswith("# title\n\n") and text.endswith("\n\nafter\n")
    # the full system's main policy: 3 of 4 (left 2 / 2, right 1 / 2); seed1 4 of 4; nominal 1 of 4
    assert "| • | • | • | **75.0 % (" in text
    assert "75.0 / 100.0 (main / seed1) | 87.5 ± 17.7 | 90.0 (T3) / 91.7 (T4) | 100.0 / 50.0; 100.0 / 100.0 |" in text
    assert "2 / 0 (0.5); 3 / 0 (0.25)" in text  # gained / lost against the nominal, exact McNemar p
    assert readme.main(["--check", "--study", str(study), "--readme", str(page)]) == 0
    page.write_text(text.replace("87.5 ± 17.7", "88.5 ± 17.7"))
    assert readme.main(["--check", "--study", str(study), "--readme", str(page)]) == 1
    assert "differ" in capsys.readouterr().err


def test_a_readme_without_the_markers_or_a_missing_study_is_one_line(tmp_path, capsys):
    page = tmp_path / "README.md"
    page.write_text("no markers\n")
    assert readme.main(["--study", str(_study(tmp_path / "study")), "--readme", str(page)]) == 2
    assert "no block between" in capsys.readouterr().err
    assert readme.main(["--study", str(tmp_path / "missing"), "--readme", str(page)]) == 2
    assert "holds no sweep.json" in capsys.readouterr().err
