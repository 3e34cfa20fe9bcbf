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
        self._start_heading = float(start[2])
        self._swing = amplitude if path == "s_curve" else 0.0
        self._period = period
        self._horizon = horizon
        #: the nominal surge of every sample (TASK changes it); paced, V0 flies a fraction of it
        self._nominal = np.full(n, float(speed))
        #: the path parameter s_k: samples of the fixed schedule flown by sample k
        self._progress = np.arange(n + 1, dtype=float)
        self._rate = np.ones(n)
        heading = self._heading(self._progress)
        self._controls = np.column_stack([self._nominal.copy(), np.zeros(n), np.diff(heading)])
        poses = [np.asarray(start, float)]
        for u in self._controls:
            poses.append(unicycle_step(poses[-1], u))
        self._poses = np.array(poses)

    def _heading(self, s):
        """Heading on the path at path parameter ``s``: the S is a shape in space, not in time."""
        return self._start_heading + self._swing * np.sin(2 * np.pi * np.asarray(s) / self._period)

    def _fly(self, k: int, stop: int) -> None:
        """Controls and poses of samples k ... stop-1 from the rates and nominal speeds."""
        for t in range(k, min(stop, len(self._controls))):
            self._progress[t + 1] = self._progress[t] + self._rate[t]
            turn = self._heading(self._progress[t + 1]) - self._heading(self._progress[t])
            self._controls[t] = (self._rate[t] * self._nominal[t], 0.0, turn)
            self._poses[t + 1] = unicycle_step(self._poses[t], self._controls[t])

    def change_speed(self, k: int, speed: float) -> None:
        """From sample ``k`` on, V0 flies the same path at ``speed`` (a TASK change)."""
        self._nominal[k:] = speed
        self._fly(k, len(self._controls))

    def pace(self, k: int, rate: float) -> None:
        """V0 flies ``rate`` of its nominal speed from sample ``k`` on (the formation's pace).

        Only the horizon ahead is flown again: the rest follows as the pace is set sample by
        sample.
        """
        self._rate[k:] = rate
        self._fly(k, k + self._horizon + 2)

    def state(self, k: int) -> tuple[float, float, float, float, float]:
        """(s_k, x, y, theta, rate_k): what the main leader broadcasts of its V0."""
        x, y, th = self.pose(k)
        return float(self._progress[k]), float(x), float(y), float(th), float(self._rate[k])

    def adopt(self, k: int, state, now: int) -> None:
        """Take V0 at ``k`` as the main leader broadcast it, flown on at its rate to ``now``."""
        s, x, y, th, rate = state
        self._progress[k], self._poses[k] = s, (x, y, th)
        self._rate[k:] = rate
        self._fly(k, now + self._horizon + 2)

    def delay(self, k: int) -> float:
        """How many samples V0 is behind its fixed schedule at sample ``k``."""
        return float(k - self._progress[min(k, len(self._progress) - 1)])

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
