"""The plant interface shared by the kinematic and the MuJoCo plant.

The plant holds the truth. Everything above it (sensors, LOWCTRL, the agents) reaches it only
through this interface, so the same architecture code runs on either plant.

Units are SI: metres, seconds, radians. World frame x east, y north, z up; heading is measured
from the x axis, counter-clockwise; depth is positive down.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np


class Plant(ABC):
    """A fleet of vehicles that can be commanded and advanced in time.

    Each plant declares the meaning of its per-vehicle command vector in
    :attr:`command_names`; a vehicle's LOWCTRL produces commands of that form.
    """

    #: Names of the entries of one vehicle's command vector, with units.
    command_names: tuple[str, ...] = ()

    def __init__(self, names: list[str]):
        self.names = list(names)
        self.time = 0.0  # s, simulated
        self._track_xy: np.ndarray | None = None  # water track since the last reset, world m

    @property
    def n_vehicles(self) -> int:
        """Number of vehicles in the plant."""
        return len(self.names)

    @abstractmethod
    def poses(self) -> np.ndarray:
        """True horizontal poses, shape (n, 3): x [m], y [m], heading [rad]."""

    @abstractmethod
    def depths(self) -> np.ndarray:
        """True depths, shape (n,) [m, positive down]."""

    @abstractmethod
    def set_command(self, i: int, command: np.ndarray) -> None:
        """Hold ``command`` on vehicle ``i`` until it is set again."""

    @abstractmethod
    def advance(self, dt: float) -> None:
        """Advance the plant by ``dt`` seconds of simulated time."""

    # -- water track: what each vehicle's own dead reckoning measures --------------------------

    def velocity_through_water(self) -> np.ndarray:
        """Horizontal velocity of each vehicle through the water, world frame (n, 2) [m/s].

        What a DVL's water track or a glider's flight model gives; the ocean current is not in
        it. Plants override this; the default is still water and a vehicle at rest.
        """
        return np.zeros((self.n_vehicles, 2))

    def reset_water_track(self) -> None:
        """Start integrating the movement through the water from the present poses.

        The simulation calls it at every formation sample; :meth:`water_track` then gives the
        movement since.
        """
        self._track_heading = self.poses()[:, 2].copy()
        self._track_xy = np.zeros((self.n_vehicles, 2))
        self._track_velocity = self.velocity_through_water()

    def _integrate_water_track(self, dt: float) -> None:
        """Add the movement through the water over the ``dt`` just advanced (trapezoid rule)."""
        if self._track_xy is None:
            return
        velocity = self.velocity_through_water()
        self._track_xy += 0.5 * (self._track_velocity + velocity) * dt
        self._track_velocity = velocity

    def water_track(self) -> np.ndarray:
        """Movement through the water since :meth:`reset_water_track`.

        Returns
        -------
        ndarray (n, 3)
            Per vehicle ``(forward [m], lateral [m], heading change [rad])``, the displacement
            taken in the vehicle's frame at the reset: the movement ``u`` of eq. (2) in metres.
            NaN before the first reset.
        """
        n = self.n_vehicles
        if self._track_xy is None:
            return np.full((n, 3), np.nan)
        c, s = np.cos(self._track_heading), np.sin(self._track_heading)
        dx, dy = self._track_xy.T
        turn = np.angle(np.exp(1j * (self.poses()[:, 2] - self._track_heading)))
        return np.column_stack([c * dx + s * dy, -s * dx + c * dy, turn])
