"""Figures of merit computed from a run's record: settling, separation, solver statistics."""

from __future__ import annotations

import numpy as np

SETTLED_FOR = 3  # samples the error must stay within tolerance to count as settled
STANDSTILL_MOVE = 0.05  # formation units per sample: a vehicle moving less is standing still
CIRCLE_SAMPLES = 6  # a glider's full turn at w_max = pi/3 a sample: circling nets nothing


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


def _held_still(q, errors, leaders, v0) -> np.ndarray:
    """(samples - 1, vehicles): held still or circling from k on while its leader moved on."""
    move, window = STANDSTILL_MOVE, CIRCLE_SAMPLES
    moved = np.hypot(*(q[1:, :, :2] - q[:-1, :, :2]).transpose(2, 0, 1))
    # what each vehicle's leader moved (V0 for the main leader; none: as if it moved)
    fleet = np.concatenate([np.hypot(*np.diff(v0, axis=0).T)[:, None], moved], axis=1)
    lead = leaders[:-1]
    leader_moved = np.take_along_axis(fleet, np.clip(lead, 0, None), axis=1)
    leader_moved = np.where(lead >= 0, leader_moved, np.inf)
    # net movement and fall of the error a sample over the window ahead (shorter at the end)
    ahead = np.minimum(np.arange(len(q) - 1) + window, len(q) - 1)
    span = (ahead - np.arange(len(q) - 1))[:, None]
    net = np.hypot(*(q[ahead, :, :2] - q[:-1, :, :2]).transpose(2, 0, 1)) / span
    closing = (errors[:-1] - errors[ahead]) / span >= move
    held = (moved < move) | (net < move)
    return held & (leader_moved >= move) & ~closing


def standstill(
    q: np.ndarray,
    errors: np.ndarray,
    counts: np.ndarray,
    leaders: np.ndarray,
    v0: np.ndarray,
    tolerance: float,
    names: list[str],
) -> dict:
    """Samples in which a healthy vehicle was held still, or in circles, while its slot moved on.

    A vehicle stands still in sample k when it counts (healthy, with a slot), is more than
    ``tolerance`` from its slot and moves less than :data:`STANDSTILL_MOVE` from k to k + 1 --
    or less than that a sample, net, over the next :data:`CIRCLE_SAMPLES` (a glider, which
    cannot stop, circling) -- while its leader (V0 for the main leader) moves at least that much
    and its error does not fall by as much a sample over the window: what a fleet held in a
    deadlock by its own collision constraints does. A vehicle that waits for its slot to come to
    it (it cannot go astern) or keeps formation on a stopped leader (a faulty one, until FTC
    replaces it p samples later) is not held still.

    Parameters
    ----------
    q : ndarray (samples, vehicles, 3)
        True configurations, formation units.
    errors : ndarray (samples, vehicles)
        Formation error of each vehicle.
    counts : ndarray of bool (samples, vehicles)
        Which vehicles count (healthy, with a slot).
    leaders : ndarray of int (samples, vehicles)
        Each vehicle's leader (1-based; 0: V0; -1: none).
    v0 : ndarray (samples, 2)
        V0's position.
    tolerance : float
        Formation tolerance.
    names : list of str
        Vehicle names.

    Returns
    -------
    dict
        ``samples`` (samples with at least one vehicle standing still), ``longest`` (the longest
        run of consecutive samples one vehicle stood still) and ``vehicles`` (their names).

    Examples
    --------
    >>> q = np.zeros((4, 1, 3)); q[:, 0, 0] = [0, 0, 0, 1]
    >>> v0 = np.column_stack([np.arange(4.0), np.zeros(4)])
    >>> standstill(q, np.array([[1.0], [2], [3], [3]]), np.ones((4, 1), bool),
    ...            np.zeros((4, 1), int), v0, 0.1, ["V1"])
    {'samples': 2, 'longest': 2, 'vehicles': ['V1']}
    """
    still = counts[:-1] & (errors[:-1] > tolerance) & _held_still(q, errors, leaders, v0)
    longest = 0
    for column in still.T:
        run = 0
        for flag in column.tolist():
            run = run + 1 if flag else 0
            longest = max(longest, run)
    return {
        "samples": int(still.any(axis=1).sum()),
        "longest": longest,
        "vehicles": [names[i] for i in np.flatnonzero(still.any(axis=0))],
    }
