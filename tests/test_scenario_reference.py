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


def test_the_example_scenario_of_the_readme_is_valid(tmp_path):
    import re

    from uuvsim.scenario import load_scenario

    text = README.read_text()
    (example,) = re.findall(r"## Writing one\n\n```toml\n(.*?)```", text, re.S)
    base = (README.parent / "paper_sect5.toml").as_posix()
    path = tmp_path / "my_fleet.toml"
    path.write_text(example.replace('base = "paper_sect5.toml"', f'base = "{base}"'))
    scenario = load_scenario(path)
    assert [v.name for v in scenario.vehicles] == ["V1", "V2", "V3"]
    assert scenario.mission.samples == 200 and "f1" in scenario.faults
