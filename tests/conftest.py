import pytest

from uuvsim.report import compute_metrics
from uuvsim.scenario import load_scenario, scenario_path
from uuvsim.simulation import Simulation


def run_paper(*overrides):
    scenario = load_scenario(scenario_path("paper_sect5"), list(overrides))
    result = Simulation(scenario).run()
    return result, compute_metrics(result)


@pytest.fixture(scope="session")
def paper_run():
    """The paper's Sect. 5 on the kinematic plant, run once for the whole session."""
    return run_paper()
