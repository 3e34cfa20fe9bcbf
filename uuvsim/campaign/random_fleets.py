"""Random fleets for campaigns: a formation tree, its vehicles and their start, drawn from a seed.

A SPEC is ``A:B`` (the fleet size range) optionally followed by ``KEY=VALUE`` items::

    5:12
    5:12,children=2,depth=3,jitter=0.2

``children`` (default 3) and ``depth`` (default 4) bound the tree: at most that many followers per
slot, and at most that many links from the root slot to a leaf. ``jitter`` (formation units,
default 0.3) scatters the initial positions about the slots; headings are scattered by up to
``heading_deg`` (default 60) about V0's.

Each case draws a *shape* and then the slots on it (positions in the root slot's frame, x
forward, y left, ``s`` the spacing, at least the safety distance of (22)):

- ``wedge``: the paper's V, filled (rank r holds slots 2 s/√2 apart, s/√2 behind the rank ahead);
- ``line``: ranks abreast, ``s`` apart, ``s`` behind each other;
- ``column``: up to three files ``s`` apart, ``s`` between ranks;
- ``echelon``: diagonals to one side;
- ``tree``: each slot placed behind or beside a random earlier slot at a random angle and range
  (asymmetric trees).

A slot's parent is the nearest slot ahead of it (or beside it, nearer the root) that still has
room for a follower; the formation is kept only if every pair of slots is at least the safety
distance apart and if, flying V0's whole path, every slot moves within the speed bounds with a
margin (:data:`SPEED_MARGIN` of the envelope on either side): a wide formation on an 'S' asks for
more than v_max outside the turn and less than v_min inside it. Vehicle *i* starts in slot *i*
(slots are numbered root first, rank by rank), so priority rule 2 follows the slot order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from uuvsim.errors import UserError

SHAPES = ("wedge", "line", "column", "echelon", "tree")
SPEED_MARGIN = 0.05  #: fraction of (v_max - v_min) every slot keeps from either speed bound
ATTEMPTS = 200  #: draws of a formation before the spec is declared unsatisfiable
SPACING_RANGE = (1.0, 1.4)  #: lattice spacing, in safety distances


@dataclass(frozen=True)
class RandomFleetSpec:
    """How random fleets are drawn (see the module docstring)."""

    vehicles: tuple[int, int]
    children: int = 3
    depth: int = 4
    jitter: float = 0.3
    heading_deg: float = 60.0


def parse_fleet_spec(text: str) -> RandomFleetSpec:
    """Read a SPEC string; errors name the item and what was expected."""
    items = [part.strip() for part in text.split(",") if part.strip()]
    if not items:
        raise UserError("--random-fleets: expected A:B, the range of fleet sizes")
    try:
        lo, hi = (int(v) for v in items[0].split(":")) if ":" in items[0] else (int(items[0]),) * 2
    except ValueError:
        raise UserError(
            f"--random-fleets: {items[0]!r}: expected A:B with 2 <= A <= B vehicles"
        ) from None
    if not 2 <= lo <= hi:
        raise UserError(f"--random-fleets: {items[0]!r}: expected A:B with 2 <= A <= B vehicles")
    known = {f.name: f for f in fields(RandomFleetSpec) if f.name != "vehicles"}
    values: dict = {}
    for item in items[1:]:
        key, sep, raw = (p.strip() for p in item.partition("="))
        if not sep or key not in known:
            raise UserError(
                f"--random-fleets: {item!r}: expected KEY=VALUE with KEY one of {', '.join(known)}"
            )
        try:
            if key in ("children", "depth"):
                values[key] = int(raw)
                if values[key] < 1:
                    raise ValueError
            else:
                values[key] = float(raw)
                if not math.isfinite(values[key]) or values[key] < 0:
                    raise ValueError
        except ValueError:
            expected = "an integer >= 1" if key in ("children", "depth") else "a number >= 0"
            raise UserError(f"--random-fleets: {key}={raw}: expected {expected}") from None
    spec = RandomFleetSpec((lo, hi), **values)
    if capacity(spec.children, spec.depth) < hi:
        raise UserError(
            f"--random-fleets: {hi} vehicles do not fit a tree of {spec.children} followers per "
            f"slot and depth {spec.depth}"
        )
    return spec


def capacity(children: int, depth: int) -> int:
    """The most slots a tree of ``children`` per slot and ``depth`` levels below the root holds."""
    return sum(children**level for level in range(depth + 1))


@dataclass(frozen=True)
class FleetBounds:
    """What a drawn formation must respect, from the base scenario."""

    safety_distance: float  #: (22)'s d + sqrt(2) max speed: the closest two slots may be
    v_min: float
    v_max: float
    path: np.ndarray  #: (samples + 1, 3) V0's poses over the mission
    start: tuple[float, float, float]  #: V0's initial configuration


def bounds_of(scenario) -> FleetBounds:
    """The :class:`FleetBounds` of a validated base scenario."""
    from controllers.ndmpc import NdmpcSettings
    from uuvsim.supervisor.mission import VirtualLeader

    settings = NdmpcSettings.from_scenario(scenario.mpc)
    v0 = VirtualLeader.from_scenario(scenario.mission, settings.horizon)
    path = np.array([v0.pose(k) for k in range(scenario.mission.samples + 1)])
    return FleetBounds(
        settings.safety_distance,
        settings.v_min,
        settings.v_max,
        path,
        tuple(float(v) for v in scenario.mission.v0.start),
    )


def generate_fleet(spec: RandomFleetSpec, bounds: FleetBounds, seed: int) -> dict:
    """Draw the formation and vehicles of one case.

    Parameters
    ----------
    spec : RandomFleetSpec
        Sizes and limits of the tree.
    bounds : FleetBounds
        The base scenario's safety distance, speed bounds and V0's path.
    seed : int
        The case's seed: the same seed gives the same fleet.

    Returns
    -------
    dict
        ``{"shape", "slots", "vehicles"}``: ``slots`` in the scenario's ``formation.slots`` form
        and ``vehicles`` in its ``[[vehicles]]`` form (name, initial pose, slot).

    Examples
    --------
    >>> import numpy as np
    >>> line = np.column_stack([np.zeros(61), 0.2 * np.arange(61), np.full(61, np.pi / 2)])
    >>> b = FleetBounds(1.0, 0.0, 0.5, line, (0.0, 0.0, np.pi / 2))
    >>> fleet = generate_fleet(RandomFleetSpec((5, 5)), b, seed=1)
    >>> len(fleet["slots"]), fleet["slots"][0]["parent"]
    (5, 0)
    """
    rng = np.random.default_rng([seed, 13])  # 13: this module's stream
    n = int(rng.integers(spec.vehicles[0], spec.vehicles[1] + 1))
    for _ in range(ATTEMPTS):
        shape = SHAPES[int(rng.integers(len(SHAPES)))]
        spacing = bounds.safety_distance * rng.uniform(*SPACING_RANGE)
        positions = _positions(shape, n, spacing, rng, bounds)
        if positions is None:
            continue
        parents = _parents(positions, spec.children, spec.depth)
        if parents is None or not _flyable(positions, bounds):
            continue
        slots = [
            {
                "id": i + 1,
                "parent": 0 if p is None else p + 1,
                "offset": _rounded(positions[i] - (0.0 if p is None else positions[p])),
            }
            for i, p in enumerate(parents)
        ]
        return {"shape": shape, "slots": slots, "vehicles": _vehicles(positions, spec, bounds, rng)}
    raise UserError(
        f"--random-fleets: no formation of {n} vehicles fits depth {spec.depth}, "
        f"{spec.children} followers per slot and the speed bounds along V0's path "
        f"(seed {seed}); allow a greater depth or fewer vehicles"
    )


def _rounded(offset: np.ndarray) -> list[float]:
    # offsets written to three decimals, as a user would; the checks below use the same values
    return [round(float(v), 3) for v in offset]


def _positions(shape, n, s, rng, bounds) -> np.ndarray | None:
    """Slot positions in the root's frame (root first, then rank by rank), or None."""
    if shape == "tree":
        return _tree_positions(n, s, rng, bounds)
    if shape == "wedge":
        h = s / math.sqrt(2.0)
        cells = [(r, c) for r in range(8) for c in range(-r, r + 1, 2)]
        scale = (h, h)
    elif shape == "line":
        cells = [(r, c) for r in range(8) for c in range(-4, 5)]
        scale = (s, s)
    elif shape == "column":
        cells = [(r, c) for r in range(12) for c in (-1, 0, 1)]
        scale = (s, s)
    else:  # echelon: diagonals stepping out to one side
        side = 1 if rng.random() < 0.5 else -1
        h = s / math.sqrt(2.0)
        cells = [(r, side * (r - 2 * j)) for r in range(10) for j in range(r // 2 + 1)]
        scale = (h, h)
    xy = {cell: np.array([-cell[0] * scale[0], cell[1] * scale[1]]) for cell in cells}
    chosen = [(0, 0)]
    limit = _lateral_limit(bounds)
    reach = 1.01 * math.sqrt(2.0) * max(scale)  # the lattice's neighbours, diagonals included
    while len(chosen) < n:
        frontier = [
            c
            for c in cells
            if c not in chosen
            and abs(xy[c][1]) <= limit
            and any(np.hypot(*(xy[c] - xy[o])) <= reach for o in chosen)
        ]
        if not frontier:
            return None
        # the nearer cells first: a fleet grows from its leader, not as scattered islands
        rank = np.array([c[0] for c in frontier], float)
        weight = np.exp(-0.7 * (rank - rank.min()))
        chosen.append(frontier[int(rng.choice(len(frontier), p=weight / weight.sum()))])
    # root first, then rank by rank from the middle out: every slot's parent comes before it
    chosen = [chosen[0]] + sorted(chosen[1:], key=lambda c: (c[0], abs(c[1]), -c[1]))
    return np.array([xy[c] for c in chosen])


def _tree_positions(n, s, rng, bounds) -> np.ndarray | None:
    limit = _lateral_limit(bounds)
    pos = [np.zeros(2)]
    for _ in range(50 * n):
        if len(pos) == n:
            break
        base = pos[int(rng.integers(len(pos)))]
        angle = rng.uniform(math.radians(95.0), math.radians(265.0))  # behind or beside
        cand = base + rng.uniform(1.0, 1.6) * s * np.array([math.cos(angle), math.sin(angle)])
        if abs(cand[1]) <= limit and min(np.hypot(*(cand - p)) for p in pos) >= s:
            pos.append(cand)
    if len(pos) < n:
        return None
    rest = sorted(pos[1:], key=lambda p: (-p[0], abs(p[1]), -p[1]))
    return np.array([pos[0]] + rest)


def _lateral_limit(bounds: FleetBounds) -> float:
    """How far beside V0's path a slot may sit and still keep the speed margin in its turns."""
    turn = np.abs(np.diff(np.unwrap(bounds.path[:, 2]))).max(initial=0.0)  # rad per sample
    speed = np.hypot(*np.diff(bounds.path[:, :2], axis=0).T).min(initial=np.inf)
    margin = SPEED_MARGIN * (bounds.v_max - bounds.v_min)
    if turn <= 1e-12:
        return math.inf
    inside = (speed - bounds.v_min - margin) / turn
    outside = (bounds.v_max - margin - speed) / turn
    return max(0.0, min(inside, outside))


def _parents(positions: np.ndarray, children: int, depth: int) -> list[int | None] | None:
    """Each slot's parent: the nearest earlier slot not behind it with room; None if none fits."""
    parents: list[int | None] = [None]
    level = [0]
    count = [0] * len(positions)
    for i in range(1, len(positions)):
        best, best_d = None, math.inf
        for j in range(i):
            ahead = positions[j][0] >= positions[i][0] - 1e-9
            if not ahead or count[j] >= children or level[j] >= depth:
                continue
            dist = float(np.hypot(*(positions[i] - positions[j])))
            if dist < best_d - 1e-9:
                best, best_d = j, dist
        if best is None:
            return None
        parents.append(best)
        level.append(level[best] + 1)
        count[best] += 1
    return parents


def _pairwise_min(points: np.ndarray) -> float:
    diff = points[:, None, :] - points[None, :, :]
    dist = np.hypot(diff[..., 0], diff[..., 1])
    dist[np.diag_indices(len(points))] = np.inf
    return float(dist.min()) if len(points) > 1 else math.inf


def _flyable(positions: np.ndarray, bounds: FleetBounds) -> bool:
    """Slots apart by the safety distance, each within the speed bounds along V0's path."""
    if _pairwise_min(positions) < bounds.safety_distance:
        return False
    path = bounds.path
    c, s = np.cos(path[:, 2]), np.sin(path[:, 2])
    margin = SPEED_MARGIN * (bounds.v_max - bounds.v_min)
    for x, y in positions:
        world = path[:, :2] + np.column_stack([c * x - s * y, s * x + c * y])
        speed = np.hypot(*np.diff(world, axis=0).T)
        if speed.min() < bounds.v_min + margin or speed.max() > bounds.v_max - margin:
            return False
    return True


def _vehicles(positions, spec, bounds, rng) -> list[dict]:
    """Initial poses near the slots, one unit behind V0's start (as V1 is in the paper)."""
    x0, y0, th = bounds.start
    c, s = math.cos(th), math.sin(th)
    root = np.array([x0 - c, y0 - s])
    placed: list[np.ndarray] = []
    out = []
    for i, (lx, ly) in enumerate(positions):
        slot = root + np.array([c * lx - s * ly, s * lx + c * ly])
        for _ in range(50):  # scattered, but not closer to another than the safety distance
            cand = slot + rng.uniform(-spec.jitter, spec.jitter, 2)
            if all(np.hypot(*(cand - p)) >= bounds.safety_distance for p in placed):
                break
        else:
            cand = slot
        placed.append(cand)
        heading = th + math.radians(rng.uniform(-spec.heading_deg, spec.heading_deg))
        out.append(
            {
                "name": f"V{i + 1}",
                "initial": [round(float(cand[0]), 3), round(float(cand[1]), 3), round(heading, 4)],
                "slot": i + 1,
            }
        )
    return out
