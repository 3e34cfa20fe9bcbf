"""Agent functions in isolation: prediction reuse, CFAULT, VFAULT/FTC agreement."""

import numpy as np

from uuvsim.agent.cfault import CommFaultDetector
from uuvsim.agent.knowledge import FleetKnowledge
from uuvsim.network.messages import FaultFlag, Prediction


def plan_from(k, p=5):
    # a recognisable plan: surge k/100 + step/1000
    return np.array([[k / 100 + h / 1000, 0.0, 0.01] for h in range(p)])


def test_prediction_reuse_during_a_short_silence():
    kn = FleetKnowledge(n_vehicles=3, horizon=5)
    kn.absorb([Prediction(2, 14, plan_from(14))])
    # nothing arrives at 16..19; at k the follower uses the plan made at 14, shifted by k - 14
    cruise = plan_from(14)[-1] * [1, 1, 0]  # beyond the plan: its last speed, straight on
    for k in range(15, 19):
        got = kn.predicted_controls(2, k)
        np.testing.assert_allclose(got[0], plan_from(14)[k - 14])
        np.testing.assert_allclose(got[-1], cruise)
    np.testing.assert_allclose(kn.predicted_controls(2, 25), np.tile(cruise, (5, 1)))


def test_gossip_keeps_the_newest_sample_heard_of_each_vehicle():
    # V1 hears V2 and V3 directly; V2 says it heard V4 at 12, V3 says 15: V1 takes 15 for V4,
    # and an older claim about V2 itself (from V3) does not lower what V1 heard from V2.
    kn = FleetKnowledge(n_vehicles=4, horizon=5)

    def heard(*samples):
        vector = np.array(samples, np.int64)
        vector.flags.writeable = False
        return vector

    kn.absorb(
        [
            Prediction(2, 20, plan_from(20), heard(19, 19, 18, 12)),
            Prediction(3, 20, plan_from(20), heard(19, 10, 19, 15)),
        ]
    )
    assert kn.last_heard == {2: 20, 3: 20, 4: 15, 1: 19}
    np.testing.assert_array_equal(kn.heard_vector(), [19, 20, 20, 15])
    assert not kn.heard_vector().flags.writeable  # broadcast as is, never changed in place
    kn.absorb([Prediction(4, 21, plan_from(21), heard(20, 20, 20, 20))])
    assert kn.last_heard[4] == 21 and kn.last_heard[1] == 20


def test_a_vehicle_in_fault_is_predicted_stopped_until_it_recovers():
    kn = FleetKnowledge(n_vehicles=3, horizon=5)
    kn.absorb([Prediction(1, 54, plan_from(54))])
    kn.absorb([FaultFlag(1, 55, since=55, recoverable=True, pose=(0, 0, 0))])
    assert np.all(kn.predicted_controls(1, 56) == 0)
    kn.absorb([Prediction(1, 80, plan_from(80))])
    assert kn.recovered == [1]
    np.testing.assert_allclose(kn.predicted_controls(1, 81)[0], plan_from(80)[1])


def test_cfault_declares_after_more_than_p_missing_broadcasts():
    det = CommFaultDetector(own=1, horizon=5, delay=1)
    last_heard = np.array([-1, 0, 14])  # by vehicle, entry 0 unused
    # V2's last broadcast is from k = 14; at k, broadcasts 15 .. k-1 are missing
    declared_at = None
    for k in range(15, 30):
        last_heard[1] = k - 1
        if det.update(k, last_heard, [1, 2]):
            declared_at = k
            break
    # six missing broadcasts (15..20) > p = 5, confirmed by the gossip one sample later
    assert declared_at == 22
    assert det.declared == {2: 15}


def test_cfault_self_test_agrees_with_the_others():
    silent = CommFaultDetector(own=2, horizon=5, delay=1)
    other = CommFaultDetector(own=1, horizon=5, delay=1)
    k_fail = 15
    for k in range(k_fail, 30):
        # its own broadcasts stopped reaching it when they stopped reaching the others
        a = silent.update(k, np.array([-1, k - 1, k_fail - 1]), [1, 2])
        b = other.update(k, np.array([-1, k - 1, k_fail - 1]), [1, 2])
        assert a == b
        if a:
            assert k == k_fail + 7
            break
    assert silent.declared == other.declared == {2: k_fail}


def test_a_modem_back_just_as_the_others_declare_it_still_agrees():
    # the campaign's FTC disagreements: the modem works again at the very sample of the
    # declaration; the vehicle must judge itself on the fleet's record, not on its self-test
    silent = CommFaultDetector(own=2, horizon=5, delay=1)
    other = CommFaultDetector(own=1, horizon=5, delay=1)
    k_fail, k_declare = 15, 22
    for k in range(k_fail, k_declare + 1):
        # its modem works again at k_declare, but nothing it sends has been heard yet
        record = np.array([-1, k - 1, k_fail - 1])
        a = silent.update(k, record, [1, 2])
        b = other.update(k, record, [1, 2])
        assert a == b
    assert a == [2] and silent.declared == other.declared


def test_f1_is_tolerated_but_a_long_silence_reconfigures():
    from tests.conftest import run_paper

    _, m = run_paper(
        "faults.f2.enabled=false",
        "faults.f3.enabled=false",
        "faults.f1.duration=12",
        "mission.samples=45",
    )
    (rec,) = m["reconfigurations"]
    assert rec["kind"] == "communication" and rec["cause"] == "f1"
    assert rec["k"] == 15 + 7
    assert rec["slots"]["2"] == "V4" and rec["slots"]["4"] == "V2"
    assert rec["agreed"]
