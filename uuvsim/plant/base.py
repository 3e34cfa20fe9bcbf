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
