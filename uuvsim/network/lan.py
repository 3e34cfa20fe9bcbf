"""LANCOM: the broadcast network between the agents, over an ideal or an acoustic channel.

Every transmission is a broadcast (an acoustic modem is heard by all); each agent keeps what it
needs. A vehicle whose modem has failed transmits nothing. The channel decides for each receiver
whether and when a message arrives (:mod:`uuvsim.network.acoustic`). Each agent also gets its own
broadcasts back (it knows what it sent). The LAN counts messages, deliveries, losses and bytes.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

from uuvsim.network.acoustic import IdealChannel
from uuvsim.network.messages import Message


@dataclass
class LanStats:
    """What crossed the LAN."""

    messages_sent: int = 0
    messages_delivered: int = 0  # one per receiver that got it (own copies not counted)
    messages_lost: int = 0  # one per receiver that did not
    messages_over_budget: int = 0  # did not fit in the sender's slot, not sent
    bytes_sent: int = 0
    bytes_by_sender: dict[int, int] = field(default_factory=lambda: defaultdict(int))

    def as_dict(self, n_vehicles: int, samples: int, capacity: float | None) -> dict:
        """The counters for metrics.json, with bytes per agent per sample against capacity."""
        per_agent = [
            self.bytes_by_sender.get(i, 0) / max(samples, 1) for i in range(1, n_vehicles + 1)
        ]
        return {
            "messages_sent": self.messages_sent,
            "messages_delivered": self.messages_delivered,
            "messages_lost": self.messages_lost,
            "messages_over_budget": self.messages_over_budget,
            "bytes_sent": self.bytes_sent,
            "bytes_per_agent_per_sample": per_agent,
            "capacity_bytes_per_agent_per_sample": capacity,
            "utilisation": (max(per_agent) / capacity) if capacity else None,
        }


class Lan:
    """The local network between the agents.

    Parameters
    ----------
    n_vehicles : int
        Agents 1..n.
    channel : IdealChannel or AcousticChannel, optional
        Who gets what when; default an ideal channel with a delay of one sample.
    bytes_per_float : int
        Wire size of one float, for the byte count.
    """

    def __init__(self, n_vehicles: int, channel=None, bytes_per_float: int = 4):
        self.n = n_vehicles
        self.channel = channel or IdealChannel(1)
        self.bytes_per_float = bytes_per_float
        self.stats = LanStats()
        # arrival sample -> receiver -> messages, in the order they were sent
        self._in_flight: dict[int, dict[int, list[Message]]] = defaultdict(
            lambda: defaultdict(list)
        )
        self._silenced: set[int] = set()
        self.positions = np.zeros((n_vehicles, 2))  # true positions [m], set by the simulator

    def set_transmitter_failed(self, vehicle: int, failed: bool) -> None:
        """Fault injection: the modem of ``vehicle`` stops (or resumes) transmitting."""
        if failed:
            self._silenced.add(vehicle)
        else:
            self._silenced.discard(vehicle)

    def modem(self, vehicle: int) -> Modem:
        """The modem of ``vehicle`` (1-based), as its agent's self-test sees it."""
        return Modem(self, vehicle)

    def transmitting(self) -> set[int]:
        """The vehicles (1-based) whose modems transmit: the ones a receiver can range to."""
        return {v for v in range(1, self.n + 1) if v not in self._silenced}

    def send(self, k: int, sender: int, messages: list[Message]) -> None:
        """Broadcast ``sender``'s messages of sample ``k`` in its slot."""
        if sender in self._silenced or not messages:
            return
        receivers = [r for r in range(1, self.n + 1) if r != sender]
        sizes = [m.nbytes(self.bytes_per_float) for m in messages]
        deliveries, sent = self.channel.schedule(k, sender, receivers, sizes, self.positions)
        for msg, nbytes, when, ok in zip(messages, sizes, deliveries, sent, strict=True):
            if not ok:
                self.stats.messages_over_budget += 1
                continue
            self.stats.messages_sent += 1
            self.stats.bytes_sent += nbytes
            self.stats.bytes_by_sender[sender] += nbytes
            self._in_flight[k + 1][sender].append(msg)  # the sender's own copy
            for r, k_arrive in zip(receivers, when, strict=True):
                if k_arrive is None:
                    self.stats.messages_lost += 1
                else:
                    self._in_flight[k_arrive][r].append(msg)

    def deliver(self, k: int, receiver: int) -> list[Message]:
        """Messages that reach ``receiver`` at sample ``k`` (its own broadcasts included)."""
        arriving = self._in_flight.get(k)
        out = list(arriving.get(receiver, ())) if arriving is not None else []
        self.stats.messages_delivered += sum(1 for m in out if m.sender != receiver)
        return out

    def end_sample(self, k: int) -> None:
        """Forget what was delivered at ``k``."""
        self._in_flight.pop(k, None)


class Modem:
    """One vehicle's acoustic modem on a :class:`Lan`, seen from its own agent.

    A communication fault silences the modem on the LAN; the agent learns of it from the
    modem's self-test (:attr:`ok`), as a real one does, not from the fault injector.
    """

    def __init__(self, lan: Lan, vehicle: int):
        self._lan = lan
        self.vehicle = vehicle

    @property
    def ok(self) -> bool:
        """Whether the modem transmits (its self-test passes)."""
        return self.vehicle not in self._lan._silenced
