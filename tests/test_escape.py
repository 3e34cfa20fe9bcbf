"""ESCAPE keeps the collision distance, from where the others are and from where they go."""

import numpy as np

from controllers.ndmpc import NdmpcSettings
from uuvsim.agent.escape import EscapeManoeuvre

SETTINGS = NdmpcSettings(5, 0, 0.5, 0, 0, 1, 0.35, 0, 0.7, 10, 10, 0.5, 0.4, 1, 1, 0.3)
# three vehicles behind, one ahead-left but two units away: the way out is forward-right
AROUND = np.array([[-1.0, 0.0], [-1.2, 0.3], [-1.1, -0.3], [1.6, 1.2]])
CRUISING = np.array([0.5, 0.0, 0.0])


def test_escape_turns_away_from_the_others_and_leaves_at_speed():
    escape = EscapeManoeuvre(SETTINGS, clear_distance=3.0, speed=None)
    u, clear = escape.step(AROUND, CRUISING)
    away = -AROUND.mean(axis=0)
    assert not clear
    assert u[0] == 0.5 and np.isclose(u[2], np.arctan2(away[1], away[0]))


def test_escape_slows_for_a_vehicle_whose_plan_crosses_its_path():
    escape = EscapeManoeuvre(SETTINGS, clear_distance=3.0, speed=None)
    # the vehicle ahead-left is about to cross in front: its plan puts it at (0.5, 0)
    ahead = AROUND.copy()
    ahead[3] = [0.5, 0.0]
    free, _ = escape.step(AROUND, CRUISING)
    held, _ = escape.step(AROUND, CRUISING, predicted=ahead)
    assert free[0] == 0.5  # from where it is now, the vehicle is out of the way
    assert held[0] < free[0]  # from where it is going, it is not
    assert np.linalg.norm(ahead[3] - [held[0], 0.0]) >= SETTINGS.collision_distance
    assert held[0] >= CRUISING[0] - SETTINGS.dv_max  # within the increment bound


def test_with_no_safe_speed_escape_keeps_the_most_room():
    escape = EscapeManoeuvre(SETTINGS, clear_distance=3.0, speed=None)
    ahead = AROUND.copy()
    ahead[3] = [0.33, 0.0]  # every reachable speed (0.15 ... 0.5) comes within 0.3 of it
    held, _ = escape.step(AROUND, CRUISING, predicted=ahead)
    # the most room: 0.18 at the slowest speed, against 0.17 at full speed
    assert np.isclose(held[0], CRUISING[0] - SETTINGS.dv_max)


def test_the_others_plan_round_an_escaping_vehicle_s_escape_not_its_stale_stop_flag():
    from uuvsim.agent.knowledge import FleetKnowledge
    from uuvsim.network.messages import EscapeStatus, FaultFlag

    knowledge = FleetKnowledge(n_vehicles=3, horizon=5)
    # V2 stopped in fault at k = 10 and said so; from k = 15 it escapes at 0.5 per sample
    knowledge.absorb([FaultFlag(2, 14, 10, False, (1.0, 0.0, 0.0), (0.0, 0.0, 0.0))])
    assert np.array_equal(knowledge.last_control(2, 15)[0], np.zeros(3))
    knowledge.absorb([EscapeStatus(2, 15, False, (0.5, 0.0, 0.2))])
    move, age = knowledge.last_control(2, 16)
    np.testing.assert_array_equal(move, [0.5, 0.0, 0.2])  # not the flag's standstill
    assert age == 0  # the manoeuvre it flies, not all it could do
    # a newer fault flag (a vehicle that stops escaping would flag again) wins again
    knowledge.absorb([FaultFlag(2, 17, 10, False, (2.0, 0.0, 0.0), (0.0, 0.0, 0.0))])
    np.testing.assert_array_equal(knowledge.last_control(2, 18)[0], np.zeros(3))
