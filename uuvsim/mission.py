"""The mission of the virtual vehicle V0, whose path the main leader tracks.

V0 is a unicycle (eq. 2) flying the scenario's path; its controls are known to every agent (they
are part of the mission the Supervisor's TASK gives the fleet).
"""

from __future__ import annotations

import numpy as np

from uuvsim.kinematics import unicycle_step


class VirtualLeader:
    """V0: poses and controls over the mission, computed once.

    Parameters
    ----------
    start : (x, y, theta)
        V0's initial configuration, formation units.
    speed : float
        Normalised surge per sample.
    samples : int
        Length of the mission; poses are available a horizon beyond it.
    path : {"s_curve", "line"}
        An 'S' (heading swings +amplitude then -amplitude over ``period`` samples) or a line.
    amplitude : float
        Heading swing of the S [rad].
    period : int
        Samples for one full S.
    horizon : int
        Extra samples of controls beyond the end, for the last predictions.

    Examples
    --------
    >>> v0 = VirtualLeader((0, 0, 0), 0.2, 10, path="line")
    >>> v0.pose(5)
    array([1., 0., 0.])
    """

    def __init__(
        self,
        start,
        speed: float,
        samples: int,
        path: str = "s_curve",
        amplitude: float = 0.0,
        period: int = 121,
        horizon: int = 10,
    ):
        n = samples + horizon + 1
        k = np.arange(n + 1)
        if path == "s_curve":
            heading = start[2] + amplitude * np.sin(2 * np.pi * k / period)
        else:
            heading = np.full(n + 1, float(start[2]))
        self._controls = np.column_stack([np.full(n, speed), np.zeros(n), np.diff(heading)])
        poses = [np.asarray(start, float)]
        for u in self._controls:
            poses.append(unicycle_step(poses[-1], u))
        self._poses = np.array(poses)

    def change_speed(self, k: int, speed: float) -> None:
        """From sample ``k`` on, V0 flies the same headings at ``speed`` (a TASK change)."""
        self._controls[k:, 0] = speed
        for t in range(k, len(self._controls)):
            self._poses[t + 1] = unicycle_step(self._poses[t], self._controls[t])

    @classmethod
    def from_scenario(cls, mission, horizon: int) -> VirtualLeader:
        """Build from a scenario's ``[mission]`` section."""
        v0 = mission.v0
        return cls(v0.start, v0.speed, mission.samples, v0.path, v0.amplitude, v0.period, horizon)

    def pose(self, k: int) -> np.ndarray:
        """V0's configuration at sample ``k``."""
        return self._poses[min(k, len(self._poses) - 1)].copy()

    def controls(self, k: int, count: int) -> np.ndarray:
        """V0's controls at k ... k+count-1, shape (count, 3)."""
        idx = np.minimum(np.arange(k, k + count), len(self._controls) - 1)
        return self._controls[idx].copy()
