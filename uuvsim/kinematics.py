"""The paper's kinematics: the discrete unicycle (eq. 2) and the formation vector model (eqs. 3-4).

Controls are *normalised*: u = (v, s, w) is the surge, sway and yaw movement in one sample
(a velocity times the sample time Ts), so q_{k+1} = q_k + T^{-1}(theta_k) u_k.
"""

from __future__ import annotations

import numpy as np

from controllers.angles import wrap_angle

__all__ = ["displacement", "formation_step", "rotation", "unicycle_step", "wrap_angle"]


def rotation(alpha: float) -> np.ndarray:
    """T(alpha): the paper's world-to-body rotation, a 3x3 matrix acting on (x, y, theta).

    Parameters
    ----------
    alpha : float
        Heading of the body frame [rad].

    Returns
    -------
    numpy.ndarray
        ``[[cos, sin, 0], [-sin, cos, 0], [0, 0, 1]]``.
    """
    c, s = np.cos(alpha), np.sin(alpha)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def unicycle_step(q: np.ndarray, u: np.ndarray) -> np.ndarray:
    """One step of eq. (2): q_{k+1} = q_k + T^{-1}(theta_k) u_k.

    Parameters
    ----------
    q : array_like, shape (3,)
        Configuration (x, y, theta).
    u : array_like, shape (3,)
        Normalised controls (v, s, w) for one sample.

    Examples
    --------
    >>> unicycle_step(np.zeros(3), np.array([1.0, 0.0, 0.5]))
    array([1. , 0. , 0.5])
    """
    return np.asarray(q, float) + rotation(q[2]).T @ np.asarray(u, float)


def displacement(q_other: np.ndarray, q_self: np.ndarray) -> np.ndarray:
    """d^{ji} = T(theta^i)(q^j - q^i): vehicle j's configuration seen from vehicle i's frame.

    ``q_other`` is one configuration (3,) or several (m, 3), seen from the one ``q_self`` (3,)
    or, row by row, from as many (m, 3).
    """
    q_self = np.asarray(q_self, float)
    diff = np.asarray(q_other, float) - q_self
    c, s = np.cos(q_self[..., 2]), np.sin(q_self[..., 2])
    dx, dy = diff[..., 0], diff[..., 1]
    return np.stack([c * dx + s * dy, -s * dx + c * dy, wrap_angle(diff[..., 2])], axis=-1)


def formation_step(d: np.ndarray, u_self: np.ndarray, u_leader: np.ndarray) -> np.ndarray:
    """One step of the formation vector model, eqs. (3)-(4).

    d_{k+1} = T(w^i) d_k - T(w^i) u^i_k + T(w^i) T^{-1}(theta^{ji}_k) u^j_k, where i is the follower
    (``u_self``), j its leader (``u_leader``) and d = d^{ji} the leader seen from the follower.
    """
    # written out rather than as matrix products: the ND-MPC calls it many times per sample
    ct, st = np.cos(d[2]), np.sin(d[2])
    ex = d[0] - u_self[0] + ct * u_leader[0] - st * u_leader[1]
    ey = d[1] - u_self[1] + st * u_leader[0] + ct * u_leader[1]
    cw, sw = np.cos(u_self[2]), np.sin(u_self[2])
    return np.array([cw * ex + sw * ey, -sw * ex + cw * ey, d[2] - u_self[2] + u_leader[2]])
