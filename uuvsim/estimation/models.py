"""Fleet motion model and measurement functions used by LOC (paper eqs. 2, 6 and 11).

The state is the stacked horizontal poses of ``n`` vehicles, ``q = [x1, y1, th1, ..., xn, yn,
thn]``, in formation units (a length unit and a sample time chosen by the scenario); nothing here
depends on the units. Controls are the movements in one sample, ``u^i = (v, s, w)`` (surge, sway,
yaw), as in the paper.

Vehicle indices are 0-based throughout. The paper's formation geometry vector ``G_f`` is 1-based
with 0 for the virtual vehicle; :func:`range_pairs_from_geometry` converts it.

Examples
--------
>>> import numpy as np
>>> q = np.array([0.0, 0.0, 0.0, 3.0, 4.0, np.pi / 2])
>>> meas = Measurements(range_pairs=[(0, 1)], ranges=[5.0], heading_ids=[0, 1],
...                     headings=[0.0, np.pi / 2])
>>> z_pred, jac, _ = measurement_model(q, meas)
>>> float(z_pred[0])
5.0
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from uuvsim.errors import UserError
from uuvsim.kinematics import displacement, rotation, wrap_angle  # noqa: F401  (re-exported)

#: Kinds of scalar measurement, used to key the adaptive noise estimates.
RANGE, HEADING, GPS_X, GPS_Y = "range", "heading", "gps_x", "gps_y"


def predict_poses(q: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Advance every pose by one sample, eq. (2): ``q+ = q + T^-1(theta) u``.

    Parameters
    ----------
    q : numpy.ndarray
        Stacked poses, shape (3n,).
    u : numpy.ndarray
        Stacked movements per sample ``(v, s, w)``, shape (3n,) or (n, 3).

    Returns
    -------
    numpy.ndarray
        The next stacked poses, shape (3n,).
    """
    poses = np.reshape(q, (-1, 3))
    moves = np.reshape(u, (-1, 3))
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    nxt = poses.copy()
    nxt[:, 0] += c * moves[:, 0] - s * moves[:, 1]
    nxt[:, 1] += s * moves[:, 0] + c * moves[:, 1]
    nxt[:, 2] += moves[:, 2]
    return nxt.ravel()


def motion_jacobians(q: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians of eq. (2) with respect to the state (A_d) and to the movements (L).

    Parameters
    ----------
    q : numpy.ndarray
        Stacked poses at which to linearise, shape (3n,).
    u : numpy.ndarray
        Stacked movements of this sample, shape (3n,) or (n, 3).

    Returns
    -------
    state_jac : numpy.ndarray
        A_d, block diagonal, shape (3n, 3n); block i is
        ``[[1, 0, -v sin - s cos], [0, 1, v cos - s sin], [0, 0, 1]]``.
    control_jac : numpy.ndarray
        L, block diagonal, shape (3n, 3n); block i is ``T^-1(theta_i)``. It maps body-frame
        movement noise to state noise, ``Q = L M L^T``.

    Notes
    -----
    The paper prints A_d with ``u_{k-1}`` and a factor T; here the movements are already per
    sample and the Jacobian is taken at this sample's ``u_k``, which is exact for eq. (2). The
    printed L has ``sin`` for ``cos`` in its (2, 2) entry and a third column with ``T_s^2 / 2``
    terms from a yaw that acts within the sample; eq. (2) applies the yaw after the
    translation, so its exact Jacobian has ``(0, 0, 1)`` there.
    """
    poses = np.reshape(q, (-1, 3))
    moves = np.reshape(u, (-1, 3))
    n = poses.shape[0]
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    idx = 3 * np.arange(n)
    state_jac = np.eye(3 * n)
    state_jac[idx, idx + 2] = -s * moves[:, 0] - c * moves[:, 1]
    state_jac[idx + 1, idx + 2] = c * moves[:, 0] - s * moves[:, 1]
    control_jac = np.zeros((3 * n, 3 * n))
    control_jac[idx, idx] = c
    control_jac[idx, idx + 1] = -s
    control_jac[idx + 1, idx] = s
    control_jac[idx + 1, idx + 1] = c
    control_jac[idx + 2, idx + 2] = 1.0
    return state_jac, control_jac


def range_pairs_from_geometry(geometry: Sequence[int]) -> list[tuple[int, int]]:
    """Convert the paper's formation geometry vector G_f to 0-based (leader, follower) pairs.

    Parameters
    ----------
    geometry : sequence of int
        ``G_f = [l_1, ..., l_n]``, 1-based; ``l_i`` is the leader of vehicle ``i`` and 0 is the
        virtual vehicle (no range is measured to it).

    Returns
    -------
    list of tuple of int
        One ``(leader, follower)`` pair per vehicle with a real leader.

    Examples
    --------
    >>> range_pairs_from_geometry([0, 1, 1, 2, 3])
    [(0, 1), (0, 2), (1, 3), (2, 4)]
    """
    n = len(geometry)
    pairs = []
    for follower, leader in enumerate(geometry):
        if leader == 0:
            continue
        if not 1 <= leader <= n or leader == follower + 1:
            raise UserError(
                f"formation geometry G_f: entry {follower + 1} is {leader}; expected 0 or "
                f"another vehicle's 1-based index in 1..{n}"
            )
        pairs.append((leader - 1, follower))
    return pairs


def _as_array(values, shape_tail: tuple[int, ...], dtype) -> np.ndarray:
    return np.asarray(values, dtype=dtype).reshape((-1, *shape_tail))


@dataclass(frozen=True)
class Measurements:
    """The measurements available at one sample; any subset may be present.

    A value of NaN marks a dropout, as does leaving the measurement out.

    Parameters
    ----------
    range_pairs : array_like of int, shape (m, 2)
        0-based vehicle pairs ``(i, j)`` whose horizontal range was measured.
    ranges : array_like of float, shape (m,)
        The horizontal ranges, in formation length units.
    heading_ids : array_like of int, shape (h,)
        Vehicles whose heading was measured.
    headings : array_like of float, shape (h,)
        Their headings [rad].
    gps_ids : array_like of int, shape (g,)
        Vehicles with a GPS fix (they are at the surface).
    gps : array_like of float, shape (g, 2)
        Their ``(x, y)`` positions, in formation length units.
    """

    range_pairs: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=int))
    ranges: np.ndarray = field(default_factory=lambda: np.zeros(0))
    heading_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    headings: np.ndarray = field(default_factory=lambda: np.zeros(0))
    gps_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    gps: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    def __post_init__(self):
        # Normalise to arrays once, so the filter's hot path does no type juggling.
        object.__setattr__(self, "range_pairs", _as_array(self.range_pairs, (2,), int))
        object.__setattr__(self, "ranges", _as_array(self.ranges, (), float))
        object.__setattr__(self, "heading_ids", _as_array(self.heading_ids, (), int))
        object.__setattr__(self, "headings", _as_array(self.headings, (), float))
        object.__setattr__(self, "gps_ids", _as_array(self.gps_ids, (), int))
        object.__setattr__(self, "gps", _as_array(self.gps, (2,), float))
        for ids, values, what in (
            (self.range_pairs, self.ranges, "ranges"),
            (self.heading_ids, self.headings, "headings"),
            (self.gps_ids, self.gps, "gps"),
        ):
            if len(ids) != len(values):
                raise UserError(
                    f"Measurements.{what}: {len(values)} values for {len(ids)} vehicles or pairs"
                )

    def vector(self) -> np.ndarray:
        """Return all measurement values stacked as ``[ranges, headings, gps x/y interleaved]``."""
        return np.concatenate([self.ranges, self.headings, self.gps.ravel()])

    def keys(self) -> list[tuple]:
        """Return one identity per scalar measurement, in the order of :meth:`vector`.

        Ranges are keyed by the unordered pair, so ``(i, j)`` and ``(j, i)`` share an estimate.
        """
        keys: list[tuple] = [(RANGE, min(i, j), max(i, j)) for i, j in self.range_pairs.tolist()]
        keys += [(HEADING, i) for i in self.heading_ids.tolist()]
        for i in self.gps_ids.tolist():
            keys += [(GPS_X, i), (GPS_Y, i)]
        return keys


def measurement_model(
    q: np.ndarray, meas: Measurements
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Predicted measurements G(q), eq. (6), and their Jacobian C, eq. (11).

    Parameters
    ----------
    q : numpy.ndarray
        Stacked poses, shape (3n,).
    meas : Measurements
        Which measurements to predict (their values are not used).

    Returns
    -------
    z_pred : numpy.ndarray
        Predicted measurements, in the order of :meth:`Measurements.vector`.
    jac : numpy.ndarray
        C, shape (len(z_pred), 3n).
    angle_rows : numpy.ndarray of bool
        True for heading rows, whose innovations must be wrapped.
    """
    n_r, n_h, n_g = len(meas.ranges), len(meas.headings), len(meas.gps_ids)
    m = n_r + n_h + 2 * n_g
    z_pred = np.empty(m)
    jac = np.zeros((m, q.size))

    if n_r:
        a, b = meas.range_pairs[:, 0], meas.range_pairs[:, 1]
        dx = q[3 * a] - q[3 * b]
        dy = q[3 * a + 1] - q[3 * b + 1]
        rng = np.hypot(dx, dy)
        z_pred[:n_r] = rng
        # A zero range has no direction; the guard only avoids a division by zero.
        safe = np.where(rng > 0.0, rng, 1.0)
        rows = np.arange(n_r)
        jac[rows, 3 * a] = dx / safe
        jac[rows, 3 * a + 1] = dy / safe
        jac[rows, 3 * b] = -dx / safe
        jac[rows, 3 * b + 1] = -dy / safe
    if n_h:
        rows = n_r + np.arange(n_h)
        z_pred[rows] = q[3 * meas.heading_ids + 2]
        jac[rows, 3 * meas.heading_ids + 2] = 1.0
    if n_g:
        rows = n_r + n_h + 2 * np.arange(n_g)
        z_pred[rows] = q[3 * meas.gps_ids]
        z_pred[rows + 1] = q[3 * meas.gps_ids + 1]
        jac[rows, 3 * meas.gps_ids] = 1.0
        jac[rows + 1, 3 * meas.gps_ids + 1] = 1.0

    angle_rows = np.zeros(m, dtype=bool)
    angle_rows[n_r : n_r + n_h] = True
    return z_pred, jac, angle_rows


def displacements(q: np.ndarray, pairs: Sequence[tuple[int, int]]) -> np.ndarray:
    """Leader poses seen from their followers, ``d^{ji} = T(theta^i)(q^j - q^i)`` (eq. 3).

    Parameters
    ----------
    q : numpy.ndarray
        Stacked poses, shape (3n,).
    pairs : sequence of (int, int)
        0-based ``(leader j, follower i)`` pairs.

    Returns
    -------
    numpy.ndarray
        Shape (len(pairs), 3): ``(x^{ji}, y^{ji}, theta^{ji})`` with the angle wrapped.
    """
    poses = np.reshape(q, (-1, 3))
    pairs_arr = np.asarray(pairs, dtype=int).reshape(-1, 2)
    return displacement(poses[pairs_arr[:, 0]], poses[pairs_arr[:, 1]])


def relative_offsets(q: np.ndarray, pairs: Sequence[tuple[int, int]]) -> np.ndarray:
    """World-frame offsets ``q^j - q^i`` of each pair, a linear function of the state.

    Parameters
    ----------
    q : numpy.ndarray
        Stacked poses, shape (3n,).
    pairs : sequence of (int, int)
        0-based ``(j, i)`` pairs.

    Returns
    -------
    numpy.ndarray
        Shape (len(pairs), 3), heading difference wrapped.
    """
    poses = np.reshape(q, (-1, 3))
    pairs_arr = np.asarray(pairs, dtype=int).reshape(-1, 2)
    diff = poses[pairs_arr[:, 0]] - poses[pairs_arr[:, 1]]
    diff[:, 2] = wrap_angle(diff[:, 2])
    return diff


def relative_offset_matrix(n_vehicles: int, pairs: Sequence[tuple[int, int]]) -> np.ndarray:
    """Matrix D with ``D q`` the stacked world-frame offsets of :func:`relative_offsets`.

    Parameters
    ----------
    n_vehicles : int
        Number of vehicles in the state.
    pairs : sequence of (int, int)
        0-based ``(j, i)`` pairs.

    Returns
    -------
    numpy.ndarray
        Shape (3 len(pairs), 3 n_vehicles); the covariance of the offsets is ``D P D^T``.
    """
    pairs_arr = np.asarray(pairs, dtype=int).reshape(-1, 2)
    mat = np.zeros((3 * len(pairs_arr), 3 * n_vehicles))
    for row, (j, i) in enumerate(pairs_arr.tolist()):
        mat[3 * row : 3 * row + 3, 3 * j : 3 * j + 3] = np.eye(3)
        mat[3 * row : 3 * row + 3, 3 * i : 3 * i + 3] -= np.eye(3)
    return mat
