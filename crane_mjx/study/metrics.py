"""The paper's evaluation metrics (its Tables 3 and 4), computed from per-step traces of a batch of episodes.

Pure numpy on (T, B) arrays: T control steps, B episodes, ``alive[t, b]`` true while step t belongs to
episode b (up to and including its first done). Every aggregation is two-stage, so that a long episode
does not weigh more than a short one:

* ``<metric>_mean`` / ``<metric>_std``: each episode's mean over all of its alive steps, then the mean and
  the (population, ddof=0) standard deviation of these per-episode means over the episodes.
* ``<metric>_mean_700_1200`` / ``..._std_700_1200``: the same, with each episode's mean taken over its
  alive steps t in [700, 1200) only (``WINDOW``); episodes with no alive step there (ended before step
  700) are left out, and ``n_window`` says how many remain.
* swing ``_at_lift``: the swing angle at the lifting instant, i.e. after the first control step run in
  segment C (the TCP has reached the last alignment point inside the rings and the reference starts to
  rise); ``lift_index`` is that step's 0-based row in the traces (``State.task.lift_step``; -1 if never
  reached). Mean and std over the episodes that reached it (``n_lift``).
* success: the share of episodes whose container was lifted by the hooks (z^c > 0.5 m) when they ended,
  with the Wilson 95 % score interval.
* episodes that ended ``unstable`` (numerical failure of the physics: the env kept the state before the
  failing step, so their last values are not physics) count as failures in the success rate, and are left
  out of every other column; ``unstable_episodes`` says how many there were.

Steps are counted from 1 (the first control step after reset is step 1), as ``State.task.step``.
"""

from __future__ import annotations

import numpy as np

WINDOW = (700, 1200)  # control steps [start, stop) of the paper's "[700, 1200)" columns
Z95 = 1.959964


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion k/n (returns (0, 1) for n = 0)."""
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    den = 1 + z**2 / n
    centre = (p + z**2 / (2 * n)) / den
    half = z * np.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / den
    return (float(centre - half), float(centre + half))


def per_episode_mean(x: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean of x (T, B) over the masked steps of each episode -> (means (B,), has_any_step (B,))."""
    count = mask.sum(axis=0)
    total = np.where(mask, x, 0.0).sum(axis=0)
    has = count > 0
    return np.where(has, total / np.maximum(count, 1), np.nan), has


def _mean_std(values: np.ndarray) -> tuple[float | None, float | None]:
    values = values[np.isfinite(values)]
    if values.size == 0:
        return None, None
    return float(values.mean()), float(values.std())


def window_mask(alive: np.ndarray, window: tuple[int, int] = WINDOW) -> np.ndarray:
    """alive restricted to control steps t (1-based) with window[0] <= t < window[1]."""
    steps = np.arange(1, alive.shape[0] + 1)[:, None]
    return alive & (steps >= window[0]) & (steps < window[1])


def two_stage(x: np.ndarray, alive: np.ndarray, window: tuple[int, int] = WINDOW) -> dict:
    """Mean/std over episodes of per-episode means, over all alive steps and over the window."""
    full, _ = per_episode_mean(x, alive)
    win, has_win = per_episode_mean(x, window_mask(alive, window))
    mean, std = _mean_std(full)
    wmean, wstd = _mean_std(win)
    return {"mean": mean, "std": std, "mean_window": wmean, "std_window": wstd, "n_window": int(has_win.sum())}


def at_index(x: np.ndarray, index: np.ndarray) -> np.ndarray:
    """x[index[b], b] for episodes with 0 <= index < T (0-based trace row), NaN for the others."""
    valid = (index >= 0) & (index < x.shape[0])
    vals = x[np.clip(index, 0, x.shape[0] - 1), np.arange(x.shape[1])]
    return np.where(valid, vals, np.nan)


def success_summary(success: np.ndarray, side: np.ndarray) -> dict:
    """Success rate, count, Wilson 95 % interval and per-side rates (side +1 left, -1 right) of episodes."""
    n, k = int(success.size), int(np.sum(success))
    left, right = side > 0, side < 0
    return {
        "success_rate": k / n if n else None,
        "success_count": k,
        "success_ci95": list(wilson_interval(k, n)),
        "success_left": float(np.mean(success[left])) if left.any() else None,
        "success_right": float(np.mean(success[right])) if right.any() else None,
    }


def paper_metrics(
    tracking_error: np.ndarray,
    swing_angle: np.ndarray,
    tube_delta: np.ndarray,
    alive: np.ndarray,
    lift_index: np.ndarray,
    success: np.ndarray,
    side: np.ndarray,
    window: tuple[int, int] = WINDOW,
    unstable: np.ndarray | None = None,
) -> dict:
    """All columns of the paper's Tables 3/4 (+ Wilson interval, per-side success, counts).

    tracking_error, tube_delta in m, swing_angle in rad (reported in degrees), all (T, B); lift_index (B,)
    0-based trace row of the first step run in segment C, -1 if never reached; success (B,) bool; side (B,)
    +1 left, -1 right;
    unstable (B,) bool: episodes that ended in a numerical failure (left out of all but the success columns).
    """
    unstable = np.zeros(success.shape, bool) if unstable is None else np.asarray(unstable, bool)
    alive = alive.astype(bool) & ~unstable[None, :]
    lift_index = np.where(unstable, -1, np.asarray(lift_index))
    n = int(success.size)
    te = two_stage(tracking_error, alive, window)
    td = two_stage(tube_delta, alive, window)
    sw = two_stage(np.degrees(swing_angle), alive, window)
    lift_vals = at_index(np.degrees(swing_angle), np.asarray(lift_index))
    lift_mean, lift_std = _mean_std(lift_vals)
    left, right = side > 0, side < 0
    return {
        "episodes": n,
        "episodes_left": int(left.sum()),
        "episodes_right": int(right.sum()),
        "window": list(window),
        "tracking_error_m": te,
        "tube_delta_m": td,
        "swing_angle_deg": {
            "mean_at_lift": lift_mean,
            "std_at_lift": lift_std,
            "n_lift": int(np.isfinite(lift_vals).sum()),
            "mean_window": sw["mean_window"],
            "std_window": sw["std_window"],
            "n_window": sw["n_window"],
            "mean": sw["mean"],
            "std": sw["std"],
        },
        **success_summary(success, side),
        "unstable_episodes": int(unstable.sum()),
    }


def batch_metrics(batch, window: tuple[int, int] = WINDOW) -> dict:
    """paper_metrics of a ``runner.EpisodeBatch``."""
    tr = batch.traces
    unstable = np.asarray(batch.cause_names) == "unstable"
    return paper_metrics(
        tr["tracking_error"],
        tr["swing_angle"],
        tr["tube_delta"],
        batch.alive,
        np.asarray(batch.lift_step),
        batch.success,
        batch.side,
        window,
        unstable,
    )


def mcnemar_exact(success_a, success_b) -> dict:
    """Paired comparison of two configurations run on the same episodes (same seed): exact two-sided
    McNemar test on the discordant pairs. a_only = episodes only a lifted, b_only = only b lifted."""
    from math import comb

    a = np.asarray(success_a, bool)
    b = np.asarray(success_b, bool)
    if a.shape != b.shape:
        raise ValueError(f"paired comparison needs the same episodes, got {a.shape} and {b.shape}")
    a_only, b_only = int(np.sum(a & ~b)), int(np.sum(~a & b))
    n = a_only + b_only
    tail = sum(comb(n, i) for i in range(min(a_only, b_only) + 1)) / 2**n if n else 1.0
    return {"a_only": a_only, "b_only": b_only, "p_value": float(min(1.0, 2 * tail))}
