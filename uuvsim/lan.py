"""LANCOM, first version: a broadcast network that delivers every message tau samples later.

Every transmission is a broadcast (an acoustic modem is heard by all); each agent keeps what it
needs. A vehicle whose modem has failed transmits nothing. The LAN counts messages sent, the
deliveries (one per receiver) and the bytes sent.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

from uuvsim.messages import Message


@dataclass
class LanStats:
    """What crossed the LAN."""

    messages_sent: int = 0
    messages_delivered: int = 0
    bytes_sent: int = 0

    def as_dict(self) -> dict:
        """The counters as a dict (for metrics.json)."""
        return dict(vars(self))


class Lan:
    """The local acoustic network between the agents.

    Parameters
    ----------
    n_vehicles : int
        Agents 1..n.
    delay_samples : int
        tau: a message sent at sample k is delivered at k + tau.
    bytes_per_float : int
        Wire size of one float, for the byte count.
    """

    def __init__(self, n_vehicles: int, delay_samples: int = 1, bytes_per_float: int = 4):
        self.n = n_vehicles
        self.delay = delay_samples
        self.bytes_per_float = bytes_per_float
        self.stats = LanStats()
        self._in_flight: dict[int, list[Message]] = defaultdict(list)
        self._silenced: set[int] = set()
        self.bytes_by_sender = defaultdict(int)

    def set_transmitter_failed(self, vehicle: int, failed: bool) -> None:
        """Fault injection: the modem of ``vehicle`` stops (or resumes) transmitting."""
        if failed:
            self._silenced.add(vehicle)
        else:
            self._silenced.discard(vehicle)

    def transmitter_ok(self, vehicle: int) -> bool:
        """Whether ``vehicle``'s modem transmits (its own CFAULT self-test reads this)."""
        return vehicle not in self._silenced

    def send(self, k: int, message: Message) -> None:
        """Broadcast ``message`` at sample ``k``; dropped if the sender's modem has failed."""
        if message.sender in self._silenced:
            return
        nbytes = message.nbytes(self.bytes_per_float)
        self.stats.messages_sent += 1
        self.stats.bytes_sent += nbytes
        self.bytes_by_sender[message.sender] += nbytes
        self._in_flight[k + self.delay].append(message)

    def deliver(self, k: int, receiver: int) -> list[Message]:
        """Messages that reach ``receiver`` at sample ``k``.

        The receiver's own broadcasts are included (an agent knows what it sent), so every agent
        holds the same record of what was broadcast; only the others' count as deliveries.
        """
        out = list(self._in_flight.get(k, ()))
        self.stats.messages_delivered += sum(1 for m in out if m.sender != receiver)
        return out

    def end_sample(self, k: int) -> None:
        """Forget what was delivered at ``k``."""
        self._in_flight.pop(k, None)
