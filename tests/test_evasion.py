"""A glider that cannot stop evades when (22) cannot hold (the evasive ND-MPC problem)."""

import dataclasses

import numpy as np
import pytest

from controllers.ndmpc import NdmpcProblem, NdmpcSettings, Situation
from uuvsim.agent.formctrl import FormationController
from uuvsim.kinematics import displacement, formation_step, unicycle_step
from uuvsim.scenario import load_scenario, scenario_path

# paper_sect5_mujoco.toml's ND-MPC: v_min = 0.1 (a glider cannot stop), d = 0.3; with (22) as
# printed (the safety distance 0.92 from where a neighbour is), where gliders need to evade most
GLIDER = NdmpcSettings.from_scenario(load_scenario(scenario_path("paper_sect5_mujoco")).mpc)
PAPER = dataclasses.replace(GLIDER, collision="paper")
STILL = np.zeros((1, 5, 3))  # a stopped vehicle's predicted controls
STOPPED = np.zeros((1, 2, 3))  # ... and the range of its next move


@pytest.fixture(scope="module")
def problems():
    off = dataclasses.replace(PAPER, stability="off")
    return NdmpcProblem(off), NdmpcProblem(off, evasive=True)


def test_only_a_vehicle_that_cannot_stop_needs_to_evade():
    assert not GLIDER.can_stop
    assert dataclasses.replace(GLIDER, v_min=0.0).can_stop
    with pytest.raises(ValueError, match="stability='off'"):
        NdmpcProblem(GLIDER, evasive=True)


@pytest.mark.parametrize("known", [0.0, 1.0])
def test_the_evasive_plan_keeps_what_the_bounds_allow(problems, known):
    normal, evasive = problems
    # a stopped vehicle just off the bow at 0.7, inside the safety distance, slot beyond it
    blocker = np.array([[0.7, 0.05, 0.0]])
    args = (np.array([3.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), np.tile([0.2, 0, 0], (5, 1)))
    kwargs = dict(
        u_last=np.array([0.2, 0, 0]),
        neighbours=blocker,
        neighbour_plans=STILL,
        neighbour_trust=np.array([known]),
    )
    assert normal.solve(Situation(*args, **kwargs)).status.startswith("infeasible")
    sol = evasive.solve(Situation(*args, **kwargs))
    assert sol.success, sol.status
    first = np.hypot(*(blocker[0, :2] - sol.plan[0, :2]))
    if known:  # the blocker's plan is known: d, hard, along its path over the horizon
        rel = blocker[0]
        for u in sol.plan:
            rel = formation_step(rel, u, np.zeros(3))
            assert np.hypot(*rel[:2]) >= GLIDER.collision_distance - 1e-6
    else:  # unknown: the first move comes no closer than the slowest speed must
        assert sol.plan[0, 0] == pytest.approx(GLIDER.v_min, abs=1e-6)
        assert first >= np.hypot(0.7 - GLIDER.v_min, 0.05) - 1e-6


def test_a_stopped_vehicle_inside_the_keep_distance_is_evaded_too():
    # with the "reachable" constraint a glider keeps clear of a stopped vehicle ahead down to
    # the keep distance; inside it every admissible first move comes closer: it evades
    normal = NdmpcProblem(dataclasses.replace(GLIDER, stability="off"))
    blocker = np.array([[0.28, 0.02, 0.0]])  # just off the bow, to port
    assert np.hypot(*blocker[0, :2]) < GLIDER.keep_distance
    args = (np.array([3.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), np.tile([0.2, 0, 0], (5, 1)))
    known = dict(neighbour_plans=STILL, neighbour_moves=STOPPED, neighbour_trust=np.ones(1))
    blocked = normal.solve(
        Situation(*args, u_last=np.array([0.2, 0, 0]), neighbours=blocker, **known)
    )
    assert blocked.status.startswith("infeasible")
    controller = FormationController(GLIDER)
    controller.note_applied(np.array([0.2, 0, 0]))
    u, plan = controller.step(
        0, *args, blocker, known["neighbour_plans"], np.ones(1), known["neighbour_moves"]
    )
    assert controller.stats.evasions == 1 and controller.stats.failures == 0
    assert u[0] == pytest.approx(GLIDER.v_min, abs=1e-6)  # the slowest: the least approach
    assert plan[0, 2] < -0.1  # and it turns away, to starboard


def test_dead_ahead_the_evasion_starts_from_a_turn():
    # exactly dead ahead a straight start is a saddle of the clearance: the controller tries
    # turning starts too
    controller = FormationController(PAPER)
    controller.note_applied(np.array([0.2, 0, 0]))
    u, plan = controller.step(
        0,
        np.array([3.0, 0.0, 0.0]),
        np.array([1.0, 0.0, 0.0]),
        np.tile([0.2, 0, 0], (5, 1)),
        np.array([[0.7, 0.0, 0.0]]),
        STILL,
    )
    assert controller.stats.evasions == 1 and controller.stats.failures == 0
    assert abs(plan[0, 2]) > 0.1  # it turns away


def test_the_first_move_does_not_pass_through_a_neighbour_close_ahead(problems):
    # ending farther from it at full speed than at the slowest, the move would cross it
    _, evasive = problems
    close = np.array([[0.25, 0.05, 0.0]])
    sol = evasive.solve(
        Situation(
            np.array([3.0, 0.0, 0.0]),
            np.array([1.0, 0.0, 0.0]),
            np.tile([0.2, 0, 0], (5, 1)),
            u_last=np.array([0.2, 0, 0]),
            neighbours=close,
            neighbour_trust=np.array([0.0]),
        )
    )
    assert sol.success, sol.status
    along = np.linspace(0.0, 1.0, 101)[:, None] * sol.plan[0, :2]
    assert np.hypot(*(close[0, :2] - along).T).min() > 0.1


def test_a_neighbour_with_a_known_plan_too_close_for_d_still_gets_the_least_approach():
    # no move keeps d from it after the first move: the controller evades on the first move alone
    controller = FormationController(PAPER)
    controller.note_applied(np.array([0.2, 0, 0]))
    too_close = np.array([[0.33, 0.02, 0.0]])
    u, _ = controller.step(
        0,
        np.array([3.0, 0.0, 0.0]),
        np.array([1.0, 0.0, 0.0]),
        np.tile([0.2, 0, 0], (5, 1)),
        too_close,
        STILL,
    )
    assert controller.stats.failures == 0 and controller.stats.evasions == 1
    assert u[0] == pytest.approx(GLIDER.v_min, abs=1e-6)  # the slowest: the least approach


def fly_past_a_stopped_vehicle(controller: FormationController, samples: int = 40):
    """A glider whose slot, 1 unit behind a leader at 0.2, runs through a stopped vehicle."""
    p = GLIDER.horizon
    glider, leader, blocker = np.array([-4.0, 0, 0]), np.zeros(3), np.array([-2.5, 0, 0])
    lead_u, d_ref = np.array([0.2, 0, 0]), np.array([1.0, 0, 0])
    closest, errors = np.inf, []
    for _ in range(samples):
        d = displacement(leader, glider)
        around = np.array([displacement(blocker, glider), d])
        plans = np.stack([np.zeros((p, 3)), np.tile(lead_u, (p, 1))])
        moves = np.stack(
            [np.zeros((2, 3)), np.stack(controller.settings.next_move_range(lead_u, 1))]
        )
        u, _ = controller.step(0, d, d_ref, np.tile(lead_u, (p, 1)), around, plans, None, moves)
        controller.note_applied(u)
        glider, leader = unicycle_step(glider, u), unicycle_step(leader, lead_u)
        closest = min(closest, np.hypot(*(blocker[:2] - glider[:2])))
        errors.append(np.hypot(*(displacement(leader, glider)[:2] - d_ref[:2])))
    return closest, errors


@pytest.mark.parametrize("settings", [PAPER, GLIDER], ids=["paper", "reachable"])
def test_a_glider_goes_round_a_stopped_vehicle_in_its_way(settings):
    controller = FormationController(settings)
    closest, errors = fly_past_a_stopped_vehicle(controller)
    assert closest >= GLIDER.collision_distance - 1e-6
    assert controller.stats.evasions > 0 and controller.stats.failures == 0
    assert len(controller.stats.solve_ms) == controller.stats.solves  # one time per sample
    assert max(errors[-10:]) < 0.15  # and takes its slot behind it


def test_without_evading_the_glider_flies_its_old_plan_into_it():
    # why the evasive problem exists: (22) fails on the way, the fallback holds course
    controller = FormationController(PAPER)
    controller.evasive = None
    closest, _ = fly_past_a_stopped_vehicle(controller)
    assert closest < GLIDER.collision_distance
