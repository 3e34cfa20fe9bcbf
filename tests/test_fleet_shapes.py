"""Fleets other than the paper's: random fleets, standstill, a tree that deadlocked."""

import numpy as np
import pytest

from uuvsim.campaign.backends import run_local
from uuvsim.campaign.cases import build_cases
from uuvsim.campaign.random_faults import parse_fault_spec
from uuvsim.campaign.random_fleets import bounds_of, generate_fleet, parse_fleet_spec
from uuvsim.campaign.summary import summarize
from uuvsim.output.measures import CIRCLE_SAMPLES, standstill
from uuvsim.output.metrics import compute_metrics
from uuvsim.scenario import load_scenario, scenario_from_dict, scenario_path
from uuvsim.simulation import Simulation

# -- random fleets ---------------------------------------------------------------------------


def _levels(slots):
    parent = {s["id"]: s["parent"] for s in slots}
    level = {}
    for sid in parent:
        n, p = 0, parent[sid]
        while p:
            n, p = n + 1, parent[p]
        level[sid] = n
    return level


def test_random_fleets_are_reproducible_from_the_seed_and_keep_their_limits():
    scenario = load_scenario(scenario_path("paper_sect5"))
    spec, bounds = parse_fleet_spec("5:12"), bounds_of(scenario)
    fleets = [generate_fleet(spec, bounds, seed) for seed in range(30)]
    assert fleets[7] == generate_fleet(spec, bounds, 7)
    assert fleets[7] != fleets[8]
    assert {f["shape"] for f in fleets} == {"wedge", "line", "column", "echelon", "tree"}
    d = scenario.mpc.collision_distance
    for fleet in fleets:
        slots, vehicles = fleet["slots"], fleet["vehicles"]
        assert 5 <= len(slots) == len(vehicles) <= 12
        children = [sum(s["parent"] == p["id"] for s in slots) for p in slots]
        assert max(children) <= 3 and max(_levels(slots).values()) <= 4
        start = np.array([v["initial"][:2] for v in vehicles])
        gaps = np.hypot(*(start[:, None] - start[None]).transpose(2, 0, 1))
        assert gaps[np.triu_indices(len(start), 1)].min() >= d


def test_a_small_random_fleet_sweep_meets_no_collision_and_no_long_standstill():
    campaign = build_cases(
        scenario_path("paper_sect5"),
        {},
        seeds=4,
        random_faults=parse_fault_spec("comm=1,recoverable=1,unrecoverable=1"),
        random_fleets=parse_fleet_spec("5:8"),
        overrides=["mission.samples=80"],
    )
    rows = run_local(campaign, workers=2)
    summary = summarize(rows)
    assert summary["completed"] == 4 and summary["collisions"] == 0
    assert summary["standstill_cases_over_5"] == 0 and summary["disagreements"] == 0
    assert summary["standstill_longest"] == max(r["standstill_longest"] for r in rows)
    assert len({r["fleet"] for r in rows}) == 4


# -- the standstill detector -----------------------------------------------------------------


def _boxed_in(samples=12, circling=False):
    # V1 leads along x at 0.2 a sample; V2, 1 unit behind its slot, is boxed in: it stands, or
    # (a glider, which cannot stop) circles on the spot
    k = np.arange(samples)
    q = np.zeros((samples, 2, 3))
    q[:, 0, 0] = 0.2 * k
    if circling:
        phase = k * np.pi / 3
        q[:, 1, 0], q[:, 1, 1] = -2.0 + 0.1 * np.cos(phase), 0.1 * np.sin(phase)
    else:
        q[:, 1, 0] = -2.0
    errors = np.column_stack([np.zeros(samples), np.hypot(q[:, 0, 0] - 1.0 - q[:, 1, 0], 0)])
    leaders = np.tile([0, 1], (samples, 1))
    v0 = q[:, 0, :2]
    return q, errors, np.ones((samples, 2), bool), leaders, v0


@pytest.mark.parametrize("circling", [False, True], ids=["stopped", "glider circling"])
def test_the_standstill_detector_counts_a_boxed_in_vehicle(circling):
    q, errors, counts, leaders, v0 = _boxed_in(20, circling=circling)
    found = standstill(q, errors, counts, leaders, v0, 0.1, ["V1", "V2"])
    # circling is told over a window of samples: not in the last few of the record
    last = CIRCLE_SAMPLES if circling else 1
    assert found["vehicles"] == ["V2"] and found["longest"] >= len(q) - last


def test_the_standstill_detector_spares_a_vehicle_waiting_for_its_slot_or_on_a_stopped_leader():
    q, _, counts, leaders, v0 = _boxed_in()
    waiting = q.copy()
    waiting[:, 1, 0] = 3.0  # 2 units ahead of its slot, it stands while its slot comes up
    err = np.abs(waiting[:, 0, 0] - 1.0 - waiting[:, 1, 0])
    errors = np.column_stack([0 * err, err])
    assert standstill(waiting, errors, counts, leaders, v0, 0.1, ["V1", "V2"])["samples"] == 0
    stopped = q.copy()
    stopped[:, 0, 0] = 0.0  # its leader has stopped (in fault): V2 keeps formation on it
    _, errors, *_ = _boxed_in()
    assert standstill(stopped, errors, counts, leaders, 0 * v0, 0.1, ["V1", "V2"])["samples"] == 0


# -- the tree that deadlocked ----------------------------------------------------------------

#: a two-level wedge: first-level followers at (-1, +-2) from the leader, each with two children
#: at (-1, +-1)
TREE = [
    {"id": 1, "parent": 0, "offset": [0.0, 0.0]},
    {"id": 2, "parent": 1, "offset": [-1.0, 2.0]},
    {"id": 3, "parent": 1, "offset": [-1.0, -2.0]},
    {"id": 4, "parent": 2, "offset": [-1.0, 1.0]},
    {"id": 5, "parent": 2, "offset": [-1.0, -1.0]},
    {"id": 6, "parent": 3, "offset": [-1.0, 1.0]},
    {"id": 7, "parent": 3, "offset": [-1.0, -1.0]},
]


def tree_scenario(base: str, samples: int, fault_at: int):
    """``base`` flown by the 7-vehicle tree, V2 (slot 2) in vehicle fault at ``fault_at`` for 15."""
    data = load_scenario(scenario_path(base)).model_dump()
    x0, y0, heading = data["mission"]["v0"]["start"]  # V0 heads north: forward is +y
    where = {1: np.zeros(2)}
    for slot in TREE[1:]:
        where[slot["id"]] = where[slot["parent"]] + slot["offset"]
    model = data["vehicles"][0]
    data["vehicles"] = [
        {
            **model,
            "name": f"V{i + 1}",
            "initial": [x0 - where[s["id"]][1] + 0.3 * (i % 3 - 1), y0 + where[s["id"]][0] - 1.4]
            + [heading],
        }
        for i, s in enumerate(TREE)
    ]
    data["formation"]["slots"] = TREE
    data["mission"]["samples"] = samples
    fault = {
        "kind": "vehicle",
        "vehicle": "V2",
        "start": fault_at,
        "duration": 15,
        "recoverable": True,
    }
    data["faults"] = {"f1": fault}
    return scenario_from_dict(data, f"{base} flown by a 7-vehicle tree")


@pytest.mark.parametrize(
    ("base", "fault_at", "within"),
    [("paper_sect5", 40, 30), ("paper_sect5_mujoco", 25, 20)],
    ids=["kinematic", "glider"],
)
def test_the_tree_that_deadlocked_reforms_without_standing_still(base, fault_at, within):
    # once (kinematic, fault at k = 40): the recovered vehicle, the one promoted into its slot and
    # a child stood still 1.007 units apart (d + sqrt(2) v of (22)) from the fault to the end.
    # The gliders' fault comes earlier: from k = 73 the S's turn asks the right-most slot, on
    # the inside of the turn, for less than a glider's slowest speed, which no controller flies.
    m = compute_metrics(Simulation(tree_scenario(base, 85, fault_at)).run())
    (rec,) = m["reconfigurations"]
    assert rec["k"] == fault_at + 5 and rec["agreed"]
    assert rec["settling_samples"] is not None and rec["settling_samples"] <= within
    assert m["standstill"]["longest"] <= 2
    assert m["min_separation_3d"] >= m["collision_distance"]
    assert m["mpc"]["failures"] == 0
