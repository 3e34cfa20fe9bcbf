"""The adaptive extended Kalman filter of the LOC function (paper Sect. 4.1, eqs. 5-17).

The filter runs on the main leader and estimates the stacked poses of the whole fleet from the
movements each vehicle was commanded (prediction, eqs. 2, 5 and 10), the horizontal ranges between
leader-follower pairs, the headings and, at the surface, GPS fixes (update, eqs. 6-11). With
``adaptive=True`` it rescales the process noise by a scalar gain and re-estimates each measurement
variance from the innovations, smoothed over the last ``l_eta`` and ``l_v`` values (eqs. 12-17);
with ``adaptive=False`` the same code is a plain EKF with fixed Q and R.

Ranges and headings leave the fleet's absolute translation and common rotation unobservable, so
without GPS fixes only the relative displacements are meaningful (reference notes Sect. 6).

Examples
--------
>>> import numpy as np
>>> from uuvsim.estimation import AdaptiveEkf, AekfSettings, Measurements
>>> q0 = np.array([0.0, 0.0, 0.0, -1.0, -1.0, 0.0])
>>> ekf = AdaptiveEkf(q0, np.full(6, 0.1), AekfSettings())
>>> _ = ekf.predict(np.array([0.5, 0.0, 0.0, 0.5, 0.0, 0.0]))
>>> step = ekf.update(Measurements(range_pairs=[(0, 1)], ranges=[1.41], heading_ids=[0, 1],
...                                headings=[0.0, 0.0]))
>>> step.x.shape, step.P.shape
((6,), (6, 6))
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from uuvsim.errors import UserError
from uuvsim.estimation.models import (
    GPS_X,
    GPS_Y,
    HEADING,
    RANGE,
    Measurements,
    measurement_model,
    motion_jacobians,
    predict_poses,
    relative_offset_matrix,
    wrap_angle,
)

# Below this projected nominal process variance c_i Q c_i^T, a measurement says nothing about the
# process-noise gain (eq. 14 would divide by ~0), so it is left out of the gain estimate.
_MIN_PROJECTED_Q = 1e-15


@dataclass(frozen=True)
class MeasurementSigmas:
    """Nominal (initial, for the fixed EKF: constant) standard deviations of each sensor.

    Parameters
    ----------
    range : float
        Horizontal range to another vehicle, formation length units.
    heading : float
        Heading [rad].
    gps : float
        Each axis of a GPS fix, formation length units.
    """

    range: float = 0.05
    heading: float = 0.02
    gps: float = 0.1

    def variance(self, kind: str) -> float:
        """Return the nominal variance of a measurement kind (``"range"``, ``"heading"``, ...)."""
        sigma = {RANGE: self.range, HEADING: self.heading, GPS_X: self.gps, GPS_Y: self.gps}[kind]
        return sigma * sigma


@dataclass(frozen=True)
class AekfSettings:
    """Settings of the (adaptive) EKF.

    Parameters
    ----------
    q_nominal : tuple of float
        Nominal covariance of one vehicle's movement noise per sample, in its body frame: either
        the variances of ``(surge, sway, yaw)`` (3 numbers, formation units) or a 3x3 matrix given
        row by row (9 numbers). Mapped to the state by ``L``: ``Q_k = L_k M L_k^T``.
    sigma_eta0 : float
        Initial process-noise gain sigma_eta (eq. 12); fixed when ``adaptive`` is False.
    sigma_v0 : MeasurementSigmas
        Initial measurement standard deviations (eq. 13); fixed when ``adaptive`` is False.
    l_eta : int
        Number of past samples, besides the current one, in the running mean of eq. (16).
    l_v : int
        Number of past values per measurement, besides the current one, in eq. (17).
    eta_floor : float
        Lower bound of sigma_eta^2 as a fraction of ``sigma_eta0**2``.
    v_floor : float
        Lower bound of each sigma_v,i^2 as a fraction of its nominal variance.
    adaptive : bool
        True for the A-EKF; False for the plain EKF with fixed Q and R.
    common_drift : float
        Variance per sample of a drift shared by the whole fleet, in world x and in world y
        (formation units squared): what an ocean current the movements do not include does to
        every vehicle alike. It correlates the vehicles' positions, so a GPS fix of one vehicle
        moves the others' estimates too. Part of the nominal Q_k, so the gain adapts it. 0: off.
    adaptation_gate : float or None
        Innovations whose square exceeds this many predicted innovation variances are left out
        of the adaptation (not of the update): such an innovation says the state is off (a
        vehicle that went silent, a fault), not what the noise is, and feeding it to (15) makes
        the filter distrust the very measurement that would correct it. None: no gate.
    """

    q_nominal: tuple[float, ...] = (1e-4, 1e-4, 1e-4)
    sigma_eta0: float = 1.0
    sigma_v0: MeasurementSigmas = field(default_factory=MeasurementSigmas)
    l_eta: int = 10
    l_v: int = 10
    eta_floor: float = 0.1
    v_floor: float = 0.1
    adaptive: bool = True
    adaptation_gate: float | None = 16.0
    common_drift: float = 0.0

    def __post_init__(self):
        q = np.asarray(self.q_nominal, dtype=float)
        if q.size not in (3, 9):
            raise UserError(f"AekfSettings.q_nominal: expected 3 or 9 numbers, got {q.size}")
        for name in ("l_eta", "l_v"):
            if getattr(self, name) < 0:
                raise UserError(f"AekfSettings.{name}: expected an integer >= 0")
        if not self.common_drift >= 0.0:
            raise UserError("AekfSettings.common_drift: expected a number >= 0")
        for name in ("sigma_eta0", "eta_floor", "v_floor"):
            if not getattr(self, name) > 0.0:
                raise UserError(f"AekfSettings.{name}: expected a positive number")

    def movement_cov(self) -> np.ndarray:
        """Return the nominal 3x3 body-frame movement-noise covariance M."""
        q = np.asarray(self.q_nominal, dtype=float)
        return np.diag(q) if q.size == 3 else q.reshape(3, 3)


@dataclass(frozen=True)
class AekfStep:
    """What one update reports.

    Attributes
    ----------
    x_prior, P_prior : numpy.ndarray
        Predicted state q_{k+1|k} and its covariance P_{k+1|k} (with the adapted Q_d,k).
    x, P : numpy.ndarray
        Updated state q_{k+1|k+1} and covariance P_{k+1|k+1}.
    innovations : numpy.ndarray
        gamma = z - G(q_{k+1|k}), heading rows wrapped to [-pi, pi); only measurements present.
    innovation_cov : numpy.ndarray
        S = C P_{k+1|k} C^T + R.
    measurement_keys : list of tuple
        Identity of each innovation row, e.g. ``("range", 0, 1)`` or ``("heading", 2)``.
    measurement_var : numpy.ndarray
        The diagonal of R used, one per innovation row.
    sigma_eta2 : float
        The process-noise gain sigma_eta^2 used in Q_d,k.
    nis : float
        Normalised innovation squared, gamma^T S^-1 gamma (chi-square with len(gamma) dof).
    """

    x_prior: np.ndarray
    P_prior: np.ndarray
    x: np.ndarray
    P: np.ndarray
    innovations: np.ndarray
    innovation_cov: np.ndarray
    measurement_keys: list
    measurement_var: np.ndarray
    sigma_eta2: float
    nis: float


class AdaptiveEkf:
    """Adaptive EKF for the poses of a fleet (paper eqs. 5-17); a plain EKF when not adaptive.

    Call :meth:`predict` with the movements of a sample, then :meth:`update` with the
    measurements taken at the end of it (or :meth:`step` for both).

    Parameters
    ----------
    q0 : array_like, shape (3n,)
        Initial estimate of the stacked poses ``[x1, y1, th1, ..., xn, yn, thn]``.
    P0 : array_like, shape (3n, 3n), (3n,) or (3,)
        Initial covariance: a full matrix, its diagonal, or one vehicle's pose variances
        repeated for every vehicle.
    settings : AekfSettings, optional
        Filter settings; the defaults if omitted.

    Notes
    -----
    One cycle, with ``f`` eq. (2), ``A`` and ``L`` its Jacobians in the state and the movements
    at ``(q_{k|k}, u_k)`` (:func:`~uuvsim.estimation.models.motion_jacobians`), and ``M`` the
    block-diagonal nominal movement covariance:

    - predict: ``q_{k+1|k} = f(q_{k|k}, u_k)``; ``Q_k = L M L^T``;
      ``P_{k+1|k} = A P_{k|k} A^T + sigma_eta^2 Q_k`` (eqs. 5, 10, 12);
    - innovations ``gamma = z - G(q_{k+1|k})``, headings wrapped (eqs. 6, 7, 11);
    - adaptive only, before the gain: eq. (14) per measurement with the previous smoothed
      sigma_v,i^2, eq. (16) over the last ``l_eta + 1`` samples, eq. (15) with that new gain,
      eq. (17) over the last ``l_v + 1`` values of each measurement; both floored. The
      innovations depend only on the predicted mean, so P_{k+1|k} and R_{k+1} can use them;
    - ``K = P C^T (C P C^T + R)^-1``, ``q_{k+1|k+1} = q_{k+1|k} + K gamma``, and P in Joseph
      form (eqs. 7-9).

    Examples
    --------
    >>> import numpy as np
    >>> ekf = AdaptiveEkf(np.zeros(3), [0.1, 0.1, 0.01], AekfSettings(adaptive=False))
    >>> x_pred, P_pred = ekf.predict([1.0, 0.0, 0.0])
    >>> step = ekf.update(Measurements(gps_ids=[0], gps=[[1.05, 0.0]], heading_ids=[0],
    ...                                headings=[0.0]))
    >>> bool(step.P[0, 0] < P_pred[0, 0])
    True
    """

    def __init__(self, q0, P0, settings: AekfSettings | None = None):
        self.settings = settings or AekfSettings()
        self._x = np.array(q0, dtype=float).ravel()
        if self._x.size % 3:
            raise UserError(f"AdaptiveEkf q0: expected 3 numbers per vehicle, got {self._x.size}")
        self.n_vehicles = self._x.size // 3
        self._P = self._initial_cov(P0)
        self._movement_cov = np.kron(np.eye(self.n_vehicles), self.settings.movement_cov())
        # the same (x, y) displacement for every vehicle: ones in every vehicle pair's xy block
        common = np.kron(np.ones((self.n_vehicles, self.n_vehicles)), np.diag([1.0, 1.0, 0.0]))
        self._drift_cov = self.settings.common_drift * common
        # Prior pieces kept from predict() so update() can rebuild P_{k+1|k} with the gain
        # adapted from this sample's innovations: A P A^T and the nominal Q_k.
        self._propagated_cov = self._P.copy()
        self._q_nominal = np.zeros_like(self._P)
        s = self.settings
        self._eta_window = deque([s.sigma_eta0**2] * (s.l_eta + 1), maxlen=s.l_eta + 1)
        self._sigma_eta2 = s.sigma_eta0**2
        self._v_windows: dict[tuple, deque] = {}

    def _initial_cov(self, P0) -> np.ndarray:
        cov = np.asarray(P0, dtype=float)
        dim = self._x.size
        if cov.shape == (3,):
            cov = np.tile(cov, self.n_vehicles)
        if cov.shape == (dim,):
            cov = np.diag(cov)
        if cov.shape != (dim, dim):
            raise UserError(f"AdaptiveEkf P0: expected shape ({dim}, {dim}), ({dim},) or (3,)")
        return 0.5 * (cov + cov.T)

    @property
    def x(self) -> np.ndarray:
        """Current estimate (posterior after update, prior after predict), shape (3n,)."""
        return self._x.copy()

    @property
    def P(self) -> np.ndarray:
        """Covariance of :attr:`x`, shape (3n, 3n)."""
        return self._P.copy()

    @property
    def sigma_eta2(self) -> float:
        """Current process-noise gain sigma_eta^2 (eq. 16)."""
        return self._sigma_eta2

    def measurement_variance(self, key: tuple) -> float:
        """Return the smoothed variance of one measurement (eq. 17), or its nominal value.

        Parameters
        ----------
        key : tuple
            A measurement identity as in :meth:`Measurements.keys`, e.g. ``("range", 0, 1)``.

        Returns
        -------
        float
            sigma_v,i^2.
        """
        nominal = self.settings.sigma_v0.variance(key[0])
        window = self._v_windows.get(key)
        if window is None or not self.settings.adaptive:
            return nominal
        return max(sum(window) / len(window), self.settings.v_floor * nominal)

    def predict(self, u) -> tuple[np.ndarray, np.ndarray]:
        """Propagate the estimate over one sample with the movements ``u`` (eqs. 2, 5, 10).

        Parameters
        ----------
        u : array_like, shape (3n,) or (n, 3)
            Each vehicle's movement in the sample, ``(v, s, w)``.

        Returns
        -------
        x_prior : numpy.ndarray
            q_{k+1|k}.
        P_prior : numpy.ndarray
            P_{k+1|k} with the current gain; :meth:`update` may re-adapt the gain first.
        """
        u = np.asarray(u, dtype=float).ravel()
        if u.size != self._x.size:
            raise UserError(f"AdaptiveEkf.predict u: expected {self._x.size} numbers, got {u.size}")
        state_jac, control_jac = motion_jacobians(self._x, u)
        self._x = predict_poses(self._x, u)
        self._propagated_cov = state_jac @ self._P @ state_jac.T
        self._q_nominal = control_jac @ self._movement_cov @ control_jac.T + self._drift_cov
        self._P = self._prior_cov()
        return self.x, self.P

    def translate(self, offset) -> None:
        """Move every estimated position by the same known displacement (a current's drift).

        Parameters
        ----------
        offset : array_like, shape (2,)
            ``(dx, dy)`` in formation units; known exactly, it changes no covariance.
        """
        dx, dy = np.asarray(offset, dtype=float)
        self._x[0::3] += dx
        self._x[1::3] += dy

    def add_process_noise(self, vehicle: int, cov: np.ndarray) -> None:
        """Add ``cov`` (3x3, world frame) to the covariance of ``vehicle``'s pose (0-based).

        For a prediction made with a guessed movement (its applied control was not received), the
        uncertainty of the guess belongs to that vehicle only, not to the fleet's common gain.
        """
        s = slice(3 * vehicle, 3 * vehicle + 3)
        cov = np.asarray(cov, dtype=float)
        # part of the propagated covariance, so that re-adapting the gain in update() keeps it
        self._propagated_cov[s, s] += cov
        self._P[s, s] += cov

    def _prior_cov(self) -> np.ndarray:
        cov = self._propagated_cov + self._sigma_eta2 * self._q_nominal
        return 0.5 * (cov + cov.T)

    def update(self, meas: Measurements) -> AekfStep:
        """Correct the predicted estimate with the measurements present (eqs. 7-9, 11-17).

        Parameters
        ----------
        meas : Measurements
            Any subset of ranges, headings and GPS fixes; NaN values count as dropouts.

        Returns
        -------
        AekfStep
            Prior, posterior, innovations and the noise parameters used.
        """
        x_prior = self._x
        z_all = meas.vector()
        present = np.isfinite(z_all)
        self._check_indices(meas)
        z_pred, jac, angle_rows = measurement_model(x_prior, meas)
        keys = [k for k, ok in zip(meas.keys(), present, strict=True) if ok]
        z, z_pred, jac = z_all[present], z_pred[present], jac[present]
        innov = z - z_pred
        angle_rows = angle_rows[present]
        innov[angle_rows] = wrap_angle(innov[angle_rows])

        if self.settings.adaptive and len(keys):
            meas_var = self._adapt(innov, jac, keys)
        else:
            meas_var = np.array([self.measurement_variance(k) for k in keys])
        P_prior = self._prior_cov()

        if len(keys):
            PCt = P_prior @ jac.T
            S = jac @ PCt + np.diag(meas_var)
            S = 0.5 * (S + S.T)
            gain = np.linalg.solve(S, PCt.T).T
            self._x = x_prior + gain @ innov
            # Joseph form: stays symmetric positive definite even with a rounded gain.
            I_KC = np.eye(self._x.size) - gain @ jac
            P = I_KC @ P_prior @ I_KC.T + (gain * meas_var) @ gain.T
            self._P = 0.5 * (P + P.T)
            nis = float(innov @ np.linalg.solve(S, innov))
        else:
            S = np.zeros((0, 0))
            self._x = x_prior.copy()
            self._P = P_prior
            nis = 0.0
        # The next update without a predict() in between starts from this posterior.
        self._propagated_cov = self._P.copy()
        self._q_nominal = np.zeros_like(self._P)
        return AekfStep(
            x_prior=x_prior.copy(),
            P_prior=P_prior,
            x=self.x,
            P=self.P,
            innovations=innov,
            innovation_cov=S,
            measurement_keys=keys,
            measurement_var=meas_var,
            sigma_eta2=self._sigma_eta2,
            nis=nis,
        )

    def step(self, u, meas: Measurements) -> AekfStep:
        """Run :meth:`predict` with ``u`` then :meth:`update` with ``meas``.

        Parameters
        ----------
        u : array_like, shape (3n,) or (n, 3)
            Movements of the sample.
        meas : Measurements
            Measurements at its end.

        Returns
        -------
        AekfStep
            As :meth:`update`.
        """
        self.predict(u)
        return self.update(meas)

    def _check_indices(self, meas: Measurements) -> None:
        ids = np.concatenate([meas.range_pairs.ravel(), meas.heading_ids, meas.gps_ids])
        if ids.size and (ids.min() < 0 or ids.max() >= self.n_vehicles):
            raise UserError(
                f"Measurements: vehicle index out of range 0..{self.n_vehicles - 1}: "
                f"{ids.min()}..{ids.max()}"
            )

    def _adapt(self, innov: np.ndarray, jac: np.ndarray, keys: list) -> np.ndarray:
        """Adapt sigma_eta^2 and sigma_v,i^2 from this sample's innovations (eqs. 14-17)."""
        s = self.settings
        propagated = np.einsum("ij,jk,ik->i", jac, self._propagated_cov, jac)  # c A P A^T c^T
        projected_q = np.einsum("ij,jk,ik->i", jac, self._q_nominal, jac)  # c Q_k c^T
        innov2 = innov * innov
        v_prev = np.array([self.measurement_variance(k) for k in keys])
        predicted = propagated + self._sigma_eta2 * projected_q + v_prev
        usable = np.ones(len(keys), bool)
        if s.adaptation_gate is not None:
            usable = innov2 <= s.adaptation_gate * predicted

        # Eq. (14) per measurement, then (16): the mean over measurements and the last l_eta
        # samples. The window holds per-sample means, which is (16) when p does not change.
        informative = (projected_q > _MIN_PROJECTED_Q) & usable
        if informative.any():
            eta_i = np.maximum(innov2 - v_prev - propagated, 0.0)[informative]
            self._eta_window.append(float(np.mean(eta_i / projected_q[informative])))
        self._sigma_eta2 = max(
            sum(self._eta_window) / len(self._eta_window), s.eta_floor * s.sigma_eta0**2
        )

        # Eq. (15) with the gain just smoothed, then (17) per measurement identity, so an
        # estimate survives dropouts and reordering of the pair list.
        v_new = np.maximum(innov2 - propagated - self._sigma_eta2 * projected_q, 0.0)
        for key, value, ok in zip(keys, v_new.tolist(), usable, strict=True):
            if not ok:
                continue
            window = self._v_windows.get(key)
            if window is None:
                nominal = s.sigma_v0.variance(key[0])
                window = deque([nominal] * (s.l_v + 1), maxlen=s.l_v + 1)
                self._v_windows[key] = window
            window.append(value)
        return np.array([self.measurement_variance(k) for k in keys])


INITIAL_HEADING_SIGMA = np.radians(5.0)  # rad, the AHRS-aligned heading at the start


def initial_variances(
    n_vehicles: int, position_sigma: float, heading_sigma: float = INITIAL_HEADING_SIGMA
) -> np.ndarray:
    """Diagonal of the initial covariance: ``position_sigma`` in x and y, then the heading's."""
    return np.tile([position_sigma**2, position_sigma**2, heading_sigma**2], n_vehicles)


def state_error(x_est, x_true) -> np.ndarray:
    """Return ``x_est - x_true`` with every heading entry wrapped to [-pi, pi).

    Parameters
    ----------
    x_est, x_true : array_like, shape (3n,)
        Estimated and true stacked poses.

    Returns
    -------
    numpy.ndarray
        The estimation error, shape (3n,).
    """
    err = np.asarray(x_est, dtype=float) - np.asarray(x_true, dtype=float)
    err[2::3] = wrap_angle(err[2::3])
    return err


def nees(error, cov) -> float:
    """Normalised estimation error squared, ``e^T P^-1 e``.

    For a consistent filter its mean over runs equals the dimension of ``error``.

    Parameters
    ----------
    error : array_like, shape (d,)
        Estimation error (see :func:`state_error`).
    cov : array_like, shape (d, d)
        The covariance the filter reports for it.

    Returns
    -------
    float
        The NEES.

    Examples
    --------
    >>> nees([1.0, 0.0], [[4.0, 0.0], [0.0, 1.0]])
    0.25
    """
    e = np.asarray(error, dtype=float)
    return float(e @ np.linalg.solve(np.asarray(cov, dtype=float), e))


def relative_nees(x_est, x_true, cov, pairs) -> float:
    """NEES of the world-frame offsets ``q^j - q^i`` of the given pairs.

    These offsets are observable from ranges and headings alone (with enough motion), unlike
    the absolute poses, so this is the consistency measure to use without GPS fixes.

    Parameters
    ----------
    x_est, x_true : array_like, shape (3n,)
        Estimated and true stacked poses.
    cov : array_like, shape (3n, 3n)
        The filter's covariance of ``x_est``.
    pairs : sequence of (int, int)
        0-based ``(j, i)`` pairs, e.g. leader-follower pairs.

    Returns
    -------
    float
        The NEES, of dimension ``3 len(pairs)`` (headings differences wrapped).
    """
    err = state_error(x_est, x_true)
    mat = relative_offset_matrix(err.size // 3, pairs)
    return nees(mat @ err, mat @ np.asarray(cov, dtype=float) @ mat.T)
