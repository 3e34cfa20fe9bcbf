"""LOWCTRL on the kinematic plant: the paper's assumption that the speeds are tracked exactly.

Sample time: the smallest of the architecture (here one formation sample). Input: the FORMCTRL
setpoint (v, s, w), normalised. Output: the plant command in SI units. A fault in the low-level
control (the paper's f2, f3) makes it do nothing: the vehicle stops.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uuvsim.units import FormationUnits


@dataclass
class LowLevelFault:
    """A fault injected into LOWCTRL; its built-in test reports it to VFAULT."""

    recoverable: bool


class KinematicLowLevelController:
    """LOWCTRL for the kinematic plant: passes the setpoint through, or nothing when failed."""

    def __init__(self, units: FormationUnits):
        self.units = units
        self.fault: LowLevelFault | None = None

    def health(self) -> tuple[bool, bool]:
        """Built-in test: (healthy, recoverable)."""
        if self.fault is None:
            return True, True
        return False, self.fault.recoverable

    def command(
        self, setpoint: np.ndarray, emergency: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        """The plant command (SI) for ``setpoint`` and the control actually applied (normalised).

        With a fault the vehicle does not move, except under ``emergency`` (ESCAPE), which the
        vehicle's emergency system flies on its own.
        """
        applied = np.asarray(setpoint, float)
        if self.fault is not None and not emergency:
            applied = np.zeros(3)
        return self.units.velocity_to_si(applied), applied
