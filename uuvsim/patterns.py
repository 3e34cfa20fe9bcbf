"""Formations and fleets of any size generated from a pattern.

A scenario may give ``pattern = "wedge"`` and ``spacing`` in ``[formation]`` instead of explicit
``slots``, and a ``[fleet]`` table (``count``, ``initial``, ...) instead of ``[[vehicles]]``; the
scenario loader expands them here into the explicit form before validation, so everything after
loading sees ordinary slots and vehicles.

Patterns (offsets in the parent's body frame, x forward, y left; ``s`` = spacing):

- ``wedge``: the paper's V. Slot 1 leads; even slots form the left arm, odd slots the right arm,
  each one ``(-s, +s)`` or ``(-s, -s)`` from the previous slot of its arm. For N = 5 this is the
  paper's formation.
- ``line``: line abreast. Slot 1 in the middle; the arms go ``(0, +s)`` and ``(0, -s)``.
- ``column``: single file, each slot ``(-s, 0)`` behind the previous one.
- ``delta``: a filled wedge, row r holding r + 1 slots ``2s`` apart, each slot behind the
  nearest slot of the row ahead; its depth grows as sqrt(2N) instead of N/2.

Initial poses (``[fleet] initial``): ``"formation"`` puts every vehicle on its slot around
``origin`` (optionally jittered, from the scenario seed); ``"grid"`` parks the fleet in a grid
behind ``origin``, ``grid_spacing`` apart, so that the formation has to be assembled.
"""

from __future__ import annotations

import math

import numpy as np

from controllers import ndmpc
from uuvsim.expressions import parse_number

PATTERNS = ("wedge", "line", "column", "delta")


class PatternError(ValueError):
    """A pattern or fleet setting that cannot be expanded, with its dotted location."""

    def __init__(self, loc: tuple, message: str):
        super().__init__(message)
        self.loc = loc
        self.message = message


def pattern_slots(pattern: str, n: int, spacing: float = 1.0) -> list[dict]:
    """Slots of a formation of ``n`` vehicles as scenario dicts ``{id, parent, offset}``.

    Parameters
    ----------
    pattern : {"wedge", "line", "column", "delta"}
        The shape (see the module docstring).
    n : int
        Number of slots, at least 1.
    spacing : float
        Distance unit of the pattern, formation units.

    Examples
    --------
    >>> [s["parent"] for s in pattern_slots("wedge", 5)]
    [0, 1, 1, 2, 3]
    """
    if pattern not in PATTERNS:
        raise ValueError(f"unknown pattern {pattern!r}: expected one of {', '.join(PATTERNS)}")
    if n < 1:
        raise ValueError(f"expected at least one slot, got {n}")
    s = float(spacing)
    slots = [{"id": 1, "parent": 0, "offset": [0.0, 0.0]}]
    if pattern == "delta":
        return slots + _delta_slots(n, s)
    for i in range(2, n + 1):
        if pattern == "column":
            slots.append({"id": i, "parent": i - 1, "offset": [-s, 0.0]})
            continue
        side = 1.0 if i % 2 == 0 else -1.0  # even slots on the left arm
        parent = 1 if i <= 3 else i - 2
        dx = -s if pattern == "wedge" else 0.0
        slots.append({"id": i, "parent": parent, "offset": [dx, side * s]})
    return slots


def _delta_slots(n: int, s: float) -> list[dict]:
    ids = {(0, 0): 1}
    out = []
    row, col, next_id = 1, 0, 2
    while next_id <= n:
        # column j of row r sits at y = s (r - 2j); its parent is the slot ahead-left or ahead-right
        if col < row:
            parent, dy = ids[(row - 1, col)], s
        else:
            parent, dy = ids[(row - 1, col - 1)], -s
        ids[(row, col)] = next_id
        out.append({"id": next_id, "parent": parent, "offset": [-s, dy]})
        next_id += 1
        col += 1
        if col > row:
            row, col = row + 1, 0
    return out


def slot_positions(slots: list[dict]) -> dict[int, np.ndarray]:
    """Position of every slot in the root slot's frame (the formation flying straight)."""
    by_id = {int(s["id"]): s for s in slots}
    out: dict[int, np.ndarray] = {}

    def position(sid: int) -> np.ndarray:
        if sid not in out:
            slot = by_id[sid]
            off = np.array([float(v) for v in slot["offset"][:2]])
            parent = int(slot["parent"])
            out[sid] = off if parent == 0 else position(parent) + off
        return out[sid]

    for sid in by_id:
        position(sid)
    return out


def min_slot_distance(slots: list[dict]) -> float:
    """Smallest distance between two slots of the formation (inf for one slot)."""
    pos = np.array(list(slot_positions(slots).values()))
    if len(pos) < 2:
        return math.inf
    diff = pos[:, None, :] - pos[None, :, :]
    dist = np.hypot(diff[..., 0], diff[..., 1])
    return float(dist[np.triu_indices(len(pos), 1)].min())


def initial_poses(
    slots: list[dict],
    origin: tuple[float, float, float],
    mode: str = "formation",
    grid_spacing: float = 1.5,
    jitter: float = 0.0,
    seed: int = 0,
) -> list[list[float]]:
    """Initial (x, y, theta) of the vehicle in each slot, in slot order.

    Parameters
    ----------
    slots : list of dict
        The formation (scenario dicts).
    origin : (x, y, theta)
        Where the root slot starts and which way the fleet heads.
    mode : {"formation", "grid"}
        On the slots, or in a square grid behind ``origin``.
    grid_spacing : float
        Distance between grid points.
    jitter : float
        Uniform random displacement of each position, at most this much in x and in y.
    seed : int
        Seed of the jitter.
    """
    x0, y0, th = (float(v) for v in origin)
    c, s = math.cos(th), math.sin(th)
    ids = sorted(int(sl["id"]) for sl in slots)
    if mode == "formation":
        pos = slot_positions(slots)
        local = np.array([pos[i] for i in ids])
    elif mode == "grid":
        width = math.ceil(math.sqrt(len(ids)))
        local = np.array(
            [
                [-(k // width) * grid_spacing, ((width - 1) / 2 - k % width) * grid_spacing]
                for k in range(len(ids))
            ]
        )
    else:
        raise ValueError(f"unknown initial mode {mode!r}: expected 'formation' or 'grid'")
    if jitter > 0:
        local = local + np.random.default_rng(seed).uniform(-jitter, jitter, local.shape)
    return [[x0 + c * lx - s * ly, y0 + s * lx + c * ly, th] for lx, ly in local]


def _number(value, loc):
    try:
        out = parse_number(value)
    except ValueError as err:
        raise PatternError(loc, str(err)) from None
    if not isinstance(out, int | float) or not math.isfinite(out):
        raise PatternError(loc, f"expected a finite number, got {value!r}")
    return float(out)


def expand_scenario_data(data: dict, safety_distance: float | None = None) -> dict:
    """Expand ``formation.pattern`` into ``slots`` and ``[fleet]`` into ``vehicles``.

    Returns a new dict; ``data`` without a pattern or fleet comes back unchanged. Raises
    :class:`PatternError` naming the field when the two forms are mixed or a value is unusable.
    ``safety_distance`` (the collision constraint's d + sqrt(2) v_max), when known, is checked
    against the pattern's closest slots: a formation tighter than that cannot be held.
    """
    if not isinstance(data, dict):
        return data
    out = dict(data)
    formation = out.get("formation")
    if isinstance(formation, dict) and "pattern" in formation:
        formation = dict(formation)
        if "slots" in formation:
            raise PatternError(("formation",), "expected either slots or pattern, not both")
        pattern = formation.pop("pattern")
        if pattern not in PATTERNS:
            raise PatternError(
                ("formation", "pattern"), f"expected one of {', '.join(PATTERNS)}, got {pattern!r}"
            )
        spacing = _number(formation.pop("spacing", 1.0), ("formation", "spacing"))
        if spacing <= 0:
            raise PatternError(("formation", "spacing"), f"expected > 0, got {spacing}")
        count = formation.pop("count", None)
        fleet = out.get("fleet")
        if count is None and isinstance(fleet, dict):
            count = fleet.get("count")
        if count is None and isinstance(out.get("vehicles"), list):
            count = len(out["vehicles"])
        if not isinstance(count, int) or isinstance(count, bool) or count < 1:
            raise PatternError(
                ("fleet", "count"), f"expected a positive integer slot count, got {count!r}"
            )
        formation["slots"] = pattern_slots(pattern, count, spacing)
        closest = min_slot_distance(formation["slots"])
        if safety_distance is not None and closest < safety_distance:
            raise PatternError(
                ("formation", "spacing"),
                f"expected slots at least the safety distance {safety_distance:.3f} apart "
                f"(collision distance + sqrt(2) v_max), got {closest:.3f}",
            )
        out["formation"] = formation
    fleet = out.get("fleet")
    if fleet is None:
        return out
    if not isinstance(fleet, dict):
        raise PatternError(("fleet",), "expected a table")
    if "vehicles" in out:
        raise PatternError(("fleet",), "expected either [fleet] or [[vehicles]], not both")
    out["vehicles"] = _fleet_vehicles(fleet, out)
    del out["fleet"]
    return out


def safety_distance_of(mpc) -> float | None:
    """The safety distance of (22) from a raw ``[mpc]`` table; None if it is not usable yet."""
    try:
        keys = ("v_min", "v_max", "s_min", "s_max")
        speeds = [_number(mpc.get(k, 0.0), ("mpc", k)) for k in keys]
        return ndmpc.safety_distance(_number(mpc["collision_distance"], ("mpc",)), *speeds)
    except (KeyError, AttributeError, PatternError):
        return None


FLEET_KEYS = {"count", "prefix", "initial", "origin", "grid_spacing", "jitter", "model"}


def _fleet_vehicles(fleet: dict, data: dict) -> list[dict]:
    unknown = sorted(set(fleet) - FLEET_KEYS)
    if unknown:
        raise PatternError(("fleet", unknown[0]), "unknown field")
    count = fleet.get("count")
    if not isinstance(count, int) or isinstance(count, bool) or count < 1:
        raise PatternError(("fleet", "count"), f"expected a positive integer, got {count!r}")
    prefix = fleet.get("prefix", "V")
    if not isinstance(prefix, str) or not prefix:
        raise PatternError(("fleet", "prefix"), f"expected a non-empty string, got {prefix!r}")
    mode = fleet.get("initial", "formation")
    if mode not in ("formation", "grid"):
        raise PatternError(("fleet", "initial"), f"expected 'formation' or 'grid', got {mode!r}")
    slots = (data.get("formation") or {}).get("slots")
    if not isinstance(slots, list) or len(slots) < count:
        raise PatternError(("fleet", "count"), "expected at most as many vehicles as slots")
    try:
        used = [
            {"id": int(s["id"]), "parent": int(s["parent"]), "offset": list(s["offset"])}
            for s in slots
        ]
        for s in used:
            s["offset"] = [_number(v, ("formation", "slots")) for v in s["offset"]]
    except (KeyError, TypeError, ValueError):
        raise PatternError(
            ("formation", "slots"), "expected slots with id, parent and offset"
        ) from None
    spacing = _number(fleet.get("grid_spacing", 1.5), ("fleet", "grid_spacing"))
    jitter = _number(fleet.get("jitter", 0.0), ("fleet", "jitter"))
    if spacing <= 0 or jitter < 0:
        raise PatternError(("fleet", "grid_spacing" if spacing <= 0 else "jitter"), "expected >= 0")
    origin = fleet.get("origin")
    if origin is None:
        origin = _behind_v0(data)
    if not isinstance(origin, list | tuple) or len(origin) != 3:
        raise PatternError(("fleet", "origin"), f"expected [x, y, theta], got {origin!r}")
    origin = [_number(v, ("fleet", "origin")) for v in origin]
    seed = data.get("seed", 0)
    seed = seed if isinstance(seed, int) and not isinstance(seed, bool) else 0
    first = sorted(used, key=lambda s: s["id"])[:count]
    poses = initial_poses(used, origin, mode, spacing, jitter, seed)[:count]
    model = fleet.get("model", "slocum")
    return [
        {"name": f"{prefix}{i + 1}", "initial": pose, "slot": slot["id"], "model": model}
        for i, (slot, pose) in enumerate(zip(first, poses, strict=True))
    ]


def _behind_v0(data: dict) -> list[float]:
    """One unit behind V0's start, as in the paper (V1 starts a unit behind V0)."""
    try:
        start = data["mission"]["v0"]["start"]
        x, y, th = (_number(v, ("mission", "v0", "start")) for v in start)
    except (KeyError, TypeError, ValueError, PatternError):
        raise PatternError(
            ("fleet", "origin"), "expected [x, y, theta] (mission.v0.start is not usable)"
        ) from None
    return [x - math.cos(th), y - math.sin(th), th]


def pattern_scenario_data(
    n: int,
    pattern: str = "wedge",
    samples: int = 60,
    solver: str = "ipopt",
    spacing: float = 1.0,
) -> dict:
    """A scenario dict for ``n`` vehicles starting on their slots behind V0 on a straight line.

    Used by the scaling bench and the tests; the MPC settings are the paper's (Table 1).
    """
    return {
        "name": f"{pattern}{n}",
        "description": f"{n} vehicles in a {pattern}, V0 on a straight line",
        "seed": 0,
        "mission": {
            "samples": samples,
            "v0": {"start": [0.0, 0.0, math.pi / 2], "speed": 0.2, "path": "line"},
        },
        "formation": {"pattern": pattern, "spacing": spacing},
        "fleet": {"count": n, "initial": "formation", "jitter": 0.2},
        "mpc": dict(PAPER_MPC, solver=solver),
    }


#: The paper scenario's Table 1 (scenarios/paper_sect5.toml), for generated scenarios.
PAPER_MPC = {
    "horizon": 5,
    "w_max": math.pi / 3,
    "dw_max": 2 * math.pi / 9,
    "v_min": 0.0,
    "v_max": 0.5,
    "dv_max": 0.35,
    "s_min": 0.0,
    "s_max": 0.0,
    "ds_max": 0.0,
    "sigma": 1.0,
    "mu": 0.4,
    "rho_x": 10.0,
    "rho_y": 10.0,
    "rho_theta": 0.5,
    "eta": 1.0,
    "collision_distance": 0.5,
    "stability": "hard",
    "neighbours": 4,
}
