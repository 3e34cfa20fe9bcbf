"""The run's NetCDF log meets CF-1.8 and ACDD-1.3 and is placed on Earth (output/record.py)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyproj
import pytest
import xarray as xr

from tests.conftest import PUBLISHED_METADATA
from uuvsim.output.run_files import write_outputs
from uuvsim.scenario import load_scenario, scenario_path
from uuvsim.simulation import Simulation

PUBLISHED = PUBLISHED_METADATA


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    overrides = ["mission.samples=20", "mission.origin.lat=43.1", "mission.origin.lon=5.9"]
    overrides += ['mission.start_time="2024-03-05T06:00:00Z"', *PUBLISHED]
    scenario = load_scenario(scenario_path("paper_sect5"), overrides)
    write_outputs(Simulation(scenario).run(), out, plot=False)
    return out / "trajectory.nc"


def check(path: Path, test: str) -> dict:
    """compliance-checker's JSON report of ``test`` on ``path``."""
    report = path.with_suffix(f".{test.replace(':', '')}.json")
    checker = Path(sys.executable).with_name("compliance-checker")
    subprocess.run(
        [str(checker), "--test", test, "--format", "json", "-o", str(report), str(path)],
        capture_output=True,
        check=False,
    )
    return next(iter(json.loads(report.read_text()).values()))


def failures(result: dict, priority: str) -> list[str]:
    return [f"{c['name']}: {c['msgs']}" for c in result[priority] if c["value"][0] != c["value"][1]]


def test_cf_1_8_has_no_errors(log):
    result = check(log, "cf:1.8")
    assert failures(result, "high_priorities") == []


def test_acdd_scores_at_least_90_percent(log):
    result = check(log, "acdd")
    assert result["scored_points"] / result["possible_points"] >= 0.9, failures(
        result, "high_priorities"
    ) + failures(result, "medium_priorities")


def test_positions_are_latitude_and_longitude_about_the_origin(log):
    with xr.open_dataset(log) as ds:
        x, y = ds["x"].values, ds["y"].values
        lat, lon = ds["latitude"].values, ds["longitude"].values
        assert ds["crs"].attrs["grid_mapping_name"] == "azimuthal_equidistant"
        assert ds["x"].attrs["grid_mapping"] == "crs"
    # an azimuthal equidistant projection keeps distances and bearings from its centre
    geod = pyproj.Geod(ellps="WGS84")
    bearing, _, distance = geod.inv(
        np.full(x.size, 5.9), np.full(x.size, 43.1), lon.ravel(), lat.ravel()
    )
    np.testing.assert_allclose(distance, np.hypot(x, y).ravel(), rtol=1e-9)
    np.testing.assert_allclose(np.radians(bearing), np.arctan2(x, y).ravel(), atol=1e-9)


def test_time_is_seconds_since_the_mission_start(log):
    with xr.open_dataset(log, decode_times=False) as raw:
        assert raw["time"].attrs["units"] == "seconds since 2024-03-05T06:00:00Z"
    with xr.open_dataset(log) as ds:
        assert ds["time"].values[0] == np.datetime64("2024-03-05T06:00:00")
        assert ds["time"].values[-1] == np.datetime64("2024-03-05T06:00:00") + np.timedelta64(
            19 * 100, "s"
        )
        assert ds.attrs["time_coverage_end"] == "2024-03-05T06:31:40Z"
        assert ds.sizes["vehicle"] == 5 and list(ds["vehicle_name"].values) == [
            f"V{i}" for i in range(1, 6)
        ]
