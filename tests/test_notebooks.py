"""Both notebooks execute top to bottom: the analysis one on the committed results, the live one on
2 short episodes (set through its environment variables)."""

import os
import pathlib

import nbformat
import pytest
from nbclient import NotebookClient

ROOT = pathlib.Path(__file__).resolve().parent.parent


def execute(name, tmp_path, **env):
    nb = nbformat.read(ROOT / "notebooks" / name, as_version=4)
    old = dict(os.environ)
    # no MPLBACKEND: the kernel's inline backend is what turns figures into image outputs
    os.environ.update({"CRANE_MJX_CACHE": str(ROOT / ".jax_cache"), **env})
    os.environ.pop("MPLBACKEND", None)
    try:
        NotebookClient(
            nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(ROOT / "notebooks")}}
        ).execute()
    finally:
        os.environ.clear()
        os.environ.update(old)
    return nb


def outputs(nb):
    text = []
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            text.append(out.get("text", "") or str(out.get("data", {}).get("text/plain", "")))
    return "\n".join(text)


def test_analysis_notebook_on_committed_results(tmp_path):
    results = ROOT / "experiments" / "results"
    if not (results / "sweep.json").is_file():
        pytest.fail("experiments/results holds no committed sweep (python -m crane_mjx.sweep)")
    nb = execute("analysis.ipynb", tmp_path)
    text = outputs(nb)
    assert "commit" in text and "success" in text
    images = [o for c in nb.cells for o in c.get("outputs", []) if "image/png" in o.get("data", {})]
    assert len(images) >= 3  # Figs. 4-6 (and the robustness curve when present)
    videos = [
        o["data"]["text/html"]
        for c in nb.cells
        for o in c.get("outputs", [])
        if "<video" in o.get("data", {}).get("text/html", "")
    ]
    assert len(videos) == 1 and "gained_episode.mp4" in videos[0]  # the rendered episode, shown inline
    assert (ROOT / "experiments" / "videos" / "gained_episode.mp4").stat().st_size > 100_000


@pytest.mark.slow(seconds=30)
def test_live_notebook_runs_episodes(tmp_path):
    nb = execute(
        "live_episodes.ipynb", tmp_path, CRANE_NB_EPISODES="2", CRANE_NB_STEPS="60", CRANE_NB_OUT=str(tmp_path)
    )
    assert "success" in outputs(nb)
    assert (tmp_path / "live_nominal.png").is_file()
