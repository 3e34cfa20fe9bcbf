"""Scenario files are validated on load; bad input ends in one line and exit code 2."""

import json
import tomllib

import pytest

from uuvsim.cli import main
from uuvsim.scenario import load_scenario, scenario_path

PAPER = scenario_path("paper_sect5")


def write_variant(tmp_path, edit):
    text = PAPER.read_text()
    path = tmp_path / "bad.toml"
    path.write_text(edit(text))
    return path


def run_cli(argv, capsys):
    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    return code, err


@pytest.mark.parametrize(
    "edit, field, words",
    [
        (lambda t: t.replace("horizon = 5", "horizon = [5"), "", "TOML"),
        (lambda t: t.replace("horizon = 5            # p", ""), "mpc.horizon", "missing"),
        (lambda t: t.replace("horizon = 5", 'horizon = "five"'), "mpc.horizon", "integer"),
        (lambda t: t.replace('vehicle = "V2"', 'vehicle = "V9"'), "faults.f1.vehicle", "V9"),
        (
            lambda t: t.replace("{ id = 2, parent = 1,", "{ id = 2, parent = 4,"),
            "formation.slots",
            "tree",
        ),
        (lambda t: t.replace("v_max = 0.5", "v_max = 0.5\nv_maxx = 1"), "mpc.v_maxx", "unknown"),
        (lambda t: t.replace('w_max = "pi/3"', 'w_max = "pi/"'), "mpc.w_max", "expression"),
    ],
    ids=[
        "bad-toml",
        "missing-field",
        "wrong-type",
        "unknown-vehicle",
        "cycle",
        "unknown-field",
        "bad-expression",
    ],
)
def test_malformed_scenarios_end_in_one_line_with_exit_code_2(tmp_path, capsys, edit, field, words):
    path = write_variant(tmp_path, edit)
    out = tmp_path / "out"
    code, err = run_cli(["run", str(path), "--out", str(out), "--quiet"], capsys)
    assert code == 2
    assert len(err) == 1, err
    line = err[0]
    assert str(path) in line
    assert field in line
    assert words.lower() in line.lower()
    assert not out.exists()  # nothing written for a scenario that never ran


def test_missing_file_and_bad_override(tmp_path, capsys):
    code, err = run_cli(["run", str(tmp_path / "nope.toml"), "--quiet"], capsys)
    assert code == 2 and len(err) == 1 and "nope.toml" in err[0] and "not found" in err[0]
    code, err = run_cli(["run", "--set", "mpc.horizon=-1", "--quiet"], capsys)
    assert code == 2 and len(err) == 1 and "mpc.horizon" in err[0] and "--set" in err[0]
    code, err = run_cli(["run", "--set", "nonsense", "--quiet"], capsys)
    assert code == 2 and len(err) == 1 and "KEY=VALUE" in err[0]


def test_overrides_reach_any_value_and_pi_expressions_parse():
    sc = load_scenario(
        PAPER,
        [
            "faults.f1.enabled=false",
            "formation.tolerance=0.05",
            "vehicles.1.initial=[1, 2, 'pi/2']",
        ],
    )
    assert sc.faults["f1"].enabled is False
    assert sc.formation.tolerance == 0.05
    assert sc.vehicles[1].initial[2] == pytest.approx(1.5707963267948966)
    assert sc.mpc.dw_max == pytest.approx(2 * 3.141592653589793 / 9)


def test_paper_scenario_fills_every_blank_of_table_1():
    raw = tomllib.loads(PAPER.read_text())["mpc"]
    for blank in ("v_max", "rho_x", "rho_y", "rho_theta", "eta", "s_min", "s_max", "ds_max"):
        assert blank in raw


def test_run_writes_metrics_log_and_plot(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["run", "--out", str(out), "--quiet", "--set", "mission.samples=30"])
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    for key in (
        "plant",
        "samples",
        "seed",
        "wall_s",
        "collision_distance",
        "min_separation",
        "initial_settling_samples",
        "faults",
        "reconfigurations",
        "mpc",
        "lan",
    ):
        assert key in metrics
    assert metrics["samples"] == 30
    import xarray as xr

    with xr.open_dataset(out / "trajectory.nc") as ds:
        assert ds.sizes == {"sample": 30, "vehicle": 5}
        for name in (
            "x",
            "y",
            "theta",
            "v",
            "s",
            "w",
            "slot",
            "formation_error",
            "fault_state",
            "time",
        ):
            assert name in ds.variables
        assert ds["time"].encoding["units"] == "seconds since 2025-06-01T00:00:00Z"
        assert ds.attrs["complete"] == 1
    assert (out / "trajectories.png").stat().st_size > 10_000
