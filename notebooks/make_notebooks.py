"""Writes the two notebooks from the cells below and executes them, so that they are committed with their
outputs and can be read without running them (edit here, rerun, commit both):

    python notebooks/make_notebooks.py               # write and execute (live episodes: a few minutes on 2 cores)
    python notebooks/make_notebooks.py --no-execute  # write only
"""

import pathlib
import sys

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = pathlib.Path(__file__).parent

analysis = [
    new_markdown_cell(
        "# crane_mjx — results analysis\n\n"
        "Loads the committed evaluation study (`experiments/results/`, written by `python -m crane_mjx.sweep`) "
        "and redraws the paper's Tables 3 and 4, Figs. 4–6 and the robustness curve. No simulation runs here. "
        "Set `CRANE_RESULTS` to read another sweep's output folder."),
    new_code_cell(
        "import csv, json, os, pathlib\n"
        "from IPython.display import Markdown, display\n"
        "from crane_mjx.study import figures\n\n"
        "root = pathlib.Path(os.environ.get('CRANE_REPO', pathlib.Path.cwd()))\n"
        "if not (root / 'experiments').is_dir():\n"
        "    root = root.parent  # started from notebooks/\n"
        "RESULTS = pathlib.Path(os.environ.get('CRANE_RESULTS', root / 'experiments' / 'results'))\n"
        "sweep = json.loads((RESULTS / 'sweep.json').read_text())\n"
        "print(sweep['command'], '| commit', sweep['git_commit'], '|', sweep['environment'].get('device'),\n"
        "      '|', f\"{sweep['sweep_wall_time_s'] / 60:.1f} min\")"),
    new_markdown_cell("## Tables 3 and 4 (as written by the sweep)"),
    new_code_cell("display(Markdown((RESULTS / 'tables.md').read_text()))"),
    new_markdown_cell("## Success rate of every run (`results.csv`)"),
    new_code_cell(
        "with open(RESULTS / 'results.csv') as f:\n"
        "    rows = list(csv.DictReader(f))\n"
        "for r in rows:\n"
        "    print(f\"{r['configuration']:24s} {r['group']:16s} {r['scale_lo']:>5s}-{r['scale_hi']:<5s} \"\n"
        "          f\"success {100 * float(r['success_rate']):5.1f} %  \"\n"
        "          f\"[{100 * float(r['success_ci95_lo']):.1f}, {100 * float(r['success_ci95_hi']):.1f}]  \"\n"
        "          f\"TE {float(r['te_mean']):.3f} m\")"),
    new_markdown_cell("## Figs. 4–6: representative episodes of the full system in the training range"),
    new_code_cell(
        "traces = sorted(RESULTS.glob('*scale_0.5_1.5_traces.npz'))\n"
        "pick = [p for p in traces if p.name.startswith('tracking_antiswing_rrl__')] or traces\n"
        "tr = figures.load_traces(pick[0])\n"
        "shown = figures.controller_name(figures.configuration_of(pick[0]))\n"
        "print(pick[0].name, '->', shown)\n"
        "figures.trajectory_figure(tr, 0, controller=shown);\n"
        "figures.error_delta_figure(tr, controller=shown);\n"
        "figures.swing_figure(tr, controller=shown);"),
    new_markdown_cell("## Robustness over the randomisation scale (beyond the paper)"),
    new_code_cell(
        "curve_file = RESULTS / 'robustness_curve.json'\n"
        "if curve_file.is_file():\n"
        "    figures.robustness_figure(json.loads(curve_file.read_text()));\n"
        "else:\n"
        "    print('no robustness curve in', RESULTS)"),
    new_markdown_cell(
        "## One episode, rendered\n\n"
        "Episode 1 of the study: the nominal controller (top) raises the hooks past the rings without hooking them; "
        "the full-system policy (bottom) hooks and lifts the container. "
        "The whole episode from both cameras is `experiments/videos/gained_episode.mp4` (played below when this "
        "notebook runs in Jupyter); the clip here is the README's GIF. Both were made with `python -m crane_mjx.render` "
        "(docs/rendering.md; the command is printed below).\n\n"
        "![episode 1, 8-17 s: nominal (top), full-system RRL policy (bottom)](../experiments/videos/readme_gained.gif)"),
    new_code_cell(
        "from IPython.display import Video\n"
        "video = root / 'experiments' / 'videos' / 'gained_episode.mp4'\n"
        "record = json.loads(video.with_name(video.name + '.json').read_text())\n"
        "print(record['command'], '| commit', record['git_commit'][:7], '|', record['outcome'])\n"
        "# a link to the file, not the file itself: the notebook stays small (the MP4 is 3 MB)\n"
        "Video(os.path.relpath(video, pathlib.Path.cwd()), embed=False, width=720)"),
]

live = [
    new_markdown_cell(
        "# crane_mjx — live episodes\n\n"
        "Runs a few randomised episodes of the nominal controller (and, if a trained policy is committed, of "
        "nominal + residual) on this machine and plots them. The physics is MuJoCo's C engine (`native`): on a "
        "CPU it runs the same episodes as MJX several times faster; `CRANE_NB_BACKEND=mjx` runs them under MJX "
        "(on 2 CPU cores its first run compiles for minutes). `CRANE_NB_EPISODES` / `CRANE_NB_STEPS` make it "
        "smaller (the tests use 2 episodes of 60 steps)."),
    new_code_cell(
        "import os, pathlib\n"
        "import crane_mjx  # sets the XLA CPU flags before JAX starts\n"
        "from crane_mjx.study.conditions import eval_env_config, load_policy\n"
        "from crane_mjx.study.evaluate import evaluate\n"
        "from crane_mjx.study.plotting import plot_episode\n"
        "from IPython.display import Image, display\n\n"
        "EPISODES = int(os.environ.get('CRANE_NB_EPISODES', 4))\n"
        "STEPS = int(os.environ.get('CRANE_NB_STEPS', 1300))\n"
        "BACKEND = os.environ.get('CRANE_NB_BACKEND', 'native')\n"
        "root = pathlib.Path.cwd() if (pathlib.Path.cwd() / 'experiments').is_dir() else pathlib.Path.cwd().parent\n"
        "POLICY = root / 'experiments' / 'policies' / 'tracking_antiswing_rrl'\n"
        "out = pathlib.Path(os.environ.get('CRANE_NB_OUT', '/tmp'))"),
    new_markdown_cell("## Nominal controller (tracking + anti-swing)"),
    new_code_cell(
        "cfg = eval_env_config(None, antiswing=True, episode_steps=STEPS, backend=BACKEND)\n"
        "result, batch = evaluate(cfg, None, EPISODES, seed=0, batch_size=EPISODES, progress=False)\n"
        "print('success', result['metrics']['success_rate'], '| causes', result['termination_causes'])\n"
        "plot_episode(batch, 0, out / 'live_nominal.png', title='nominal, episode 0')\n"
        "display(Image(str(out / 'live_nominal.png')))"),
    new_markdown_cell("## Nominal + residual policy (if one is committed)"),
    new_code_cell(
        "if POLICY.exists():\n"
        "    pi = load_policy(POLICY)\n"
        "    cfg = eval_env_config(pi, episode_steps=STEPS, backend=BACKEND)\n"
        "    result, batch = evaluate(cfg, pi, EPISODES, seed=0, batch_size=EPISODES, progress=False)\n"
        "    print('policy step', pi.step, '| success', result['metrics']['success_rate'])\n"
        "    plot_episode(batch, 0, out / 'live_rrl.png', title=f'nominal + residual (step {pi.step}), episode 0')\n"
        "    display(Image(str(out / 'live_rrl.png')))\n"
        "else:\n"
        "    print('no committed policy at', POLICY)"),
]

for name, cells in (("analysis.ipynb", analysis), ("live_episodes.ipynb", live)):
    nb = new_notebook(cells=cells, metadata={"kernelspec": {"name": "python3", "display_name": "Python 3",
                                                            "language": "python"}})
    if "--no-execute" not in sys.argv:
        from nbclient import NotebookClient

        NotebookClient(nb, timeout=1800, kernel_name="python3", resources={"metadata": {"path": str(HERE)}}).execute()
    nbformat.write(nb, HERE / name)
    print("wrote", HERE / name)
