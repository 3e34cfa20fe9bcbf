"""The ND-MPC problem of one agent (controllers/ndmpc.py)."""

import dataclasses

import numpy as np
import pytest

from controllers.ndmpc import NdmpcProblem, NdmpcSettings, Situation, slot_control
from uuvsim.kinematics import formation_step


@pytest.fixture(scope="module")
def settings():
    return NdmpcSettings(
        horizon=5,
        v_min=0.0,
        v_max=0.5,
        s_min=0.0,
        s_max=0.0,
        w_max=np.pi / 3,
        dv_max=0.35,
        ds_max=0.0,
        dw_max=2 * np.pi / 9,
        rho_x=10,
        rho_y=10,
        rho_theta=0.5,
        mu=0.4,
        sigma=1,
        eta=1,
        collision_distance=0.5,
        stability="off",
    )


def test_follower_behind_its_slot_speeds_up_within_bounds(settings):
    mpc = NdmpcProblem(settings)
    d_ref = np.array([1.0, -1.0, 0.0])
    leader = np.tile([0.2, 0.0, 0.0], (5, 1))
    sol = mpc.solve(
        Situation(np.array([2.0, -1.0, 0.0]), d_ref, leader, u_last=np.array([0.2, 0, 0]))
    )
    assert sol.success
    assert sol.plan[0, 0] > 0.2  # it catches up
    assert np.all(sol.plan >= settings.lower - 1e-8) and np.all(sol.plan <= settings.upper + 1e-8)
    steps = np.abs(np.diff(np.vstack([[0.2, 0, 0], sol.plan]), axis=0))
    assert np.all(steps <= settings.max_increment + 1e-8)
    # the prediction ends closer to the slot than it started
    err = np.linalg.norm(sol.prediction[:, :2] - d_ref[:2], axis=1)
    assert err[-1] < err[0]


def test_a_vehicle_ahead_of_its_slot_brakes_no_faster_than_its_braking_bound(settings):
    # a glider's speed decays slower than its pump can raise it: dv_brake < dv_max
    braking = dataclasses.replace(settings, v_min=0.1, dv_max=0.3, dv_brake=0.1)
    mpc = NdmpcProblem(braking)
    d_ref = np.array([1.0, 0.0, 0.0])
    ahead = np.array([0.2, 0.0, 0.0])  # 0.8 units ahead of its slot, at 0.45
    sol = mpc.solve(
        Situation(ahead, d_ref, np.tile([0.2, 0.0, 0.0], (5, 1)), u_last=np.array([0.45, 0, 0]))
    )
    assert sol.success
    steps = np.diff(np.concatenate([[0.45], sol.plan[:, 0]]))
    assert steps.min() == pytest.approx(-0.1, abs=1e-6)  # it brakes as hard as it may ...
    assert np.all(steps >= -0.1 - 1e-8)  # ... and no harder
    assert sol.plan[-1, 0] < 0.2
    lo, hi = braking.next_move_range(np.array([0.45, 0.0, 0.0]), age=2)
    assert lo[0] == pytest.approx(0.25) and hi[0] == pytest.approx(0.5)


def test_22_as_printed_keeps_the_safety_distance_from_where_the_neighbour_is(settings):
    mpc = NdmpcProblem(dataclasses.replace(settings, collision="paper"))
    # a stopped vehicle dead ahead at 1.3; going straight at full speed would come within 0.8
    blocker = np.array([[1.3, 0.0, 0.0]])
    sol = mpc.solve(
        Situation(
            np.array([3.0, 0.0, 0.0]),
            np.zeros(3),
            np.zeros((5, 3)),
            u_last=np.array([0.3, 0, 0]),
            neighbours=blocker,
        )
    )
    assert sol.success
    after = np.hypot(*(blocker[0, :2] - sol.plan[0, :2]))
    assert after >= settings.safety_distance - 1e-6


@pytest.mark.parametrize("seed", range(6))
def test_the_first_move_keeps_clear_of_all_the_neighbour_can_do_all_along(settings, seed):
    # the "reachable" constraint checks a few points of the neighbours' moves, inflated by
    # their spacing: between them, at every fraction of both moves and for every speed the
    # neighbour may take, the distance must still be the keep distance
    rng = np.random.default_rng(seed)
    mpc = NdmpcProblem(settings)
    u_last = np.array([rng.uniform(0, 0.5), 0.0, rng.uniform(-0.5, 0.5)])
    nb = np.column_stack(
        [rng.uniform(-1.2, 1.2, 3), rng.uniform(-1.2, 1.2, 3), rng.uniform(-3, 3, 3)]
    )
    nb = nb[np.hypot(nb[:, 0], nb[:, 1]) > 1.0]  # clear of it now: the clamp does not bind
    moves = np.array([settings.next_move_range(rng.uniform(0, 0.5, 3) * [1, 0, 1], 1)] * len(nb))
    sol = mpc.solve(
        Situation(
            np.array([2.5, 0.5, 0.0]),
            np.zeros(3),
            np.tile([0.2, 0.0, 0.0], (5, 1)),
            u_last=u_last,
            neighbours=nb,
            neighbour_moves=moves,
            neighbour_plans=np.zeros((len(nb), 5, 3)),
        )
    )
    assert sol.success, sol.status
    own = sol.plan[0, :2]
    for pose, (lo, hi) in zip(nb, moves, strict=True):
        heading = np.array([np.cos(pose[2]), np.sin(pose[2])])
        for v in np.linspace(lo[0], hi[0], 41):
            for a in np.linspace(0.0, 1.0, 41):
                gap = np.hypot(*(pose[:2] + a * v * heading - a * own))
                assert gap >= settings.keep_distance - 1e-6


def test_a_follower_holds_a_slot_its_safety_distance_would_forbid(settings):
    # a follower a spacing of 1.1 behind a leader moving at 0.2 (the slot spacing the
    # "reachable" constraint allows is d + margin + v_max = 1.01): with (22) as printed the
    # first move may not come within d + sqrt(2) v_max = 1.21 of where the leader is, so it
    # falls back; keeping clear of where the leader can be, it keeps up
    assert (
        settings.slot_spacing < 1.1 < dataclasses.replace(settings, collision="paper").slot_spacing
    )
    behind = np.array([1.1, 0.0, 0.0])
    leader = np.tile([0.2, 0.0, 0.0], (5, 1))
    moves = np.array([settings.next_move_range(np.array([0.2, 0.0, 0.0]), 1)])
    for collision, keeps_up in (("paper", False), ("reachable", True)):
        mpc = NdmpcProblem(dataclasses.replace(settings, collision=collision))
        sol = mpc.solve(
            Situation(
                behind,
                behind,
                leader,
                u_last=np.array([0.2, 0.0, 0.0]),
                neighbours=behind[None],
                neighbour_plans=leader[None],
                neighbour_moves=moves,
            )
        )
        assert sol.success
        assert (sol.plan[0, 0] > 0.15) == keeps_up, collision


def test_stability_bound_is_the_stage_cost_when_predictions_came_true(settings):
    hard = NdmpcProblem(dataclasses.replace(settings, stability="hard"))
    d_ref = np.array([1.0, -1.0, 0.0])
    leader = np.tile([0.2, 0.0, 0.0], (5, 1))
    d0 = np.array([1.5, -1.2, 0.1])
    first = hard.solve(Situation(d0, d_ref, leader))
    d1 = first.prediction[1]  # the world did what was predicted
    u0 = first.plan[0]
    r = hard.stability_bound(d1, d_ref, u0, np.zeros(3), first.plan, first.prediction, leader)
    effort = u0 - slot_control(leader[0], d_ref)  # the leader flies straight on: its plan's first
    stage = hard.displacement_cost(d1, d_ref) + 0.4 * effort @ effort + 1.0 * u0 @ u0
    assert r == pytest.approx(stage, rel=1e-9)
    # and the shifted plan's tail meets (20) at that bound, so the hard problem is feasible
    assert hard.min_terminal_stage(d1, d_ref, leader, first.plan) <= r
    second = hard.solve(Situation(d1, d_ref, leader, prev_plan=first.plan, u_last=u0, r_k=r))
    assert second.success
    assert hard.terminal_stage(second.plan, d1, d_ref, leader, first.plan) <= r + 1e-6


def test_a_first_move_that_cannot_keep_22_is_reported_infeasible_without_a_solve(settings):
    # v_min > 0: every admissible first move brings a neighbour dead ahead closer, so (22) cannot
    # hold. That is known from the bounds alone; the solve says so at once instead of spending
    # an IPOPT rescue to find it out. A neighbour abeam leaves it feasible.
    moving = dataclasses.replace(settings, v_min=0.1, collision="paper")
    mpc = NdmpcProblem(moving)
    args = (np.array([3.0, 0.0, 0.0]), np.zeros(3), np.tile([0.3, 0.0, 0.0], (5, 1)))
    ahead, abeam = np.array([[0.7, 0.0, 0.0]]), np.array([[0.0, 0.7, 0.0]])
    assert np.hypot(*ahead[0, :2]) < moving.safety_distance
    blocked = mpc.solve(Situation(*args, u_last=np.array([0.2, 0, 0]), neighbours=ahead))
    assert not blocked.success and blocked.status.startswith("infeasible")
    assert blocked.solve_ms < 5.0  # the check's time, no solver's
    free = mpc.solve(Situation(*args, u_last=np.array([0.2, 0, 0]), neighbours=abeam))
    assert free.success, free.status
    assert np.hypot(*(abeam[0, :2] - free.plan[0, :2])) >= 0.7 - 1e-6


def test_the_prediction_and_its_cost_are_the_models_to_the_bit(settings):
    # predict() and displacement_cost() are written out on floats for speed: they must stay
    # the formation model (3)-(4) and the stage cost (18) exactly
    from uuvsim.kinematics import formation_step

    problem = NdmpcProblem(settings)
    rng = np.random.default_rng(3)
    for _ in range(200):
        d, d_ref = rng.normal(size=3) * 2, rng.normal(size=3)
        plan, lead = rng.normal(size=(5, 3)) * 0.3, rng.normal(size=(5, 3)) * 0.3
        expected = [d]
        for h in range(5):
            expected.append(formation_step(expected[-1], plan[h], lead[h]))
        assert np.array_equal(problem.predict(d, plan, lead), np.array(expected))
        e = d - d_ref
        cost = 10 * e[0] ** 2 + 10 * e[1] ** 2 + 0.5 * np.sin(e[2] / 2) ** 2
        assert problem.displacement_cost(d, d_ref) == float(cost)


@pytest.mark.parametrize("d_ref", [(-1.0, 1.0, 0.0), (0.0, 1.4, 0.0), (-1.4, 0.0, 0.3)])
def test_the_slot_control_holds_the_slot(d_ref):
    # the control the "slot" effort is measured from keeps d = d_ref over the step, eq. (3)-(4)
    rng = np.random.default_rng(3)
    for _ in range(20):
        leader = rng.uniform([0.0, -0.1, -0.5], [0.5, 0.1, 0.5])
        d = np.array(d_ref)
        np.testing.assert_allclose(
            formation_step(d, slot_control(leader, d), leader), d, atol=1e-12
        )


def test_a_follower_on_its_slot_beside_a_turning_leader_stays_there_with_the_slot_effort(settings):
    # (19) as printed pulls every control towards zero: a follower on its slot beside a leader
    # turning towards it, which must fly faster than the leader, plans to fall behind
    d_ref = np.array([0.0, 1.4, 0.0])  # the leader 1.4 to its left
    leader = np.tile([0.2, 0.0, 0.05], (5, 1))
    held = NdmpcProblem(dataclasses.replace(settings, effort="slot"))
    printed = NdmpcProblem(dataclasses.replace(settings, effort="absolute"))
    u_slot = slot_control(leader[0], d_ref) * [1.0, 0.0, 1.0]  # no sway (second order here)
    lag = {}
    for name, mpc in (("slot", held), ("absolute", printed)):
        sol = mpc.solve(Situation(d_ref.copy(), d_ref, leader, u_last=u_slot))
        assert sol.success
        lag[name] = np.linalg.norm(sol.prediction[-1, :2] - d_ref[:2])
    # over the horizon: 0.019 units behind with (19) as printed, 0.002 (its sway is barred)
    assert lag["absolute"] > 0.01
    assert lag["slot"] < 0.2 * lag["absolute"]
