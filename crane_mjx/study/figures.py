"""The paper's Figs. 4-6 and a robustness curve, drawn from saved results (no simulation here).

Inputs are what ``crane_mjx.evaluate --traces`` / ``crane_mjx.sweep`` write: a traces ``.npz`` (per-step
traces of 3 left + 3 right episodes) and the sweep's ``robustness_curve.json``. The sweep and the notebooks
call the same functions; to redraw a finished study's figures from its files:

    python -m crane_mjx.study.figures experiments/results
"""

from __future__ import annotations

import argparse
import pathlib
import sys

import numpy as np

from crane_mjx import cli, files
from crane_mjx.sim.config import EnvConfig
from crane_mjx.study.plan import FULL, NOMINAL, TRAINING_GROUP
from crane_mjx.study.plotting import draw_tcp_path

CONTROL_DT = EnvConfig().control_dt  # s, the control period of the study's episodes (the paper's task)
# what a reader calls each configuration (the paper's Table 4 rows); figures never show the code identifiers
CONTROLLER_NAMES = {
    "tracking": "tracking",
    "tracking_rrl": "tracking + RRL",
    "tracking_antiswing": "tracking + anti-swing (nominal)",
    "tracking_antiswing_rrl": "tracking + anti-swing + RRL (full system)",
}


def controller_name(configuration: str) -> str:
    """The readable name of a configuration id ('tracking_antiswing_rrl' -> 'tracking + anti-swing + RRL ...')."""
    return CONTROLLER_NAMES.get(configuration, configuration)


def configuration_of(traces_path: str | pathlib.Path) -> str:
    """The configuration id of a sweep's traces file (``<configuration>__<group>_traces.npz``)."""
    return pathlib.Path(traces_path).name.split("__")[0]


def _plt():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def load_traces(path: str | pathlib.Path) -> dict:
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def _label(tr: dict, j: int) -> str:
    side = "left" if tr["side"][j] > 0 else "right"
    return f"ep {int(tr['episode'][j])} ({side}{', lifted' if tr['success'][j] else ', failed'})"


def _finish(fig, path):
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=110)
        _plt().close(fig)
    return fig


def _controller_title(fig, text: str, controller: str | None):
    fig.suptitle(text if controller is None else f"{text} — {controller}")


def trajectory_figure(tr: dict, j: int = 0, path=None, controller: str | None = None):
    """Fig. 4(a): reference vs executed TCP trajectory of one episode (3-D and top view)."""
    plt = _plt()
    n = int(tr["alive"][:, j].sum())
    tcp, ref = tr["tcp"][:n, j], tr["ref"][:n, j]
    fig = plt.figure(figsize=(11, 4.8))
    draw_tcp_path(fig.add_subplot(1, 2, 1, projection="3d"), tcp, ref)
    ax2 = fig.add_subplot(1, 2, 2)
    t = np.arange(n) * CONTROL_DT
    for k, name in enumerate("xyz"):
        ax2.plot(t, ref[:, k], "--", color=f"C{k}", lw=1)
        ax2.plot(t, tcp[:, k], color=f"C{k}", lw=1.3, label=f"{name} (solid: TCP, dashed: reference)")
    ax2.set_xlabel("time (s)"), ax2.set_ylabel("position (m)"), ax2.legend(fontsize=7)
    _controller_title(fig, f"Reference vs executed TCP trajectory, {_label(tr, j)}", controller)
    return _finish(fig, path)


def error_delta_figure(tr: dict, path=None, controller: str | None = None):
    """Fig. 5: TCP tracking error and tube delta over time, 3 episodes per side."""
    plt = _plt()
    sides = [("left", tr["side"] > 0), ("right", tr["side"] < 0)]
    fig, axes = plt.subplots(2, 2, figsize=(12, 6.5), sharex=True)
    for col, (side, mask) in enumerate(sides):
        for j in np.nonzero(mask)[0]:
            n = int(tr["alive"][:, j].sum())
            t = np.arange(n) * CONTROL_DT
            axes[0, col].plot(t, tr["tracking_error"][:n, j], lw=1.1, label=_label(tr, j))
            axes[1, col].plot(t, tr["tube_delta"][:n, j], lw=1.1, label=_label(tr, j))
        axes[0, col].set_title(f"container {side} of the truck")
        axes[0, col].axhline(0.04, color="k", ls=":", lw=0.8)
        axes[1, col].axhline(0.0, color="k", lw=0.6)
        axes[1, col].set_xlabel("time (s)")
        axes[0, col].legend(fontsize=7)
    axes[0, 0].set_ylabel("TCP tracking error (m)")
    axes[1, 0].set_ylabel("tube delta (m)")
    _controller_title(fig, "TCP tracking error and tube delta", controller)
    return _finish(fig, path)


def swing_figure(tr: dict, path=None, controller: str | None = None):
    """Fig. 6: swing angle of the discharge unit relative to gravity, same episodes; dots mark the lift."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(12, 3.8), sharey=True)
    for col, (side, mask) in enumerate([("left", tr["side"] > 0), ("right", tr["side"] < 0)]):
        for j in np.nonzero(mask)[0]:
            n = int(tr["alive"][:, j].sum())
            t = np.arange(n) * CONTROL_DT
            deg = np.degrees(tr["swing_angle"][:n, j])
            (line,) = axes[col].plot(t, deg, lw=1.1, label=_label(tr, j))
            k = int(tr["lift_step"][j])
            if 0 <= k < n:
                axes[col].plot(t[k], deg[k], "o", color=line.get_color(), ms=5)
        axes[col].set_title(f"container {side} (dot: lifting instant)")
        axes[col].set_xlabel("time (s)")
        axes[col].legend(fontsize=7)
    axes[0].set_ylabel("swing angle (deg)")
    _controller_title(fig, "Swing angle of the discharge unit", controller)
    return _finish(fig, path)


def robustness_figure(curve: list[dict], path=None):
    """Success rate and tracking error over the DR scale, one line per configuration. A configuration with one
    policy gets its Wilson 95 % band; one with several (training seeds: rows with a ``policy_tag``) its mean
    over them, with the band from the lowest to the highest."""
    plt = _plt()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4))
    for k, name in enumerate(sorted({row["configuration"] for row in curve})):
        rows = [r for r in curve if r["configuration"] == name]
        bins = sorted({tuple(r["scale_range"]) for r in rows})
        per_bin = [[r["metrics"] for r in rows if tuple(r["scale_range"]) == b] for b in bins]
        x = np.array([np.mean(b) for b in bins])
        rates = [np.array([m["success_rate"] for m in ms]) for ms in per_bin]
        policies = min(len(r) for r in rates)
        rate = np.array([r.mean() for r in rates])
        if policies > 1:
            lo, hi = np.array([r.min() for r in rates]), np.array([r.max() for r in rates])
            label = f"{controller_name(name)} (mean of {policies} seeds, band: their range)"
        else:
            lo = np.array([ms[0]["success_ci95"][0] for ms in per_bin])
            hi = np.array([ms[0]["success_ci95"][1] for ms in per_bin])
            label = f"{controller_name(name)} (band: Wilson 95 %)"
        ax1.plot(x, 100 * rate, "o-", color=f"C{k}", label=label)
        ax1.fill_between(x, 100 * lo, 100 * hi, color=f"C{k}", alpha=0.15, lw=0)
        te = np.array(
            [
                np.nanmean(
                    [np.nan if m["tracking_error_m"]["mean"] is None else m["tracking_error_m"]["mean"] for m in ms]
                )
                for ms in per_bin
            ]
        )
        ax2.plot(x, te, "o-", color=f"C{k}", label=controller_name(name))
    for ax in (ax1, ax2):
        ax.axvspan(0.5, 1.5, color="grey", alpha=0.1, lw=0, label="training range")
        ax.set_xlabel("randomisation scale (bin centre)")
        ax.legend(fontsize=8)
    ax1.set_ylabel("success rate (%)")
    ax2.set_ylabel("tracking error, mean of episode means (m)")
    return _finish(fig, path)


def draw_study_figures(out: pathlib.Path, curve: list[dict] | None = None) -> list[pathlib.Path]:
    """Figs. 4-6 from the study's traces (the full system's in the training group, else the nominal
    controller's, named as the sweep names its runs) and the robustness curve (``curve``, or
    ``robustness_curve.json`` in ``out``) into ``out``; returns the files written."""

    study_traces = [f"{configuration}__{TRAINING_GROUP}_traces.npz" for configuration in (FULL, NOMINAL)]
    written = []
    if curve is None and (out / "robustness_curve.json").is_file():
        curve = files.read_json(out / "robustness_curve.json", "robustness curve")
    if curve:
        robustness_figure(curve, out / "robustness_curve.png")
        written.append(out / "robustness_curve.png")
    traces = next((out / name for name in study_traces if (out / name).is_file()), None)
    if traces is not None:
        tr = load_traces(traces)
        shown = controller_name(configuration_of(traces))
        for name, draw in (
            ("fig4_trajectory.png", lambda p: trajectory_figure(tr, 0, p, controller=shown)),
            ("fig5_error_delta.png", lambda p: error_delta_figure(tr, p, controller=shown)),
            ("fig6_swing.png", lambda p: swing_figure(tr, p, controller=shown)),
        ):
            draw(out / name)
            written.append(out / name)
    return written


def main(argv=None) -> int:
    p = cli.ArgumentParser(
        prog="python -m crane_mjx.study.figures",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("results", type=pathlib.Path, help="a sweep's output folder (e.g. experiments/results)")
    args = p.parse_args(argv)
    if not args.results.is_dir():
        print(f"error: no such folder: {args.results}", file=sys.stderr)
        return 2
    written = draw_study_figures(args.results)
    if not written:
        print(f"error: {args.results} holds no traces or robustness curve of a sweep", file=sys.stderr)
        return 2
    print("wrote " + ", ".join(str(w) for w in written))
    return 0


if __name__ == "__main__":
    sys.exit(main())
