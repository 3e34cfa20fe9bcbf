"""Messages the agents exchange over LANCOM. Agents share nothing else.

Each message knows its size on the wire, so the LAN can count every byte. The encoding assumed is
compact: a 4-byte header (sender, type, sample number) and floats of ``bytes_per_float`` bytes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

HEADER_BYTES = 4  # sender id (1), message type (1), sample number (2)


_READ_ONLY_EMPTY = np.empty(0, np.int64)
_READ_ONLY_EMPTY.flags.writeable = False


@dataclass(frozen=True)
class Prediction:
    """An agent's predicted controls u_{k|k} ... u_{k+p-1|k}, broadcast every sample.

    ``heard`` gossips the last sample this agent heard from each vehicle (one byte each on the
    wire, modulo 256), so that over a lossy channel a vehicle is declared silent only when nobody
    has heard it.
    """

    sender: int
    k: int
    plan: np.ndarray  # (p, 3), normalised controls
    heard: np.ndarray = field(default_factory=lambda: _READ_ONLY_EMPTY)  # (n,), never written
    #: with V0 paced by the formation: the sender's lag behind its slot, and from the main
    #: leader V0's state (s_k, x, y, theta, rate_k)
    lag: float | None = None
    v0: tuple[float, float, float, float, float] | None = None

    def nbytes(self, bytes_per_float: int) -> int:
        """Size on the wire."""
        floats = self.plan.size + (self.lag is not None) + (5 if self.v0 is not None else 0)
        return HEADER_BYTES + floats * bytes_per_float + len(self.heard)


@dataclass(frozen=True)
class FaultFlag:
    """Broadcast by a vehicle in vehicle fault (VFAULT): where it is and how it moves.

    A vehicle whose low-level control failed stops, or (a glider with frozen actuators) glides
    on; ``move`` is the movement it makes this sample, so that the others plan round it.
    """

    sender: int
    k: int
    since: int  # first sample of the fault
    recoverable: bool
    pose: tuple[float, float, float]
    move: tuple[float, float, float] | None = None

    def nbytes(self, bytes_per_float: int) -> int:
        """Size on the wire."""
        return HEADER_BYTES + 3 + (6 if self.move is not None else 3) * bytes_per_float


@dataclass(frozen=True)
class EscapeStatus:
    """Broadcast by a vehicle executing ESCAPE; ``clear`` once it is away from every vehicle."""

    sender: int
    k: int
    clear: bool
    #: the movement it applies at k (it then holds speed on a straight course), so that the
    #: others plan round where it goes rather than where it was
    move: tuple[float, float, float] | None = None

    def nbytes(self, bytes_per_float: int) -> int:
        """Size on the wire."""
        return HEADER_BYTES + 1 + (3 * bytes_per_float if self.move is not None else 0)


@dataclass(frozen=True)
class Measurement:
    """What a vehicle measured at sample k and the control it applied, for LOC on the main leader.

    Lengths in formation units; NaN marks a dropout. ``gps`` only at the surface.
    """

    sender: int
    k: int
    leader: int  # vehicle the range was taken to (0: none)
    range: float  # horizontal range to ``leader``
    heading: float
    depth_m: float
    applied: tuple[float, float, float]  # control applied at k
    gps: tuple[float, float] | None = None
    #: the vehicle's dead-reckoned movement through the water over k-1 -> k (None: not known)
    moved: tuple[float, float, float] | None = None
    #: ranges to every vehicle heard, ((vehicle, range), ...), when it ranges to all
    ranges: tuple[tuple[int, float], ...] | None = None

    def nbytes(self, bytes_per_float: int) -> int:
        """Size on the wire."""
        floats = 6 + (2 if self.gps is not None else 0) + (3 if self.moved is not None else 0)
        extra = 0 if self.ranges is None else len(self.ranges) * (1 + bytes_per_float)
        return HEADER_BYTES + 1 + floats * bytes_per_float + extra


@dataclass(frozen=True)
class Estimate:
    """The main leader's A-EKF estimate of every pose, predicted for sample ``for_k``."""

    sender: int
    k: int
    for_k: int
    poses: np.ndarray  # (n, 3), formation units
    #: the current's drift per sample (formation units), when LOC estimates it
    drift: tuple[float, float] | None = None

    def nbytes(self, bytes_per_float: int) -> int:
        """Size on the wire."""
        floats = self.poses.size + (2 if self.drift is not None else 0)
        return HEADER_BYTES + 1 + floats * bytes_per_float


@dataclass(frozen=True)
class MissionUpdate:
    """A TASK change relayed by the main leader: it takes effect at ``effective_k`` everywhere."""

    sender: int
    k: int
    effective_k: int
    task_id: int
    v0_speed: float | None
    formation_scale: float | None

    def nbytes(self, bytes_per_float: int) -> int:
        """Size on the wire."""
        return HEADER_BYTES + 4 + 2 * bytes_per_float


@dataclass(frozen=True)
class EmergeOrder:
    """The divergence guard's order: every vehicle surfaces for a GPS fix."""

    sender: int
    k: int

    def nbytes(self, bytes_per_float: int) -> int:
        """Size on the wire."""
        return HEADER_BYTES


Message = (
    Prediction | FaultFlag | EscapeStatus | Measurement | Estimate | MissionUpdate | EmergeOrder
)
