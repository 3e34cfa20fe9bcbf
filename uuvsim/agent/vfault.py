"""VFAULT: detection of the own vehicle's faults (paper §3.2).

Sample time: one formation sample. Input: the health report of the own LOWCTRL (its built-in
test, which also tells whether the fault can be recovered). Output: the fault flag the agent
broadcasts while the fault lasts.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class VehicleFaultDetector:
    """VFAULT of one agent: tracks the start of the current own fault."""

    since: int | None = None
    recoverable: bool = True

    def update(self, k: int, healthy: bool, recoverable: bool) -> bool:
        """Update with LOWCTRL's health at sample ``k``; return whether the vehicle is in fault."""
        if healthy:
            self.since = None
            return False
        if self.since is None:
            self.since = k
        self.recoverable = recoverable
        return True
