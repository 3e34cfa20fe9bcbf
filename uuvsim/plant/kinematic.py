"""The kinematic plant: the paper's discrete unicycle (eq. 2), for exact reproduction and tests.

Commands are (surge [m/s], sway [m/s], yaw rate [rad/s], heave [m/s, positive down]) held over
each ``advance``; one ``advance(Ts)`` with the normalised control u·(L/Ts) is exactly one step of
eq. (2). An ocean current, if given, carries the vehicles along (the paper's controllers do not
know it); depth follows the heave command, between the surface and the seabed.
"""

from __future__ import annotations

import numpy as np

from uuvsim.plant.base import Plant


class KinematicPlant(Plant):
    """Unicycles in the horizontal plane, with a depth.

    Parameters
    ----------
    names : list of str
        Vehicle names.
    poses : array_like (n, 3)
        Initial x [m], y [m], heading [rad].
    depth : float or array_like
        Initial depth of each vehicle [m, positive down].
    current : uuvsim.plant.currents.CurrentField, optional
        The water's motion; still water if None.

    Examples
    --------
    >>> plant = KinematicPlant(["V1"], [[0.0, 0.0, 0.0]])
    >>> plant.set_command(0, np.array([1.0, 0.0, 0.0, 0.0]))
    >>> plant.advance(2.0)
    >>> plant.poses()[0]
    array([2., 0., 0.])
    """

    command_names = ("surge_m_s", "sway_m_s", "yaw_rate_rad_s", "heave_m_s")

    def __init__(self, names: list[str], poses, depth=0.0, current=None):
        super().__init__(names)
        n = len(names)
        self._q = np.array(poses, dtype=float).reshape(n, 3)
        self._cmd = np.zeros((n, 4))
        self._depth = np.broadcast_to(np.asarray(depth, float), (n,)).copy()
        self.current = current

    def poses(self) -> np.ndarray:
        """True poses (n, 3)."""
        return self._q.copy()

    def depths(self) -> np.ndarray:
        """True depths (n,), positive down."""
        return self._depth.copy()

    def set_command(self, i: int, command: np.ndarray) -> None:
        """Hold (surge, sway, yaw rate[, heave]) on vehicle ``i``."""
        command = np.asarray(command, float)
        self._cmd[i, : len(command)] = command

    def water_velocity(self) -> np.ndarray:
        """Current at each vehicle (n, 2) [m/s]."""
        if self.current is None:
            return np.zeros((self.n_vehicles, 2))
        u, v = self.current.velocity(self._q[:, 0], self._q[:, 1], self._depth, self.time)
        return np.column_stack([u, v])

    def velocity_through_water(self) -> np.ndarray:
        """Horizontal velocity of each vehicle through the water, world frame (n, 2) [m/s]."""
        th = self._q[:, 2]
        c, s = np.cos(th), np.sin(th)
        v, sw = self._cmd[:, 0], self._cmd[:, 1]
        return np.column_stack([c * v - s * sw, s * v + c * sw])

    def advance(self, dt: float) -> None:
        """Eq. (2) with the held commands over ``dt`` seconds (heading taken at the start)."""
        w, heave = self._cmd[:, 2] * dt, self._cmd[:, 3] * dt
        through_water = self.velocity_through_water() * dt
        self._q[:, :2] += through_water + self.water_velocity() * dt
        self._q[:, 2] += w
        self._depth = np.maximum(self._depth + heave, 0.0)
        self.time += dt
        if self._track_xy is not None:  # exact: eq. (2) moves in a straight line per step
            self._track_xy += through_water
