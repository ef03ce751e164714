"""The paper's Figs. 4-6 and a robustness curve, drawn from saved results (no simulation here).

Inputs are what ``crane_mjx.evaluate --traces`` / ``crane_mjx.sweep`` write: a traces ``.npz`` (per-step
traces of 3 left + 3 right episodes; the sweep writes one per policy of a configuration, training seeds
included, and the figures then show the seeds' mean with their range as a band) and the sweep's
``robustness_curve.json``. The sweep and the notebooks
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


def _same_episodes(a: dict, b: dict) -> bool:
    """Whether two traces files hold the same representative episodes (a band over seeds needs them)."""
    return np.array_equal(a["episode"], b["episode"])


def _as_seeds(traces: dict | list[dict]) -> list[dict]:
    """One policy's traces, or several policies' (training seeds) of the same episodes, as a list."""
    seeds = [traces] if isinstance(traces, dict) else list(traces)
    if not seeds:
        raise ValueError("no traces given")
    for other in seeds[1:]:
        if not _same_episodes(other, seeds[0]):
            raise ValueError("the traces are of different episodes; a band over seeds needs the same ones")
    return seeds


def band_over_seeds(
    seeds: list[dict], key: str, j: int, component: int | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Time (s), mean, lowest and highest of ``traces[key][:, j]`` (``[:, j, component]`` for a vector trace)
    over the seeds whose episode ``j`` is still running at that step; until the last of them ends."""
    index = (slice(None), j) if component is None else (slice(None), j, component)
    values = np.stack([tr[key][index] for tr in seeds]).astype(float)  # (seeds, T)
    alive = np.stack([tr["alive"][:, j] for tr in seeds]).astype(bool)
    if not alive.any():
        return (np.zeros(0),) * 4
    n = int(alive.any(axis=0).nonzero()[0].max()) + 1
    # episodes end at their first done and stay ended, so every step up to n has a seed still running
    masked = np.where(alive[:, :n], values[:, :n], np.nan)
    return np.arange(n) * CONTROL_DT, np.nanmean(masked, axis=0), np.nanmin(masked, axis=0), np.nanmax(masked, axis=0)


def _label(seeds: list[dict], j: int) -> str:
    side = "left" if seeds[0]["side"][j] > 0 else "right"
    lifted = sum(bool(tr["success"][j]) for tr in seeds)
    if len(seeds) == 1:
        return f"ep {int(seeds[0]['episode'][j])} ({side}{', lifted' if lifted else ', failed'})"
    return f"ep {int(seeds[0]['episode'][j])} ({side}, lifted by {lifted}/{len(seeds)} seeds)"


def _band(ax, seeds: list[dict], key: str, j: int, color: str, label: str, scale=lambda v: v, component=None, **line):
    """The seeds' mean of one episode's trace as a line, their range as a band (none for one seed)."""
    t, mean, lo, hi = band_over_seeds(seeds, key, j, component)
    ax.plot(t, scale(mean), color=color, label=label, **line)
    if len(seeds) > 1:
        ax.fill_between(t, scale(lo), scale(hi), color=color, alpha=0.2, lw=0)


def _finish(fig, path):
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=110)
        _plt().close(fig)
    return fig


def _controller_title(fig, text: str, controller: str | None, seeds: int = 1):
    text = text if controller is None else f"{text} — {controller}"
    fig.suptitle(text + (f"\nmean of {seeds} training seeds, band: their range" if seeds > 1 else ""))


def trajectory_figure(traces: dict | list[dict], j: int = 0, path=None, controller: str | None = None):
    """Fig. 4(a): reference vs executed TCP trajectory of one episode (3-D and top view); with several seeds'
    traces, each seed's path in 3-D and their mean and range over time."""
    plt = _plt()
    seeds = _as_seeds(traces)
    fig = plt.figure(figsize=(11, 4.8))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    for k, tr in enumerate(seeds):
        n = int(tr["alive"][:, j].sum())
        if k == 0:
            draw_tcp_path(ax3, tr["tcp"][:n, j], tr["ref"][:n, j])
        else:
            ax3.plot(*tr["ref"][:n, j].T, "k--", lw=0.6, alpha=0.5)
            ax3.plot(*tr["tcp"][:n, j].T, "C0", lw=0.9, alpha=0.6)
    ax2 = fig.add_subplot(1, 2, 2)
    for k, name in enumerate("xyz"):
        _band(ax2, seeds, "ref", j, f"C{k}", None, component=k, ls="--", lw=1)
        _band(ax2, seeds, "tcp", j, f"C{k}", f"{name} (solid: TCP, dashed: reference)", component=k, lw=1.3)
    ax2.set_xlabel("time (s)"), ax2.set_ylabel("position (m)"), ax2.legend(fontsize=7)
    _controller_title(fig, f"Reference vs executed TCP trajectory, {_label(seeds, j)}", controller, len(seeds))
    return _finish(fig, path)


def error_delta_figure(traces: dict | list[dict], path=None, controller: str | None = None):
    """Fig. 5: TCP tracking error and tube delta over time, 3 episodes per side (a band over seeds if given)."""
    plt = _plt()
    seeds = _as_seeds(traces)
    side = seeds[0]["side"]
    fig, axes = plt.subplots(2, 2, figsize=(12, 6.5), sharex=True)
    for col, (name, mask) in enumerate([("left", side > 0), ("right", side < 0)]):
        for c, j in enumerate(np.nonzero(mask)[0]):
            _band(axes[0, col], seeds, "tracking_error", j, f"C{c}", _label(seeds, j), lw=1.1)
            _band(axes[1, col], seeds, "tube_delta", j, f"C{c}", _label(seeds, j), lw=1.1)
        axes[0, col].set_title(f"container {name} of the truck")
        axes[0, col].axhline(0.04, color="k", ls=":", lw=0.8)
        axes[1, col].axhline(0.0, color="k", lw=0.6)
        axes[1, col].set_xlabel("time (s)")
        axes[0, col].legend(fontsize=7)
    axes[0, 0].set_ylabel("TCP tracking error (m)")
    axes[1, 0].set_ylabel("tube delta (m)")
    _controller_title(fig, "TCP tracking error and tube delta", controller, len(seeds))
    return _finish(fig, path)


def swing_figure(traces: dict | list[dict], path=None, controller: str | None = None):
    """Fig. 6: swing angle of the discharge unit relative to gravity, same episodes; dots mark the lift (one
    per seed that lifted)."""
    plt = _plt()
    seeds = _as_seeds(traces)
    side = seeds[0]["side"]
    fig, axes = plt.subplots(1, 2, figsize=(12, 3.8), sharey=True)
    for col, (name, mask) in enumerate([("left", side > 0), ("right", side < 0)]):
        for c, j in enumerate(np.nonzero(mask)[0]):
            _band(axes[col], seeds, "swing_angle", j, f"C{c}", _label(seeds, j), scale=np.degrees, lw=1.1)
            for tr in seeds:
                k = int(tr["lift_step"][j])
                if 0 <= k < int(tr["alive"][:, j].sum()):
                    axes[col].plot(k * CONTROL_DT, np.degrees(tr["swing_angle"][k, j]), "o", color=f"C{c}", ms=4)
        axes[col].set_title(f"container {name} (dot: lifting instant)")
        axes[col].set_xlabel("time (s)")
        axes[col].legend(fontsize=7)
    axes[0].set_ylabel("swing angle (deg)")
    _controller_title(fig, "Swing angle of the discharge unit", controller, len(seeds))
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


def seed_traces(out: pathlib.Path, configuration: str) -> list[pathlib.Path]:
    """The training-group traces of a configuration's policies in a study folder: the main policy's
    (``<configuration>__<group>_traces.npz``) first, then further seeds' (``..__<tag>_traces.npz``) by tag."""
    main = out / f"{configuration}__{TRAINING_GROUP}_traces.npz"
    if not main.is_file():
        return []
    return [main, *sorted(out.glob(f"{configuration}__{TRAINING_GROUP}__*_traces.npz"))]


def draw_study_figures(out: pathlib.Path, curve: list[dict] | None = None) -> list[pathlib.Path]:
    """Figs. 4-6 from the study's traces (the full system's in the training group, a band over its seeds where
    the study has several, else the nominal controller's, named as the sweep names its runs) and the
    robustness curve (``curve``, or ``robustness_curve.json`` in ``out``) into ``out``; returns the files
    written."""

    written = []
    if curve is None and (out / "robustness_curve.json").is_file():
        curve = files.read_json(out / "robustness_curve.json", "robustness curve")
    if curve:
        robustness_figure(curve, out / "robustness_curve.png")
        written.append(out / "robustness_curve.png")
    paths = seed_traces(out, FULL) or seed_traces(out, NOMINAL)
    if paths:
        seeds = [load_traces(path) for path in paths]
        seeds = [tr for tr in seeds if _same_episodes(tr, seeds[0])]  # a seed's traces of other episodes: left out
        shown = controller_name(configuration_of(paths[0]))
        for name, draw in (
            ("fig4_trajectory.png", lambda p: trajectory_figure(seeds, 0, p, controller=shown)),
            ("fig5_error_delta.png", lambda p: error_delta_figure(seeds, p, controller=shown)),
            ("fig6_swing.png", lambda p: swing_figure(seeds, p, controller=shown)),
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
