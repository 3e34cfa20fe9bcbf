import numpy as np
import pytest

from uuvsim.agent.ftc import reassign
from uuvsim.formation import FormationTree, Slot, effective_leader, graph_matrices

WEDGE = [
    Slot(1, 0, (0, 0, 0)),
    Slot(2, 1, (-1, 1, 0)),
    Slot(3, 1, (-1, -1, 0)),
    Slot(4, 2, (-1, 1, 0)),
    Slot(5, 3, (-1, -1, 0)),
]

# the paper's (24) and (25), with (24b) Dx[3][5] read as -1 (the slot offset it encodes)
AFTER_F2 = {
    "A": [[0, 0, 0, 0, 0], [0, 0, 1, 1, 0], [0, 0, 0, 0, 1], [1, 0, 0, 0, 0], [0, 0, 0, 0, 0]],
    "C": [[0, 0, -1, 0], [1, 1, 0, 0], [0, -1, 0, 1], [-1, 0, 1, 0], [0, 0, 0, -1]],
    "Dx": [[0, 0, 0, 0, 0], [0, 0, -1, -1, 0], [0, 0, 0, 0, -1], [-1, 0, 0, 0, 0], [0, 0, 0, 0, 0]],
    "Dy": [[0, 0, 0, 0, 0], [0, 0, -1, 1, 0], [0, 0, 0, 0, -1], [1, 0, 0, 0, 0], [0, 0, 0, 0, 0]],
}
AFTER_F3 = {
    "A": [[0, 0, 0, 0, 0], [0, 0, 0, 1, 1], [0, 0, 0, 0, 0], [1, 0, 0, 0, 0], [0, 0, 1, 0, 0]],
    "C": [[0, 0, -1, 0], [1, 1, 0, 0], [0, 0, 0, -1], [-1, 0, 1, 0], [0, -1, 0, 1]],
    "Dx": [[0, 0, 0, 0, 0], [0, 0, 0, -1, -1], [0, 0, 0, 0, 0], [-1, 0, 0, 0, 0], [0, 0, -1, 0, 0]],
    "Dy": [[0, 0, 0, 0, 0], [0, 0, 0, 1, -1], [0, 0, 0, 0, 0], [1, 0, 0, 0, 0], [0, 0, -1, 0, 0]],
}


def test_paper_matrices_after_f2_and_f3():
    tree = FormationTree(WEDGE)
    slots = {1: 1, 2: 2, 3: 3, 4: 4, 5: 5}
    after_f2 = reassign(tree, slots, faulty=1)
    assert after_f2 == {1: 2, 2: 4, 3: 3, 4: 1, 5: 5}
    got = graph_matrices(tree, after_f2, 5).as_lists()
    for name, expected in AFTER_F2.items():
        assert got[name] == expected, name
    after_f3 = reassign(tree, after_f2, faulty=3, excluded={1})
    assert after_f3 == {1: 2, 2: 4, 3: 5, 4: 1, 5: 3}
    got = graph_matrices(tree, after_f3, 5).as_lists()
    for name, expected in AFTER_F3.items():
        assert got[name] == expected, name
    assert np.all(graph_matrices(tree, after_f3, 5).Dtheta == 0)


def test_initial_wedge_matrices():
    tree = FormationTree(WEDGE)
    mats = graph_matrices(tree, {s: s for s in range(1, 6)}, 5)
    assert mats.A[0, 1] == mats.A[0, 2] == mats.A[1, 3] == mats.A[2, 4] == 1
    assert mats.A.sum() == 4
    assert mats.C.shape == (5, 4)
    assert np.all(mats.C.sum(axis=0) == 0)


def seven_vehicle_tree():
    # slot 2 has a subtree of three followers (4, 5, 7), slot 3 one follower (6)
    return FormationTree(
        [
            Slot(1, 0, (0, 0, 0)),
            Slot(2, 1, (-1, 1, 0)),
            Slot(3, 1, (-1, -1, 0)),
            Slot(4, 2, (-1, 1, 0)),
            Slot(5, 2, (-1, -1, 0)),
            Slot(6, 3, (-1, -1, 0)),
            Slot(7, 4, (-1, 1, 0)),
        ]
    )


def test_rule_one_prefers_the_smaller_subtree_over_the_smaller_index():
    tree = seven_vehicle_tree()
    slots = {s: s for s in range(1, 8)}
    new = reassign(tree, slots, faulty=1)
    # V3 (one follower) beats V2 (three followers) although V2 has the smaller index
    assert new[1] == 3
    assert new[3] == 6  # V6 moves up into slot 3
    assert new[6] == 1  # the faulty vehicle ends in the freed leaf
    assert sorted(v for v in new.values()) == list(range(1, 8))


def test_rule_two_breaks_ties_by_sequence_number():
    tree = seven_vehicle_tree()
    slots = {1: 1, 2: 2, 3: 3, 4: 5, 5: 4, 6: 6, 7: 7}  # V4 and V5 swapped
    new = reassign(tree, slots, faulty=2)
    # slot 2's children: slot 4 (V5, one follower V7) and slot 5 (V4, none) -> rule 1 picks V4
    assert new[2] == 4
    assert new[5] == 2
    tie = reassign(FormationTree(WEDGE), {s: s for s in range(1, 6)}, faulty=1)
    assert tie[1] == 2  # V2 and V3 both have one follower: the smaller index wins


def test_excluded_vehicles_are_not_promoted_and_leaf_faults_change_nothing():
    tree = FormationTree(WEDGE)
    slots = {s: s for s in range(1, 6)}
    new = reassign(tree, slots, faulty=1, excluded={2})
    assert new[1] == 3
    assert reassign(tree, slots, faulty=5) == slots


def test_tree_rejects_cycles_and_two_roots():
    with pytest.raises(ValueError, match="not reachable"):
        FormationTree([Slot(1, 0, (0, 0, 0)), Slot(2, 3, (0, 0, 0)), Slot(3, 2, (0, 0, 0))])
    with pytest.raises(ValueError, match="exactly one root"):
        FormationTree([Slot(1, 0, (0, 0, 0)), Slot(2, 0, (0, 0, 0))])


def test_effective_leader_skips_an_empty_parent_slot():
    tree = FormationTree(WEDGE)
    leader, offset = effective_leader(tree, {1: 1, 2: None, 3: 3, 4: 4, 5: 5}, 4)
    assert leader == 1
    np.testing.assert_allclose(offset, [-2, 2, 0])
