"""Figures of merit computed from a run's record: settling, separation, solver statistics."""

from __future__ import annotations

import numpy as np

SETTLED_FOR = 3  # samples the error must stay within tolerance to count as settled


def settling_samples(
    errors: np.ndarray, mask: np.ndarray, start: int, tolerance: float, hold: int = SETTLED_FOR
) -> int | None:
    """Samples from ``start`` until the largest masked error is within ``tolerance`` for ``hold``.

    Parameters
    ----------
    errors : ndarray (samples, vehicles)
        Formation error of each vehicle.
    mask : ndarray of bool (samples, vehicles)
        Which errors count (followers not in fault).
    start : int
        The event's sample.
    tolerance : float
        Largest error that counts as settled.
    hold : int
        Samples the error must stay within ``tolerance``.

    Returns
    -------
    int or None
        k_s - start for the first k_s >= start that begins ``hold`` settled samples; None if never.

    Examples
    --------
    >>> e = np.array([[1.0], [0.5], [0.05], [0.05], [0.05]])
    >>> settling_samples(e, np.ones_like(e, bool), 0, 0.1)
    2
    """
    worst = np.where(mask, errors, 0.0).max(axis=1)
    ok = worst <= tolerance
    for k in range(start, len(ok) - hold + 1):
        if ok[k : k + hold].all():
            return k - start
    return None


def min_separation(x: np.ndarray, y: np.ndarray, z: np.ndarray | None = None) -> float:
    """Smallest distance between any two vehicles over the run.

    ``x``, ``y`` (and ``z``, the depth in the same unit, for the distance in 3-D) are
    (samples, vehicles); a sample where a depth is unknown counts its horizontal distance.
    """
    dx = x[:, :, None] - x[:, None, :]
    dy = y[:, :, None] - y[:, None, :]
    dist = np.hypot(dx, dy)
    if z is not None:
        dz = np.nan_to_num(z[:, :, None] - z[:, None, :])
        dist = np.hypot(dist, dz)
    n = x.shape[1]
    dist[:, np.arange(n), np.arange(n)] = np.inf
    return float(dist.min()) if n > 1 else float("inf")


def solve_time_stats(solve_ms: list[float]) -> dict:
    """Median and 99th percentile of the solve times [ms]."""
    if not solve_ms:
        return {"median_ms": None, "p99_ms": None}
    arr = np.asarray(solve_ms)
    return {"median_ms": float(np.median(arr)), "p99_ms": float(np.percentile(arr, 99))}
