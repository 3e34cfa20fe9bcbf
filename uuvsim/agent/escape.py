"""ESCAPE: an unrecoverably faulty vehicle leaves the formation (paper §4.3).

Sample time: one formation sample. Input: the relative positions of the other vehicles (sensors).
Output: the escape control and whether the vehicle is clear of the fleet.

The vehicle turns away from the centroid of the others and leaves at the escape speed, within
the same bounds and increment bounds as the ND-MPC. Its low-level control has failed, so the
manoeuvre is flown by the vehicle's emergency system (on a glider: the emergency ascent); on the
kinematic plant it is this retreat. Once it is ``clear_distance`` from every vehicle it says so and
is dropped from the hierarchy graph.
"""

from __future__ import annotations

import numpy as np

from controllers.ndmpc import NdmpcSettings
from uuvsim.kinematics import wrap_angle


class EscapeManoeuvre:
    """ESCAPE of one agent."""

    def __init__(self, settings: NdmpcSettings, clear_distance: float, speed: float | None):
        self.settings = settings
        self.clear_distance = clear_distance
        self.speed = settings.v_max if speed is None else speed

    def step(
        self, neighbours: np.ndarray, u_last: np.ndarray, predicted: np.ndarray | None = None
    ) -> tuple[np.ndarray, bool]:
        """Escape control for this sample and whether the vehicle is already clear.

        Parameters
        ----------
        neighbours : ndarray (q, 2)
            The other vehicles' (x, y) in this vehicle's frame.
        u_last : ndarray (3,)
            The control applied last sample.
        predicted : ndarray (q, 2), optional
            Where their broadcast plans put them after this sample, same frame and order.

        Returns
        -------
        u : ndarray (3,)
            The escape control (v, s, w) for this sample.
        clear : bool
            Whether it is ``clear_distance`` from every vehicle already.
        """
        s = self.settings
        if len(neighbours) == 0:
            return np.clip(u_last, s.lower, s.upper), True
        dist = np.linalg.norm(neighbours, axis=1)
        clear = bool(dist.min() >= self.clear_distance)
        away = -neighbours.mean(axis=0)
        bearing = float(wrap_angle(np.arctan2(away[1], away[0])))
        target = np.array([self.speed if abs(bearing) < np.pi / 2 else 0.0, 0.0, bearing])
        target = np.clip(target, s.lower, s.upper)
        step = np.clip(target - u_last, -s.max_decrement, s.max_increment)
        u = np.clip(u_last + step, s.lower, s.upper)
        return self._keep_clear(u, u_last, neighbours, dist, predicted), clear

    def _keep_clear(self, u, u_last, neighbours, dist, predicted=None) -> np.ndarray:
        """Slow down, within the increment bound, until the move keeps (22)'s distance.

        As in FORMCTRL, a neighbour that is already closer may not come closer still; and the
        move keeps the collision distance from where the neighbours' plans take them (two
        vehicles on crossing paths can each keep clear of where the other is and still meet).
        With no speed that does both, the one that keeps the most room.
        """
        s = self.settings
        bound = np.minimum(s.safety_distance, dist * (1.0 - 1e-9))
        slowest = max(s.v_min, u_last[0] - s.max_decrement[0])
        best, room_best = slowest, -np.inf
        for v in np.linspace(u[0], slowest, 9):
            move = np.array([v, u[1]])
            room = np.linalg.norm(neighbours - move, axis=1) - bound
            if predicted is not None and len(predicted):
                ahead = np.linalg.norm(predicted - move, axis=1) - s.collision_distance
                room = np.concatenate([room, ahead])
            if np.all(room >= 0):
                return np.array([v, u[1], u[2]])
            if room.min() > room_best:
                best, room_best = v, room.min()
        return np.array([best, u[1], u[2]])
