"""Re-run LOC offline on a run's log: exactly as it ran, or another filter on the same data.

:func:`replay_exact` re-runs every agent's filter on what the log says it took from the LAN
(``loc_*``: which measurements arrived, the movements each prediction used, the guard's
restarts), through the same step function LOC calls, and gives the estimate the fleet flew on.
:func:`replay` runs any filter setting on everything the vehicles measured, as if the LAN had
lost nothing: a comparison of filters free of the closed loop.

The NetCDF log of a run holds, per sample and vehicle, the applied controls (``v``, ``s``,
``w``), the dead-reckoned movements of the sample before (``dr_forward``,
``dr_lateral``, ``dr_turn``), the measurements (``meas_heading``, ``meas_range`` to ``range_to``,
``meas_gps_x``, ``meas_gps_y``) and the truth (``x``, ``y``, ``theta``), so any filter setting can
be compared with another on identical data, free of the closed loop. The replay runs the filter
as LOC does (:mod:`uuvsim.agent.loc`): one sample behind, on the measured movements, each
estimate carried one sample further with the applied controls.

Examples
--------
>>> from uuvsim.estimation.replay import replay  # doctest: +SKIP
>>> est = replay(xr.open_dataset("out/trajectory.nc"), settings)  # doctest: +SKIP
"""

from __future__ import annotations

import copy

import numpy as np

from uuvsim.estimation.aekf import AdaptiveEkf, AekfSettings, initial_variances
from uuvsim.estimation.drift import SurfaceDrift
from uuvsim.network.messages import Measurement


def replay_exact(
    ds,
    settings: AekfSettings,
    initial_sigma: float,
    start: np.ndarray | None = None,
    drift: bool = False,
) -> np.ndarray:
    """Re-run every agent's LOC filter as it ran; return the logged estimate, (samples, n, 3).

    Parameters
    ----------
    ds : xarray.Dataset
        A ``trajectory.nc`` log of a run with LOC (it has the ``loc_*`` variables).
    settings : AekfSettings
        The filter the run used (:func:`uuvsim.agent.loc.aekf_settings`).
    initial_sigma : float
        The run's initial position standard deviation, formation units.
    start : ndarray (n, 3), optional
        The briefing every filter started from (formation units); default the logged
        estimate of sample 0, which is that briefing.
    drift : bool
        The run estimated the current from GPS fixes (``current_from_fixes``).

    Raises
    ------
    KeyError
        If the log has no ``loc_step`` (a run without LOC, or an older log).
    """
    from uuvsim.agent.loc import GUESS_COV, FilterInputs, filter_step, restart_variances

    L = float(ds.attrs["length_unit_m"])
    if start is None:
        start = np.column_stack(
            [ds["x_est"].values[0] / L, ds["y_est"].values[0] / L, ds["theta_est"].values[0]]
        )
    steps = ds["loc_step"].values
    m, n = steps.shape
    received, guessed = ds["loc_received"].values, ds["loc_guessed"].values
    u_prior, u_measured = (_movements(ds, which, L) for which in ("prior", "measured"))
    logged = _logged_measurements(ds, L)
    filters = [
        AdaptiveEkf(np.asarray(start, float).ravel(), initial_variances(n, initial_sigma), settings)
        for _ in range(n)
    ]
    drifts = [SurfaceDrift() if drift else None for _ in range(n)]
    for d in drifts:
        if d is not None:
            d.fixed_at(0, range(1, n + 1))
    priors = np.full((m, n, n, 3), np.nan)
    for k in range(m):
        for a in np.flatnonzero(steps[k]):
            inputs = FilterInputs(k, ())
            meas = []
            if k > 0:
                senders = tuple(int(j) + 1 for j in np.flatnonzero(received[k, a]))
                meas = [logged(k - 1, j) for j in senders]
                measured = u_measured[k, a]
                inputs = FilterInputs(
                    k,
                    senders,
                    measured if np.all(np.isfinite(measured)) else None,
                    frozenset(int(j) + 1 for j in np.flatnonzero(guessed[k, a] & 2)),
                    u_prior[k, a],
                    frozenset(int(j) + 1 for j in np.flatnonzero(guessed[k, a] & 1)),
                )
            prior, _ = filter_step(filters[a], drifts[a], meas, inputs, GUESS_COV)
            priors[k, a] = prior.x.reshape(n, 3)
            if steps[k, a] == 2:  # the divergence guard restarted it from its posterior
                filters[a] = AdaptiveEkf(
                    filters[a].x, restart_variances(n, initial_sigma), settings
                )
    main = ds["loc_main"].values
    out = np.full((m, n, 3), np.nan)
    for k in np.flatnonzero(main):
        out[k] = priors[k, main[k] - 1]
    return out


def _movements(ds, which: str, length_m: float) -> np.ndarray:
    """A ``loc_<which>_*`` movement triple in formation units, (samples, n, n, 3)."""
    return np.stack(
        [
            ds[f"loc_{which}_forward"].values / length_m,
            ds[f"loc_{which}_lateral"].values / length_m,
            ds[f"loc_{which}_turn"].values,
        ],
        axis=-1,
    )


def _logged_measurements(ds, length_m: float):
    """``measurement(k, sender)``: the Measurement message a vehicle sent at k, from the log."""
    heading = ds["meas_heading"].values
    depth = ds["meas_depth"].values
    rng = ds["meas_range"].values / length_m
    to = ds["range_to"].values
    gx, gy = ds["meas_gps_x"].values / length_m, ds["meas_gps_y"].values / length_m
    rng_all = ds["meas_range_all"].values / length_m if "meas_range_all" in ds else None

    def measurement(k: int, sender: int) -> Measurement:
        i = sender - 1
        gps = (gx[k, i], gy[k, i]) if np.isfinite(gx[k, i]) else None
        ranges = None
        if rng_all is not None:
            heard = np.flatnonzero(np.isfinite(rng_all[k, i]))
            ranges = tuple((int(j) + 1, rng_all[k, i, j]) for j in heard)
        return Measurement(
            sender,
            k,
            int(to[k, i]),
            rng[k, i],
            heading[k, i],
            depth[k, i],
            (0.0, 0.0, 0.0),
            gps,
            None,
            ranges,
        )

    return measurement


def replay(
    ds,
    settings: AekfSettings,
    initial_sigma: float = 0.03,
    start: np.ndarray | None = None,
    drift: SurfaceDrift | None = None,
) -> np.ndarray:
    """Run a filter over a run's log; return its prior estimates, shape (samples, n, 3).

    Parameters
    ----------
    ds : xarray.Dataset
        A ``trajectory.nc`` log.
    settings : AekfSettings
        The filter to run (``adaptive`` chooses A-EKF or EKF).
    initial_sigma : float
        Standard deviation of the initial position, formation units.
    start : ndarray (n, 3), optional
        Initial estimate (formation units); default the true initial poses.
    drift : SurfaceDrift, optional
        Estimate the current from the GPS fixes, as LOC with ``current_from_fixes`` does. It is
        changed in place: pass a new one for each replay.
    """
    L = float(ds.attrs["length_unit_m"])
    x = ds["x"].values / L
    y = ds["y"].values / L
    th = ds["theta"].values
    m, n = x.shape
    q0 = np.column_stack([x[0], y[0], th[0]]) if start is None else np.asarray(start)
    ekf = AdaptiveEkf(q0.ravel(), initial_variances(n, initial_sigma), settings)
    ts = float(ds.attrs["sample_time_s"])
    # the applied movement per sample, formation units: the filter's control input
    u = np.nan_to_num(
        np.stack([ds["v"].values * ts / L, ds["s"].values * ts / L, ds["w"].values * ts], axis=-1)
    )
    moved = _dead_reckoning(ds, L, u.shape)
    from uuvsim.agent.loc import measurements_of

    logged = _logged_measurements(ds, L)
    out = np.full((m, n, 3), np.nan)
    if drift is not None:
        drift.fixed_at(0, range(1, n + 1))

    def along(f):
        if drift is not None:
            f.translate(drift.per_sample)

    for k in range(m):
        if k == 0:
            out[k] = ekf.x.reshape(n, 3)
        else:
            ahead = copy.deepcopy(ekf)  # the prior for k that LOC broadcasts
            ahead.predict(u[k - 1].ravel())
            along(ahead)
            out[k] = ahead.x.reshape(n, 3)
            # the movement of k-1 -> k as measured, else as commanded
            step = np.where(np.isfinite(moved[k]), moved[k], u[k - 1])
            ekf.predict(step.ravel())
            along(ekf)
        meas = [logged(k, j) for j in range(1, n + 1)]  # all of them, as if none was lost
        if drift is not None:
            drift.observe(
                k,
                {
                    m.sender: (ekf.x[3 * m.sender - 3 : 3 * m.sender - 1], m.gps)
                    for m in meas
                    if m.gps
                },
            )
        ekf.update(measurements_of(meas))
    return out


def _dead_reckoning(ds, length_m: float, shape) -> np.ndarray:
    """The logged dead-reckoned movements (formation units), NaN where none (older logs too)."""
    if "dr_forward" not in ds:
        return np.full(shape, np.nan)
    return np.stack(
        [
            ds["dr_forward"].values / length_m,
            ds["dr_lateral"].values / length_m,
            ds["dr_turn"].values,
        ],
        axis=-1,
    )


def rmse_relative(ds, estimate: np.ndarray) -> float:
    """RMSE of the estimated leader-follower offsets (formation units), from the log's leaders."""
    L = float(ds.attrs["length_unit_m"])
    q = np.stack([ds["x"].values / L, ds["y"].values / L], axis=-1)
    lead = ds["leader"].values
    sq = []
    for k in range(q.shape[0]):
        for i in range(q.shape[1]):
            j = lead[k, i] - 1
            if j >= 0:
                true = q[k, j] - q[k, i]
                est = estimate[k, j, :2] - estimate[k, i, :2]
                sq.append(float(np.sum((true - est) ** 2)))
    return float(np.sqrt(np.mean(sq)))
