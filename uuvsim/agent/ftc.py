"""FTC: formation reconfiguration by the paper's two priority rules (§4.3).

When the vehicle in slot s must be replaced, its substitute is one of the vehicles in s's child
slots, chosen by

1. fewer total followers (all occupied slots below the candidate) means higher priority;
2. on a tie, the smaller pre-assigned sequence number (vehicle index) wins.

The substitute moves up into s, its own slot is filled the same way from its children, and so on
down the tree; the faulty vehicle takes the leaf slot left free at the end, so nobody depends on it.
Every agent runs this same deterministic function on the same information, so the fleet agrees on
the new assignment without a central coordinator.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass

from uuvsim.formation import Assignment, FormationTree, slot_of


@dataclass(frozen=True)
class FtcEvent:
    """A reconfiguration decided by FTC on one agent."""

    k: int
    vehicle: int  # the faulty vehicle that was replaced
    kind: str  # "vehicle" or "communication"
    assignment: tuple[tuple[int, int | None], ...]  # slot -> vehicle after the change


@dataclass(frozen=True)
class DropEvent:
    """An escaped vehicle dropped from the hierarchy graph."""

    k: int
    vehicle: int


def occupied_descendants(tree: FormationTree, assignment: Assignment, slot: int) -> int:
    """Number of vehicles in the slots below ``slot`` (its total followers)."""
    return sum(1 for s in tree.descendants(slot) if assignment.get(s) is not None)


def substitute_slot(
    tree: FormationTree, assignment: Assignment, slot: int, excluded: Collection[int] = ()
) -> int | None:
    """The child slot of ``slot`` whose vehicle replaces it, or None if no child can.

    Vehicles in ``excluded`` (for example other faulty vehicles) are not candidates.
    """
    candidates = [
        c
        for c in tree.children(slot)
        if assignment.get(c) is not None and assignment[c] not in excluded
    ]
    if not candidates:
        return None
    return min(candidates, key=lambda c: (occupied_descendants(tree, assignment, c), assignment[c]))


def reassign(
    tree: FormationTree, assignment: Assignment, faulty: int, excluded: Collection[int] = ()
) -> dict[int, int | None]:
    """New assignment after removing ``faulty`` from its slot by the two priority rules.

    Parameters
    ----------
    tree : FormationTree
        The formation shape.
    assignment : mapping
        Current slot -> vehicle (1-based) or None.
    faulty : int
        The vehicle to replace.
    excluded : collection of int
        Vehicles that may not be promoted (other vehicles in fault).

    Returns
    -------
    dict
        The new slot -> vehicle assignment; the faulty vehicle ends in the freed leaf slot. If the
        faulty vehicle has no eligible child the assignment is returned unchanged.

    Examples
    --------
    The paper's f2: V1 leads the wedge and fails; V2 and V3 tie on rule 1, rule 2 picks V2.

    >>> from uuvsim.formation import Slot
    >>> tree = FormationTree([Slot(1, 0, (0, 0, 0)), Slot(2, 1, (-1, 1, 0)),
    ...     Slot(3, 1, (-1, -1, 0)), Slot(4, 2, (-1, 1, 0)), Slot(5, 3, (-1, -1, 0))])
    >>> reassign(tree, {1: 1, 2: 2, 3: 3, 4: 4, 5: 5}, faulty=1)
    {1: 2, 2: 4, 3: 3, 4: 1, 5: 5}
    """
    new = dict(assignment)
    slot = slot_of(new, faulty)
    if slot is None:
        return new
    excluded = set(excluded) | {faulty}
    while (child := substitute_slot(tree, new, slot, excluded)) is not None:
        new[slot] = new[child]
        slot = child
    new[slot] = faulty
    return new


def faults_due(k: int, newly_silent, vehicle_faults: dict, p: int) -> list[tuple[int, str]]:
    """The faults FTC acts on at ``k``: the newly silent, and vehicle faults ``p`` samples old.

    Each vehicle fault taken is marked handled, so that it is acted on once.
    """
    due = [(j, "communication") for j in newly_silent]
    for j, view in vehicle_faults.items():
        if not view.handled and k >= view.since + p:
            view.handled = True
            due.append((j, "vehicle"))
    return due


def reconfigure(
    k: int, tree: FormationTree, assignment: Assignment, due, in_fault: set[int]
) -> tuple[Assignment, list[FtcEvent]]:
    """Reassign each vehicle of ``due`` in vehicle order, the other faulty ones excluded."""
    events = []
    for j, kind in sorted(due):
        new = reassign(tree, assignment, j, excluded=in_fault - {j})
        if new != assignment:
            assignment = new
            events.append(FtcEvent(k, j, kind, tuple(sorted(new.items()))))
    return assignment, events


def drop_escaped(
    k: int, assignment: Assignment, escaped_clear, dropped: set[int]
) -> tuple[Assignment, list[DropEvent]]:
    """Drop from the graph each escaped vehicle now clear of everyone (``dropped`` grows)."""
    assignment, events = dict(assignment), []
    for j in escaped_clear:
        if j not in dropped:
            dropped.add(j)
            slot = slot_of(assignment, j)
            if slot is not None:
                assignment[slot] = None
            events.append(DropEvent(k, j))
    return assignment, events
