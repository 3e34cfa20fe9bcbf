import pytest

from uuvsim.output.metrics import compute_metrics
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


#: what a user fills in [metadata] before publishing a log (ACDD, the glider DAC)
PUBLISHED_METADATA = [
    'metadata.creator_email="glider.lab@example.org"',
    'metadata.creator_url="https://example.org/glider-lab"',
    'metadata.naming_authority="org.example.glider-lab"',
    'metadata.metadata_link="https://example.org/glider-lab/uuvsim"',
    'metadata.sea_name="Coastal Waters of California"',
    'metadata.wmo_id="4801234"',
]
