"""The acoustic channel under LANCOM: delay from the physics, loss statistics, bandwidth budget."""

import numpy as np
import pytest

from uuvsim.network.acoustic import AcousticChannel, AcousticModem
from uuvsim.network.lan import Lan
from uuvsim.network.messages import Prediction


def positions(*xy):
    return np.array(xy, float)


def test_delay_follows_distance_bit_rate_and_slot():
    modem = AcousticModem(bit_rate_bps=5400, packet_overhead_s=0.25)
    # Ts = 10 s, 2 vehicles: slots of 5 s; a 1000-byte packet takes 0.25 + 1.48 s
    ch = AcousticChannel(modem, 2, sample_s=10.0, seed=0)
    near = ch.schedule(3, 1, [2], [1000], positions((0, 0), (150, 0)))[0][0][0]
    assert near == 4  # arrives in sample 3's cycle: usable at the next sample, never sooner
    # 12 km away the sound takes 8 s more: the packet arrives after the next boundary
    modem_far = AcousticModem(bit_rate_bps=5400, packet_overhead_s=0.25, loss_range_m=1e6)
    ch = AcousticChannel(modem_far, 2, sample_s=10.0, seed=0)
    far = ch.schedule(3, 2, [1], [1000], positions((0, 0), (12_000, 0)))[0][0][0]
    # sender 2's slot starts at 5 s into the cycle: 5 + 1.73 + 8 s > 10 s
    assert far == 5


def test_packets_beyond_the_slot_are_not_sent():
    modem = AcousticModem(bit_rate_bps=80, packet_overhead_s=0.5)  # FH-FSK-like rate
    ch = AcousticChannel(modem, 5, sample_s=10.0, seed=0)  # 2 s slots
    deliveries, sent = ch.schedule(0, 1, [2], [10, 10, 10], positions(*[(0, 0)] * 5))
    # each packet takes 0.5 + 1 s: one fits in the slot, the second does not
    assert sent == [True, False, False]
    assert deliveries[1] == [None]
    assert ch.capacity_bytes_per_sample() == pytest.approx((2.0 - 0.5) * 80 / 8)


def test_loss_rate_matches_the_model_at_two_ranges():
    modem = AcousticModem(loss_probability=0.2, loss_range_m=2000.0, loss_exponent=2.0)
    assert modem.loss(0.0) == pytest.approx(0.2)
    assert modem.loss(1000.0) == pytest.approx(0.2 + 0.8 * 0.25)
    assert modem.loss(2500.0) == 1.0
    ch = AcousticChannel(modem, 2, sample_s=100.0, seed=3)
    for dist, expected in ((0.0, 0.2), (1000.0, 0.4)):
        lost = sum(
            ch.schedule(k, 1, [2], [40], positions((0, 0), (dist, 0)))[0][0][0] is None
            for k in range(4000)
        )
        # binomial standard error at n = 4000 is below 0.008: five of them
        assert lost / 4000 == pytest.approx(expected, abs=0.04)


def test_lan_counts_losses_and_bytes_per_agent():
    modem = AcousticModem(loss_probability=0.5)
    lan = Lan(3, AcousticChannel(modem, 3, sample_s=60.0, seed=1), bytes_per_float=4)
    lan.positions = positions((0, 0), (100, 0), (0, 100))
    for k in range(200):
        lan.send(k, 1, [Prediction(1, k, np.zeros((5, 3)))])
    summary = lan.stats.as_dict(3, 200, lan.channel.capacity_bytes_per_sample())
    assert summary["messages_sent"] == 200
    delivered = sum(
        len([m for m in lan.deliver(k, r) if m.sender == 1]) for k in range(201) for r in (2, 3)
    )
    assert delivered + summary["messages_lost"] == 400  # every (message, receiver) accounted
    assert 0.4 < summary["messages_lost"] / 400 < 0.6
    assert summary["bytes_per_agent_per_sample"][0] == pytest.approx(64)
    assert summary["capacity_bytes_per_agent_per_sample"] > 64
