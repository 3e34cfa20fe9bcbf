"""V0 paced by the formation (``mission.v0.pace = "formation"``, beyond the paper)."""

import numpy as np
import pytest

from uuvsim.agent.pace import FormationPace
from uuvsim.output.metrics import compute_metrics
from uuvsim.scenario import load_scenario, scenario_path
from uuvsim.simulation import Simulation
from uuvsim.supervisor.mission import VirtualLeader


def test_a_slowed_v0_keeps_its_path():
    # the paper's S: a swing of pi/4 over 121 samples
    fixed = VirtualLeader((0.0, 0.0, 0.3), 0.2, 200, amplitude=np.pi / 4, period=121)
    paced = VirtualLeader((0.0, 0.0, 0.3), 0.2, 200, amplitude=np.pi / 4, period=121)
    for k in range(180):
        paced.pace(k, 0.5)
    # at half speed V0 is where the fixed schedule was at half the time, on the same S (to the
    # unicycle's discretisation: within 2 % of the distance flown)
    for k in range(1, 90):
        assert np.hypot(*(paced.pose(2 * k)[:2] - fixed.pose(k)[:2])) < 0.02 * 0.2 * k
    assert paced.delay(180) == pytest.approx(90.0)
    assert fixed.delay(180) == 0.0


def test_the_pace_law_slows_with_the_largest_lag_down_to_its_floor():
    law = FormationPace(tolerance=0.1, wait_lag=1.1)
    assert law.rate([]) == law.rate([0.1, -3.0]) == 1.0  # on slot, or ahead: nominal
    rates = [law.rate([0.05, lag]) for lag in (0.2, 0.5, 0.9, 1.1, 4.0)]
    assert all(a > b for a, b in zip(rates, rates[1:-1], strict=False)) and rates[-1] == 0.0
    gliders = FormationPace.for_fleet(0.1, 1.0, 0.5, v_min=0.1, v_max=0.44, v0=0.2)
    assert gliders.rate([5.0]) == pytest.approx((0.1 + 0.034) / 0.2)  # above the speed floor
    unicycles = FormationPace.for_fleet(0.1, 1.0, 0.5, v_min=0.0, v_max=0.5, v0=0.2)
    assert unicycles.rate([5.0]) == 0.5


@pytest.fixture(scope="module")
def lagging_fleet():
    # the paper's mission: the fleet lags its slots at the start and after each leader change
    runs = {}
    for pace in ("fixed", "formation"):
        scenario = load_scenario(scenario_path("paper_sect5"), [f"mission.v0.pace={pace}"])
        sim = Simulation(scenario)
        result = sim.run()
        runs[pace] = sim, compute_metrics(result)
    return runs


def test_v0_waits_for_a_lagging_fleet_and_resumes_once_it_has_closed_up(lagging_fleet):
    sim, m = lagging_fleet["formation"]
    delay = sim.partial_result.record.v0_delay
    settled = m["initial_settling_samples"]
    assert delay[settled] > 1.0  # V0 slowed while the fleet formed up ...
    last = m["reconfigurations"][-1]
    formed = last["k"] + last["settling_samples"]
    assert np.allclose(np.diff(delay[formed + 5 :]), 0.0)  # ... and flies on at its nominal speed
    assert m["mission_delay_s"] == pytest.approx(delay[-1] * m["sample_time_s"])
    _, fixed = lagging_fleet["fixed"]
    assert fixed["mission_delay_s"] == 0.0
    assert settled < fixed["initial_settling_samples"]
    for paced, scheduled in zip(m["reconfigurations"], fixed["reconfigurations"], strict=True):
        assert paced["settling_samples"] <= scheduled["settling_samples"]


def test_every_agent_flies_the_main_leaders_v0(lagging_fleet):
    sim, _ = lagging_fleet["formation"]
    k = sim.partial_result.record.samples - 1
    main = sim.flown_v0.pose(k)
    for agent in sim.agents:
        assert np.hypot(*(agent.v0.pose(k)[:2] - main[:2])) < 1e-9, agent.index
