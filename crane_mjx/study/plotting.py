"""Figures of single episodes (matplotlib, Agg backend: works headless)."""

from __future__ import annotations

import pathlib

import numpy as np

from crane_mjx.sim.trajectory import SEGMENT_B, SEGMENT_C


def draw_tcp_path(ax, tcp, ref) -> None:
    """Reference (active control point) vs executed TCP on a 3-D axis."""
    ax.plot(*ref.T, "k--", lw=1.2, label="reference (active control point)")
    ax.plot(*tcp.T, "C0", lw=1.5, label="executed TCP")
    ax.scatter(*tcp[0], c="g", s=20, label="start")
    ax.set_xlabel("x (m)"), ax.set_ylabel("y (m)"), ax.set_zlabel("z (m)")
    ax.legend(fontsize=7, loc="upper left")


def plot_episode(batch, index: int, path: str | pathlib.Path, title: str = "", control_dt: float = 0.02):
    """Reference vs executed TCP path (3-D), tracking error / tube delta, swing and z^c over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    alive = batch.alive[:, index]
    n = int(alive.sum())
    t = np.arange(n) * control_dt
    tcp = batch.traces["tcp"][:n, index]
    ref = batch.traces["ref"][:n, index]
    seg = batch.traces["segment"][:n, index]
    fig = plt.figure(figsize=(13, 7.5))
    ax = fig.add_subplot(2, 2, 1, projection="3d")
    draw_tcp_path(ax, tcp, ref)
    ax.set_title("TCP path")

    def shade(axis):
        for value, colour in ((SEGMENT_B, "C1"), (SEGMENT_C, "C2")):
            idx = np.nonzero(seg == value)[0]
            if idx.size:
                axis.axvspan(t[idx[0]], t[idx[-1]], color=colour, alpha=0.12, lw=0)

    ax2 = fig.add_subplot(2, 2, 2)
    ax2.plot(t, batch.traces["tracking_error"][:n, index], label="tracking error (m)")
    ax2.plot(t, batch.traces["tube_delta"][:n, index], label="tube delta (m)")
    ax2.axhline(0, color="k", lw=0.5)
    shade(ax2)
    ax2.set_xlabel("time (s)"), ax2.legend(fontsize=8), ax2.set_title("tracking (shaded: B orange, C green)")
    ax3 = fig.add_subplot(2, 2, 3)
    ax3.plot(t, np.degrees(batch.traces["swing_angle"][:n, index]), "C3")
    shade(ax3)
    ax3.set_xlabel("time (s)"), ax3.set_ylabel("swing angle (deg)"), ax3.set_title("discharge-unit swing to gravity")
    ax4 = fig.add_subplot(2, 2, 4)
    ax4.plot(t, batch.traces["container_height"][:n, index], "C4")
    ax4.axhline(0.5, color="k", ls=":", lw=1, label="success z^c = 0.5 m")
    shade(ax4)
    ax4.set_xlabel("time (s)"), ax4.set_ylabel("z^c (m)"), ax4.legend(fontsize=8)
    ax4.set_title(f"container lowest-corner height (success: {bool(batch.success[index])})")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
