"""The Sect. 5 mission flown by MuJoCo gliders, shortened for CI.

The first 82 samples of ``scenarios/paper_sect5_mujoco.toml``: the fleet forms up, f1 silences
V2's modem (no reconfiguration), f2 freezes V1 at k = 55 and the fleet rearranges at k = 60 and
re-forms; the run stops soon after V1 recovers (k = 80) and before f3 (k = 95). The run is
deterministic, so these samples are exactly those of the full mission.
"""

import numpy as np
import pytest

from tests.test_formation import AFTER_F2
from uuvsim.agent.module import AgentStatus
from uuvsim.output.metrics import compute_metrics
from uuvsim.scenario import load_scenario, scenario_path
from uuvsim.simulation import Simulation

SAMPLES = 82  # k = 60 + 17 samples to re-form + 3 samples held + 2


@pytest.fixture(scope="module")
def mission():
    scenario = load_scenario(scenario_path("paper_sect5_mujoco"), [f"mission.samples={SAMPLES}"])
    result = Simulation(scenario).run()
    return result, compute_metrics(result)


def test_the_fleet_forms_up_without_collisions(mission):
    _, m = mission
    assert m["plant"] == "mujoco" and m["complete"] and m["samples"] == SAMPLES
    assert m["initial_settling_samples"] is not None and m["initial_settling_samples"] < 55
    assert m["min_separation_3d"] >= m["collision_distance"]
    assert m["standstill"]["longest"] == 0


def test_f2_rearranges_as_on_the_kinematic_plant_and_the_fleet_reforms(mission):
    _, m = mission
    (rec,) = m["reconfigurations"]
    assert (rec["k"], rec["cause"], rec["vehicle"]) == (60, "f2", "V1")
    assert rec["slots"] == {"1": "V2", "2": "V4", "3": "V3", "4": "V1", "5": "V5"}
    for name, matrix in AFTER_F2.items():
        assert rec[name] == matrix, name
    assert rec["agreed"]
    assert rec["settling_samples"] is not None and rec["settling_samples"] <= 20
    faults = {f["name"]: f for f in m["faults"]}
    assert not faults["f1"]["reconfigured"]


def test_a_frozen_glider_flies_on_its_frozen_actuators(mission):
    result, _ = mission
    rec = result.record
    frozen = slice(56, 60)
    assert np.all(rec.fault_state[frozen, 0] == AgentStatus.VEHICLE_FAULT)
    step = np.linalg.norm(np.diff(rec.q[55:60, 0, :2], axis=0), axis=-1)
    assert np.all(step > 0.02)  # the glider moves on its frozen actuators ...
    # ... and reports that movement as applied: through the water (the 0.05 m/s east current
    # is 0.05 units a sample), what it flies over the next sample
    through_water = np.diff(rec.q[56:61, 0, :2], axis=0) - [0.05, 0.0]
    flown = np.linalg.norm(through_water, axis=-1)
    assert np.all(flown > 0.1)
    assert rec.u[frozen, 0, 0] == pytest.approx(flown, rel=0.05)
    assert np.all(rec.u[frozen, 0, 1] == 0)


def test_metrics_carry_the_realtime_factor(mission):
    result, m = mission
    simulated = m["samples"] * m["sample_time_s"]
    assert m["realtime_factor"] == pytest.approx(simulated / result.wall_s, rel=0.01)
    assert m["realtime_factor"] > 0
    assert m["mpc"]["solves"] > 0


def test_no_solve_fails_and_the_evasions_are_counted(mission):
    # the gliders cannot stop (v_min > 0): where the first move cannot keep clear they solve the
    # evasive problem; either way every sample has a plan
    result, m = mission
    assert m["mpc"]["evasions"] == sum(a.formctrl.stats.evasions for a in result.agents)
    assert m["mpc"]["failures"] == 0


def test_two_healthy_gliders_no_longer_meet_when_faults_pile_up():
    # a campaign case that brought V1 and V3, both healthy, within 0.18 units (5.4 m) of each
    # other at k = 87 at 13.7 m depth, with (22) as printed: V1's modem silent from k = 75,
    # V5 failing for good at k = 75, V2's actuators frozen at k = 81 for 7 samples
    faults = {
        "f1": {"kind": "communication", "vehicle": "V1", "start": 75, "duration": 10},
        "f2": {"kind": "vehicle", "vehicle": "V5", "start": 75, "recoverable": False},
        "f3": {"kind": "vehicle", "vehicle": "V2", "start": 81, "duration": 7},
    }
    toml = (
        "{"
        + ", ".join(
            f"{n} = {{" + ", ".join(f"{k} = {_toml(v)}" for k, v in f.items()) + "}"
            for n, f in faults.items()
        )
        + "}"
    )
    overrides = ["seed=9007", "mission.samples=95", f"faults={toml}"]
    scenario = load_scenario(scenario_path("paper_sect5_mujoco"), overrides)
    m = compute_metrics(Simulation(scenario).run())
    assert [r["cause"] for r in m["reconfigurations"]] == ["f1", "f3"]
    assert m["min_separation_3d"] >= m["collision_distance"]


def _toml(value) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    return f'"{value}"' if isinstance(value, str) else str(value)


def test_the_compiled_flight_flies_the_mission_as_the_tick_by_tick_loop_does(mission):
    # with a callback after every LOWCTRL tick (live rendering) the simulation flies tick by
    # tick; without, a sample in one compiled call: the same mission to the bit
    samples = 12
    scenario = load_scenario(scenario_path("paper_sect5_mujoco"), [f"mission.samples={samples}"])
    ticks = []
    result = Simulation(scenario).run(on_tick=lambda sim, k, t: ticks.append(t))
    compiled, _ = mission
    assert len(ticks) == samples * 60
    for name in ("q", "u", "depth", "meas_moved"):
        flown = getattr(compiled.record, name)[:samples]
        assert np.array_equal(getattr(result.record, name), flown, equal_nan=True), name


def test_a_glider_floating_for_its_fix_broadcasts_that_it_does_not_move(monkeypatch):
    # the main leader EMERGEs at k = 40 and floats at k = 47; its followers and any escaping
    # glider plan round it with the plan it broadcasts, which must not have it flying on
    import uuvsim.agent.module as module

    sent = {}

    class Recorded(module.Prediction):
        def __init__(self, sender, k, plan, *rest):
            super().__init__(sender, k, plan, *rest)
            sent[(sender, k)] = np.array(plan)

    monkeypatch.setattr(module, "Prediction", Recorded)
    scenario = load_scenario(scenario_path("paper_sect5_mujoco_loc"), ["mission.samples=50"])
    rec = Simulation(scenario).run().record
    floating = [
        k
        for k in range(rec.samples)
        if rec.depth[k, 0] < 0.5 and not np.any(rec.u[k, 0, :2]) and (1, k) in sent
    ]
    assert floating  # V1, the main leader, floated for its fix
    for k in floating:
        assert not np.any(sent[(1, k)][0, :2])  # and said so
    # everywhere else the broadcast is the plan FORMCTRL made: it flies on after the float
    assert any(np.any(plan[0, :2]) for (i, k), plan in sent.items() if i == 1 and k > 0)
