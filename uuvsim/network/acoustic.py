"""The acoustic channel under LANCOM: TDMA slots, transmission and propagation time, loss by range.

Each formation sample of length Ts is one TDMA cycle with a slot of Ts/N per vehicle (in sequence
order). A vehicle sends its messages back to back in its slot; each packet takes
``packet_overhead_s + 8·bytes / bit_rate`` seconds, and packets that do not fit in the slot are
not sent (the slot is the bandwidth budget). A packet reaches a receiver at distance r after
r / c more seconds and is lost with probability ``p0 + (1 - p0)·(r / R)^e`` (certain beyond R). A
message is usable at the first sample boundary after its arrival, and never before the next
sample: the delay in samples follows from the physics and is at least one.

The default rates are those of the WHOI Micro-Modem (PSK rate 5: 5400 bit/s), a modem of the kind
the paper names for the LAN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class AcousticModem:
    """Physical parameters of the modems and the water."""

    bit_rate_bps: float = 5400.0
    packet_overhead_s: float = 0.25
    sound_speed_m_s: float = 1500.0
    loss_probability: float = 0.0
    loss_range_m: float = 3000.0
    loss_exponent: float = 2.0

    def transmission_s(self, nbytes: int) -> float:
        """Time one packet of ``nbytes`` occupies the channel."""
        return self.packet_overhead_s + 8.0 * nbytes / self.bit_rate_bps

    def loss(self, range_m: float) -> float:
        """Probability that a packet is lost over ``range_m``."""
        if range_m >= self.loss_range_m:
            return 1.0
        p0 = self.loss_probability
        return p0 + (1.0 - p0) * (range_m / self.loss_range_m) ** self.loss_exponent


class IdealChannel:
    """Every packet arrives, ``delay`` samples after it was sent."""

    def __init__(self, delay: int = 1):
        self.delay = delay

    def schedule(self, k, sender, receivers, nbytes_list, positions):
        """Delivery sample (or None if lost) for each message of ``sender`` and each receiver."""
        return [[k + self.delay] * len(receivers) for _ in nbytes_list], [True] * len(nbytes_list)

    def capacity_bytes_per_sample(self) -> float | None:
        """Bytes one vehicle can send per sample (None: unlimited)."""
        return None


class AcousticChannel:
    """TDMA acoustic channel (see the module docstring).

    Parameters
    ----------
    modem : AcousticModem
        The modems and the water.
    n_vehicles : int
        Vehicles sharing the TDMA cycle.
    sample_s : float
        Ts: the length of one cycle.
    seed : int
        Seed of the loss draws.
    """

    def __init__(self, modem: AcousticModem, n_vehicles: int, sample_s: float, seed: int):
        self.modem = modem
        self.n = n_vehicles
        self.sample_s = sample_s
        self.slot_s = sample_s / n_vehicles
        self.rng = np.random.default_rng(seed)

    def capacity_bytes_per_sample(self) -> float:
        """Payload bytes one vehicle can send in its slot, as a single packet."""
        free = self.slot_s - self.modem.packet_overhead_s
        return max(free, 0.0) * self.modem.bit_rate_bps / 8.0

    def schedule(self, k, sender, receivers, nbytes_list, positions):
        """Delivery samples for the messages ``sender`` (1-based) sends at sample ``k``.

        Returns
        -------
        deliveries : list of list
            Per message, per receiver: the delivery sample, or None if lost.
        sent : list of bool
            Per message: whether it fitted in the slot.
        """
        start = k * self.sample_s + (sender - 1) * self.slot_s
        used = 0.0
        deliveries, sent = [], []
        for nbytes in nbytes_list:
            tx = self.modem.transmission_s(nbytes)
            if used + tx > self.slot_s + 1e-12:
                deliveries.append([None] * len(receivers))
                sent.append(False)
                continue
            used += tx
            per_receiver = []
            for r in receivers:
                dist = float(np.linalg.norm(positions[r - 1] - positions[sender - 1]))
                lost = self.rng.random() < self.modem.loss(dist)
                arrival = start + used + dist / self.modem.sound_speed_m_s
                per_receiver.append(
                    None if lost else max(k + 1, math.ceil(arrival / self.sample_s - 1e-9))
                )
            deliveries.append(per_receiver)
            sent.append(True)
        return deliveries, sent
