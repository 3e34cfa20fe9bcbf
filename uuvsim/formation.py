"""The formation as slots in a rooted tree, and the graph matrices of the paper (A, C, Dx, Dy, Dθ).

The formation *shape* is a tree of slots; each slot has a parent slot (0 is the virtual vehicle V0)
and a desired offset in its parent's body frame (x forward, y left). Vehicles are *assigned* to
slots; reconfiguration (see :mod:`uuvsim.agent.ftc`) changes the assignment, never the shape.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

VIRTUAL_LEADER = 0  #: parent id of the root slot: the virtual vehicle V0


@dataclass(frozen=True)
class Slot:
    """One position of the formation shape.

    Parameters
    ----------
    id : int
        Slot number (positive).
    parent : int
        Parent slot, or ``VIRTUAL_LEADER`` (0) for the root, which tracks V0.
    offset : tuple of float
        Desired (x, y, theta) of this slot in the parent's body frame, formation units.
    """

    id: int
    parent: int
    offset: tuple[float, float, float]


class FormationTree:
    """The formation shape: slots in a rooted tree.

    Parameters
    ----------
    slots : iterable of Slot
        Exactly one slot must have parent 0; every other parent must be a slot; no cycles.

    Examples
    --------
    >>> tree = FormationTree([Slot(1, 0, (0, 0, 0)), Slot(2, 1, (-1, 1, 0))])
    >>> tree.children(1)
    [2]
    """

    def __init__(self, slots):
        self.slots: dict[int, Slot] = {s.id: s for s in slots}
        roots = [s.id for s in self.slots.values() if s.parent == VIRTUAL_LEADER]
        if len(roots) != 1:
            raise ValueError(f"expected exactly one root slot (parent 0), found {len(roots)}")
        self.root = roots[0]
        self._children: dict[int, list[int]] = {sid: [] for sid in self.slots}
        for s in self.slots.values():
            if s.parent != VIRTUAL_LEADER:
                if s.parent not in self.slots:
                    raise ValueError(f"slot {s.id} has unknown parent slot {s.parent}")
                self._children[s.parent].append(s.id)
        for lst in self._children.values():
            lst.sort()
        reached = self.descendants(self.root) | {self.root}
        if len(reached) != len(self.slots):
            cyclic = sorted(set(self.slots) - reached)
            raise ValueError(f"slots {cyclic} are not reachable from the root (a cycle)")

    @property
    def ids(self) -> list[int]:
        """Slot ids in ascending order."""
        return sorted(self.slots)

    def parent(self, slot: int) -> int:
        """Parent slot of ``slot`` (0 for the root)."""
        return self.slots[slot].parent

    def children(self, slot: int) -> list[int]:
        """Child slots of ``slot``, ascending."""
        return list(self._children[slot])

    def descendants(self, slot: int) -> set[int]:
        """All slots below ``slot``."""
        out: set[int] = set()
        stack = list(self._children[slot])
        while stack:
            s = stack.pop()
            if s in out:
                continue
            out.add(s)
            stack.extend(self._children[s])
        return out

    def level(self, slot: int) -> int:
        """Links from the root slot down to ``slot`` (0 for the root)."""
        level = 0
        while self.slots[slot].parent != VIRTUAL_LEADER:
            slot, level = self.slots[slot].parent, level + 1
        return level

    def offset(self, slot: int) -> np.ndarray:
        """Desired (x, y, theta) of ``slot`` in its parent's frame."""
        return np.array(self.slots[slot].offset, dtype=float)

    def positions(self) -> dict[int, np.ndarray]:
        """Every slot's pose (x, y, theta) in the root slot's frame, its offsets composed."""
        pose = {self.root: np.zeros(3)}
        order = [self.root]
        while order:
            s = order.pop(0)
            for c in self.children(s):
                p, off = pose[s], self.offset(c)
                cth, sth = np.cos(p[2]), np.sin(p[2])
                pose[c] = p + np.array(
                    [cth * off[0] - sth * off[1], sth * off[0] + cth * off[1], off[2]]
                )
                order.append(c)
        return pose

    def scaled(self, factor: float) -> FormationTree:
        """The same shape with every offset's position scaled by ``factor`` (a TASK change)."""
        return FormationTree(
            Slot(s.id, s.parent, (s.offset[0] * factor, s.offset[1] * factor, s.offset[2]))
            for s in self.slots.values()
        )


Assignment = Mapping[int, int | None]
"""Slot id -> vehicle index (1-based), or None for an empty slot."""


def slot_of(assignment: Assignment, vehicle: int) -> int | None:
    """Slot held by ``vehicle``, or None."""
    for slot, v in assignment.items():
        if v == vehicle:
            return slot
    return None


@dataclass(frozen=True)
class GraphMatrices:
    """The hierarchy graph of the paper as matrices, rows and columns in vehicle order V1…VN.

    A[i][j] = 1 when Vi leads Vj; C has one column per edge (edges ordered by the follower's slot),
    +1 at the leader's row and -1 at the follower's; Dx, Dy, Dθ hold the follower's slot offset in
    the leader's frame at [leader][follower].
    """

    A: np.ndarray
    C: np.ndarray
    Dx: np.ndarray
    Dy: np.ndarray
    Dtheta: np.ndarray

    def as_lists(self) -> dict[str, list]:
        """The matrices as nested lists of ints or floats (for JSON)."""

        def tidy(m):
            return [[int(x) if float(x).is_integer() else float(x) for x in row] for row in m]

        return {name: tidy(getattr(self, name)) for name in ("A", "C", "Dx", "Dy", "Dtheta")}


def graph_matrices(tree: FormationTree, assignment: Assignment, n_vehicles: int) -> GraphMatrices:
    """Compute A, C, Dx, Dy and Dθ for ``assignment`` of vehicles 1..n to the slots of ``tree``."""
    n = n_vehicles
    A = np.zeros((n, n))
    Dx, Dy, Dth = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
    edges = []
    for slot in tree.ids:
        follower = assignment.get(slot)
        parent = tree.parent(slot)
        if follower is None or parent == VIRTUAL_LEADER:
            continue
        leader = assignment.get(parent)
        if leader is None:
            continue
        i, j = leader - 1, follower - 1
        A[i, j] = 1
        Dx[i, j], Dy[i, j], Dth[i, j] = tree.offset(slot)
        edges.append((i, j))
    C = np.zeros((n, len(edges)))
    for col, (i, j) in enumerate(edges):
        C[i, col], C[j, col] = 1, -1
    return GraphMatrices(A, C, Dx, Dy, Dth)


def effective_leader(
    tree: FormationTree, assignment: Assignment, vehicle: int
) -> tuple[int, np.ndarray] | None:
    """The vehicle that ``vehicle`` follows and its slot's offset in that leader's frame.

    Normally the vehicle in the parent slot; if that slot is empty (its vehicle escaped) the
    nearest occupied ancestor, with the offsets composed along the way. Returns
    ``(VIRTUAL_LEADER, offset)`` for the root, and None if ``vehicle`` has no slot.
    """
    slot = slot_of(assignment, vehicle)
    if slot is None:
        return None
    offset = tree.offset(slot)
    parent = tree.parent(slot)
    while parent != VIRTUAL_LEADER and assignment.get(parent) is None:
        po = tree.offset(parent)
        c, s = np.cos(po[2]), np.sin(po[2])
        offset = po + np.array(
            [c * offset[0] - s * offset[1], s * offset[0] + c * offset[1], offset[2]]
        )
        parent = tree.parent(parent)
    leader = VIRTUAL_LEADER if parent == VIRTUAL_LEADER else assignment[parent]
    return leader, offset


def desired_displacement(offset: np.ndarray) -> np.ndarray:
    """d̄: the leader seen from a follower whose slot is at ``offset`` (x, y, theta) from it.

    The follower sits at (ox, oy) with heading oθ in the leader's frame, so
    d̄ = T(oθ)·(−ox, −oy, −oθ); with oθ = 0 simply the negative offset.
    """
    ox, oy, oth = offset
    c, s = np.cos(oth), np.sin(oth)
    return np.array([-(c * ox + s * oy), -(-s * ox + c * oy), -oth])
