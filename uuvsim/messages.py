"""Messages the agents exchange over LANCOM. Agents share nothing else.

Each message knows its size on the wire, so the LAN can count every byte. The encoding assumed is
compact: a 4-byte header (sender, type, sample number) and floats of ``bytes_per_float`` bytes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

HEADER_BYTES = 4  # sender id (1), message type (1), sample number (2)


@dataclass(frozen=True)
class Prediction:
    """A leader's predicted controls u_{k|k} ... u_{k+p-1|k}, broadcast every sample."""

    sender: int
    k: int
    plan: np.ndarray  # (p, 3), normalised controls

    def nbytes(self, bytes_per_float: int) -> int:
        """Size on the wire."""
        return HEADER_BYTES + self.plan.size * bytes_per_float


@dataclass(frozen=True)
class FaultFlag:
    """Broadcast by a vehicle in vehicle fault (VFAULT): it is stopped, and where it is."""

    sender: int
    k: int
    since: int  # first sample of the fault
    recoverable: bool
    pose: tuple[float, float, float]

    def nbytes(self, bytes_per_float: int) -> int:
        """Size on the wire."""
        return HEADER_BYTES + 3 + 3 * bytes_per_float


@dataclass(frozen=True)
class EscapeStatus:
    """Broadcast by a vehicle executing ESCAPE; ``clear`` once it is away from every vehicle."""

    sender: int
    k: int
    clear: bool

    def nbytes(self, bytes_per_float: int) -> int:
        """Size on the wire."""
        return HEADER_BYTES + 1


Message = Prediction | FaultFlag | EscapeStatus
