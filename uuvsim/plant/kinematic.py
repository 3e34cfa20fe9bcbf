"""The kinematic plant: the paper's discrete unicycle (eq. 2), for exact reproduction and tests.

Commands are (surge [m/s], sway [m/s], yaw rate [rad/s]) held over each ``advance``; one
``advance(Ts)`` with the normalised control u·(L/Ts) is exactly one step of eq. (2).
"""

from __future__ import annotations

import numpy as np

from uuvsim.plant.base import Plant


class KinematicPlant(Plant):
    """Unicycles in the horizontal plane, at a fixed depth.

    Parameters
    ----------
    names : list of str
        Vehicle names.
    poses : array_like (n, 3)
        Initial x [m], y [m], heading [rad].
    depth : float
        Depth of every vehicle [m]; the kinematic plant does not move vertically.

    Examples
    --------
    >>> plant = KinematicPlant(["V1"], [[0.0, 0.0, 0.0]])
    >>> plant.set_command(0, np.array([1.0, 0.0, 0.0]))
    >>> plant.advance(2.0)
    >>> plant.poses()[0]
    array([2., 0., 0.])
    """

    command_names = ("surge_m_s", "sway_m_s", "yaw_rate_rad_s")

    def __init__(self, names: list[str], poses, depth: float = 0.0):
        super().__init__(names)
        self._q = np.array(poses, dtype=float).reshape(len(names), 3)
        self._cmd = np.zeros((len(names), 3))
        self._depth = np.full(len(names), float(depth))

    def poses(self) -> np.ndarray:
        """True poses (n, 3)."""
        return self._q.copy()

    def depths(self) -> np.ndarray:
        """True depths (n,), positive down."""
        return self._depth.copy()

    def set_command(self, i: int, command: np.ndarray) -> None:
        """Hold (surge, sway, yaw rate) on vehicle ``i``."""
        self._cmd[i] = command

    def advance(self, dt: float) -> None:
        """Eq. (2) with the held commands over ``dt`` seconds (heading taken at the start)."""
        th = self._q[:, 2]
        c, s = np.cos(th), np.sin(th)
        v, sw, w = self._cmd.T * dt
        self._q[:, 0] += c * v - s * sw
        self._q[:, 1] += s * v + c * sw
        self._q[:, 2] += w
        self.time += dt
