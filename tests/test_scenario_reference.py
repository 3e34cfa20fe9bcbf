"""The scenario reference in scenarios/README.md is the one the models generate."""

from pathlib import Path

from uuvsim.scenario import MPC, Scenario
from uuvsim.scenario_reference import BEGIN, END, scenario_reference

README = Path(__file__).resolve().parents[1] / "scenarios" / "README.md"


def test_the_readme_carries_the_generated_reference():
    text = README.read_text()
    start, stop = text.index(BEGIN), text.index(END) + len(END)
    assert text[start:stop] + "\n" == scenario_reference(), (
        "scenarios/README.md is out of date: replace its reference with "
        "`uuvsim scenario --reference`"
    )


def test_every_field_has_a_row_with_its_bounds():
    reference = scenario_reference()
    for name in Scenario.model_fields:
        if name != "source":
            assert f"| `{name}` |" in reference
    assert "| `collision_distance` | number | required | > 0 | d, minimum separation |" in reference
    assert set(MPC.model_fields) <= {
        line.split("`")[1] for line in reference.splitlines() if line.startswith("| `")
    }
