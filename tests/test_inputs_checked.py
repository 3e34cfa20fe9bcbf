"""Inputs checked before any work, and results a script can tell apart (uuvsim run)."""

import pytest

from uuvsim.cli import main
from uuvsim.errors import EXIT_FORMATION_FAILED, ScenarioError
from uuvsim.scenario import load_scenario, scenario_path

PAPER = scenario_path("paper_sect5")


def run_cli(argv, capsys) -> tuple[int, str]:
    code = main(argv)
    return code, capsys.readouterr().err


@pytest.mark.parametrize(
    ("overrides", "field", "allow"),
    [
        # two vehicles on top of one another
        (["vehicles.1.initial=[23.0, 2.0, 0.0]"], "vehicles[1].initial", "close_start"),
        # an explicit slot 0.2 units from its parent
        (["formation.slots.1.offset=[-0.2, 0.0]"], "formation.slots[1].offset", "close_slots"),
        # a virtual leader faster than the vehicles can fly
        (["mission.v0.speed=0.6"], "mission.v0.speed", "fast_v0"),
    ],
)
def test_what_cannot_be_flown_is_a_scenario_error_unless_allowed(overrides, field, allow):
    with pytest.raises(ScenarioError) as err:
        load_scenario(PAPER, overrides)
    assert err.value.field == field and allow in err.value.expected
    assert load_scenario(PAPER, [*overrides, f'allow=["{allow}"]']).allow == [allow]


def test_a_fault_after_the_mission_is_said(tmp_path, capsys):
    code, err = run_cli(
        ["run", "--set", "mission.samples=40", "--quiet", "--no-plot", "--out", str(tmp_path)],
        capsys,
    )
    assert code == 0
    lines = [line for line in err.splitlines() if "warning" in line]
    assert len(lines) == 2 and "faults.f2.start: 55" in lines[0] and "never injected" in lines[0]


def test_an_unwritable_out_ends_before_any_work(tmp_path, capsys):
    taken = tmp_path / "taken"
    taken.write_text("yesterday's results")
    code, err = run_cli(["run", "--out", str(taken), "--quiet"], capsys)
    assert code == 2 and err.count("\n") == 1 and f"--out {taken}" in err
    assert taken.read_text() == "yesterday's results"
    code, err = run_cli(["render", "--out", str(tmp_path), "--quiet"], capsys)
    assert code == 2 and "expected a file name, got a folder" in err


def test_a_collision_and_a_formation_never_reached_exit_4_in_words(tmp_path, capsys):
    # V2 starts 0.1 from V1 (allowed on purpose): they touch at once; 8 samples cannot form
    argv = ["run", "--quiet", "--no-plot", "--out", str(tmp_path), "--set", "mission.samples=8"]
    argv += ["--set", "vehicles.1.initial=[23.0, 1.9, 1.5708]", "--set", 'allow=["close_start"]']
    code, err = run_cli(argv, capsys)
    assert code == EXIT_FORMATION_FAILED
    assert "COLLISION: two vehicles came within" in err
    assert "the initial formation was never reached" in err


def test_the_console_says_never(tmp_path, capsys):
    argv = ["run", "--no-plot", "--out", str(tmp_path), "--set", "mission.samples=8"]
    code = main(argv)
    out = capsys.readouterr().out
    assert code == EXIT_FORMATION_FAILED and "initial formation never reached" in out
    assert "None" not in out


def test_a_base_can_be_given_a_pattern_for_its_slots_and_back(tmp_path):
    scenarios = PAPER.parent
    child = tmp_path / "pattern.toml"
    child.write_text(
        f'base = "{scenarios / "paper_sect5_mujoco.toml"}"\nname = "p"\n\n'
        '[formation]\npattern = "wedge"\nspacing = 1.2\n'
    )
    slots = load_scenario(child).formation.slots
    assert [tuple(s.offset) for s in slots][1] == (-1.2, 1.2)
    # explicit slots and vehicles over a scenario made of a pattern and a [fleet]
    back = tmp_path / "slots.toml"
    paper = PAPER.read_text()
    tables = paper[paper.index("[formation]") : paper.index("[mpc]")]
    back.write_text(f'base = "{scenarios / "wedge10.toml"}"\nname = "s"\n\n{tables}')
    sc = load_scenario(back)
    assert len(sc.vehicles) == 5 and len(sc.formation.slots) == 5
