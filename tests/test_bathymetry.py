"""A seabed from a bathymetry grid (GEBCO's layout): altimeters see it, a blind glider hits it."""

import json

import numpy as np
import pytest
import xarray as xr

from uuvsim.cli import main
from uuvsim.errors import ScenarioError
from uuvsim.plant.bathymetry import Bathymetry, SeabedConfig
from uuvsim.plant.mujoco import MujocoPlant
from uuvsim.resources import data_dir
from uuvsim.tools.example_ocean import bathymetry_depth

SLOPE = SeabedConfig(file=str(data_dir("scenarios") / "bathymetry_slope.nc"))
ORIGIN = (36.8, -121.9)


def test_the_grid_is_read_from_lat_lon_into_the_missions_metres():
    bed = Bathymetry.from_config(SLOPE, "t", ORIGIN)
    rng = np.random.default_rng(3)
    x, y = rng.uniform(-400, 1300, 50), rng.uniform(-400, 1200, 50)
    # nodes of about 45 m: linear between them, off the surface by up to the slope (0.12) over
    # half a cell where it kinks (the shoal's flat top)
    error = np.abs(bed.depth_at(x, y) - bathymetry_depth(x, y))
    assert error.max() < 0.12 * 45 / 2 and np.median(error) < 0.1
    assert bed.covers(0.0, 0.0) and not bed.covers(5000.0, 0.0)


@pytest.mark.parametrize("where", [(0.0, 0.0), (600.0, 500.0), (-300.0, 900.0), (1200.0, 300.0)])
def test_the_altimeter_reads_the_grid_under_the_glider(where):
    bed = Bathymetry.from_config(SLOPE, "t", ORIGIN)
    plant = MujocoPlant([("g", "slocum", *where, 0.0, 20.0)], seabed_depth=300.0, bathymetry=bed)
    expected = float(bed.depth_at(*where)) - 20.0 - 0.09  # the sensor sits 9 cm below the CB
    assert plant.data.sensordata[plant._altimeter[0]] == pytest.approx(expected, abs=0.5)
    assert plant.vehicle_state(0).altitude == pytest.approx(expected + 0.09, abs=1e-6)


def test_beyond_the_grid_the_seabed_is_the_plane():
    bed = Bathymetry.from_config(SLOPE, "t", ORIGIN)
    plant = MujocoPlant([("g", "slocum", 3000.0, 0.0, 0.0, 150.0)], seabed_depth=200.0,
                        bathymetry=bed)  # fmt: skip
    assert plant.data.sensordata[plant._altimeter[0]] == pytest.approx(50.0 - 0.09, abs=0.02)
    assert plant.seabed_depth_at(3000.0, 0.0) == pytest.approx(200.0)


@pytest.mark.parametrize("blind", [False, True])
def test_over_the_slope_only_a_blind_glider_strikes(tmp_path, blind):
    # the band reaches 120 m and the grid's bottom rises to 36 m: only the altimeters keep the
    # gliders off it (the paper's faults off, so that no frozen glider sinks onto it)
    args = ["run", "paper_sect5_mujoco_slope", "--out", str(tmp_path), "--no-plot", "--quiet",
            "--set", "plant.depth_band_m=[10, 120]", "--set", "mission.samples=30",
            "--set", "faults.f2.enabled=false", "--set", "faults.f3.enabled=false"]  # fmt: skip
    if blind:
        args += ["--set", 'faults.f9={kind="altimeter", vehicle="V4", start=0}']
    main(args)
    struck = {s["vehicle"] for s in json.loads((tmp_path / "metrics.json").read_text())[
        "bottom_strikes"]}  # fmt: skip
    assert struck == ({"V4"} if blind else set())
    with xr.open_dataset(tmp_path / "trajectory.nc") as log:
        altitude = bathymetry_depth(log["x"].values, log["y"].values) - log["depth"].values
        deepest = log["depth"].values.max(axis=0)
    sighted = altitude[:, [0, 1, 2, 4]]
    assert sighted.min() > 5.0 and deepest.max() > 60.0  # deep dives, inflected above the bed


def _grid(path, values, dims=("y", "x"), units="m"):
    coords = {d: (d, np.linspace(-2000.0, 2000.0, values.shape[k]),
                  {"units": "s" if d == "t" else "m"}) for k, d in enumerate(dims)}  # fmt: skip
    xr.Dataset({"elevation": (dims, values, {"units": units})}, coords=coords).to_netcdf(path)
    return SeabedConfig(file=str(path))


@pytest.mark.parametrize(
    "values, dims, units, words",
    [
        (-np.full((3, 4, 4), 80.0), ("t", "y", "x"), "m", "expected both horizontal axes"),
        (np.full((4, 4), 80.0), ("y", "x"), "m", "check seabed.positive"),
        (-np.full((4, 4), 80.0), ("y", "x"), "ft", "'ft'"),
        (np.where(np.eye(4) > 0, np.nan, -80.0), ("y", "x"), "m", "NaNs"),
    ],
)
def test_a_bad_bathymetry_is_refused_naming_the_file_and_the_variable(
    tmp_path, values, dims, units, words
):
    config = _grid(tmp_path / "bed.nc", values, dims, units)
    with pytest.raises(ScenarioError) as err:
        Bathymetry.from_config(config, "m.toml")
    message = str(err.value)
    assert "bed.nc" in message and "elevation" in message and words in message
    assert err.value.field == "seabed.variable"


def test_a_scenario_whose_glider_starts_under_the_bottom_ends_in_one_line(tmp_path, capsys):
    _grid(tmp_path / "shoal.nc", -np.full((4, 4), 5.0))  # 5 m deep: the band starts at 10 m
    code = main(["run", "paper_sect5_mujoco", "--out", str(tmp_path / "o"), "--quiet",
                 "--set", f'seabed={{file="{tmp_path / "shoal.nc"}"}}'])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "seabed.file" in err[0] and "shoal.nc" in err[0]


def test_the_plane_beyond_must_lie_below_the_grid_and_the_kinematic_plant_has_no_seabed(
    tmp_path, capsys
):
    _grid(tmp_path / "deep.nc", -np.full((4, 4), 400.0))
    code = main(["run", "paper_sect5_mujoco", "--out", str(tmp_path / "o"), "--quiet",
                 "--set", f'seabed={{file="{tmp_path / "deep.nc"}"}}'])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "plant.seabed_depth_m" in err[0]
    code = main(["run", "paper_sect5", "--set", f'seabed={{file="{tmp_path / "deep.nc"}"}}'])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "seabed" in err[0]


def test_land_in_the_grid_is_the_shore(tmp_path):
    heights = -np.full((5, 5), 60.0)
    heights[2, 2] = 12.0  # an island 12 m high
    bed = Bathymetry.from_config(_grid(tmp_path / "island.nc", heights), "m.toml")
    assert bed.depth_at(0.0, 0.0) == pytest.approx(0.0) and bed.depth.max() == pytest.approx(60.0)
