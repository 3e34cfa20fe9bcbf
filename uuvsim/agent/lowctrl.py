"""LOWCTRL on the kinematic plant: the paper's assumption that the speeds are tracked exactly.

Sample time: the smallest of the architecture (here one formation sample). Inputs: the FORMCTRL
setpoint (v, s, w), normalised; the depth wanted by SURFACE and the measured depth. Output: the
plant command in SI units. A fault in the low-level control (the paper's f2, f3) makes it do
nothing: the vehicle stops.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uuvsim.units import FormationUnits


@dataclass
class LowLevelFault:
    """A fault injected into LOWCTRL; its built-in test reports it to VFAULT."""

    recoverable: bool


class KinematicLowctrl:
    """LOWCTRL for the kinematic plant: passes the setpoint through, or nothing when failed.

    Parameters
    ----------
    units : FormationUnits
        Conversion of the normalised setpoint to SI.
    plant : Plant
        The plant, for the own depth sensor.
    index : int
        The vehicle in the plant (0-based).
    vertical_speed : float
        Climb and dive rate [m/s] for the depth loop.
    """

    def __init__(self, units: FormationUnits, plant, index: int, vertical_speed: float = 0.5):
        self.units = units
        self.plant = plant
        self.index = index
        self.vertical_speed = vertical_speed
        self.fault: LowLevelFault | None = None
        self._applied = np.zeros(3)
        self._depth_target = 0.0
        self._emergency = False

    def health(self) -> tuple[bool, bool]:
        """Built-in test: (healthy, recoverable)."""
        if self.fault is None:
            return True, True
        return False, self.fault.recoverable

    def set_current(self, drift) -> None:
        """The current the vehicle knows; the kinematic vehicle flies its movement over ground."""

    def set_setpoint(self, setpoint, depth_target: float, emergency: bool = False) -> np.ndarray:
        """Take this sample's setpoint; return the control applied (normalised).

        With a fault the vehicle does not move, except under ``emergency`` (ESCAPE), which the
        vehicle's emergency system flies on its own (and which surfaces the vehicle).
        """
        applied = np.asarray(setpoint, float)
        if self.fault is not None and not emergency:
            applied = np.zeros(3)
        self._applied, self._depth_target, self._emergency = applied, depth_target, emergency
        return applied

    def tick(self, dt: float) -> np.ndarray:
        """The plant command (SI) for the next ``dt`` seconds."""
        depth = float(self.plant.depths()[self.index])
        heave = np.clip(
            (self._depth_target - depth) / dt, -self.vertical_speed, self.vertical_speed
        )
        if self._emergency:
            heave = -self.vertical_speed
        elif self.fault is not None:
            heave = 0.0
        return np.append(self.units.velocity_to_si(self._applied), heave)
