"""Formations and fleets generated from a pattern (uuvsim/patterns.py)."""

import numpy as np
import pytest

from uuvsim.errors import ScenarioError
from uuvsim.formation import FormationTree, Slot
from uuvsim.patterns import PATTERNS, min_slot_distance, pattern_scenario_data, pattern_slots
from uuvsim.scenario import load_scenario, scenario_from_dict, scenario_path


@pytest.mark.parametrize("pattern", PATTERNS)
def test_patterns_are_rooted_trees_for_1_to_50(pattern):
    for n in range(1, 51):
        slots = pattern_slots(pattern, n, 1.5)
        tree = FormationTree(Slot(s["id"], s["parent"], (*s["offset"], 0.0)) for s in slots)
        assert tree.ids == list(range(1, n + 1)) and tree.root == 1
        assert min_slot_distance(slots) >= 1.5 - 1e-12  # no two slots closer than the spacing


def test_wedge_of_five_is_the_papers_formation():
    paper = load_scenario(scenario_path("paper_sect5"))
    generated = pattern_slots("wedge", 5)
    assert [(s.id, s.parent, tuple(s.offset)) for s in paper.formation.slots] == [
        (s["id"], s["parent"], tuple(s["offset"])) for s in generated
    ]


def test_fleet_table_expands_to_vehicles_and_slots():
    sc = scenario_from_dict(pattern_scenario_data(12, "delta"))
    assert sc.vehicle_names == [f"V{i}" for i in range(1, 13)]
    assert len(sc.formation.slots) == 12
    assert sc.initial_assignment() == {i: i for i in range(1, 13)}


def test_slots_and_pattern_together_are_rejected():
    data = pattern_scenario_data(5)
    data["formation"]["slots"] = [{"id": 1, "parent": 0, "offset": [0, 0]}]
    with pytest.raises(ScenarioError, match="formation: expected either slots or pattern"):
        scenario_from_dict(data, "x.toml")


def test_pattern_tighter_than_the_safety_distance_is_rejected():
    data = pattern_scenario_data(5, "line", spacing=1.0)  # neighbours 1.0 apart < 1.21
    with pytest.raises(ScenarioError, match="formation.spacing: expected slots at least"):
        scenario_from_dict(data, "x.toml")


def test_unknown_pattern_names_the_field():
    data = pattern_scenario_data(5)
    data["formation"]["pattern"] = "diamond"
    with pytest.raises(ScenarioError, match="formation.pattern: expected one of"):
        scenario_from_dict(data, "x.toml")


def test_ten_vehicle_run_is_collision_free_and_forms_up():
    from uuvsim.output.metrics import compute_metrics
    from uuvsim.simulation import Simulation

    sc = scenario_from_dict(pattern_scenario_data(10, "wedge", samples=30, solver="sqp"))
    m = compute_metrics(Simulation(sc).run())
    assert m["min_separation"] >= m["collision_distance"]
    assert m["initial_settling_samples"] is not None
    assert np.isfinite(m["min_separation"])


def test_shipped_pattern_scenarios_load():
    for name, n in (("wedge10", 10), ("wedge50", 50)):
        assert len(load_scenario(scenario_path(name)).vehicles) == n
