"""IOOS Glider DAC export (uuvsim/output/glider_dac.py): each profile passes the DAC's checker.

The checker (cc-plugin-glider) fetches NCEI's vocabularies over the network when it starts; here
it reads the copies it ships for its own tests, so that the check runs offline.
"""

import json
import os
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
import xarray as xr

from tests.conftest import PUBLISHED_METADATA
from uuvsim.cli import main
from uuvsim.output.glider_dac import profiles

plugin = pytest.importorskip("cc_plugin_glider")
TABLES = Path(plugin.__file__).parent / "tests" / "data"

PUBLISHED = PUBLISHED_METADATA


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    run = tmp_path_factory.mktemp("run")
    argv = ["run", "paper_sect5_mujoco", "--quiet", "--no-plot", "--out", str(run)]
    argv += ["--set", "mission.samples=30"]
    for item in PUBLISHED:
        argv += ["--set", item]
    main(argv)  # 30 samples are too few to form (exit 4): the log is what matters here
    out = tmp_path_factory.mktemp("dac")
    assert main(["export", str(run), "--format", "ioos-dac", "--out", str(out), "--quiet"]) == 0
    return run, sorted(out.glob("*.nc"))


class _Page:
    def __init__(self, text):
        self.text, self.content = text, text.encode()

    def raise_for_status(self):
        pass


def _offline_tables(url, *args, **kwargs):
    name = "ncei_metadata.xml" if "IOOS-NGDAC" in url else "seanames.xml"
    return _Page((TABLES / name).read_text(encoding="utf8"))


def gliderdac(path: Path, report: Path) -> tuple[bool, dict]:
    from compliance_checker.runner import CheckSuite, ComplianceChecker

    with mock.patch("requests.get", _offline_tables):
        CheckSuite().load_all_available_checkers()
        passed, _ = ComplianceChecker.run_checker(
            str(path),
            ["gliderdac"],
            0,
            "normal",
            output_filename=str(report),
            output_format="json",
        )
    return passed, json.loads(report.read_text())["gliderdac"]


def test_every_profile_passes_the_glider_dac_check(exported, tmp_path):
    _, files = exported
    assert len(files) >= 10
    for path in files:
        passed, result = gliderdac(path, tmp_path / "report.json")
        failed = [
            (c["name"], c["msgs"])
            for c in result["high_priorities"] + result["medium_priorities"]
            if c["value"][0] != c["value"][1]
        ]
        assert passed and failed == [], (path.name, failed)


def test_the_profiles_are_the_dives_and_climbs_of_the_log(exported):
    run, files = exported
    with xr.open_dataset(run / "trajectory.nc") as log:
        names = list(log["vehicle_name"].values.astype(str))
        depth = log["depth"].values
    for i, name in enumerate(names):
        own = [f for f in files if f.name.startswith(f"{name}-")]
        assert len(own) == len(profiles(depth[:, i])) > 0
        for number, path in enumerate(own, 1):
            with xr.open_dataset(path, decode_times=False) as p:
                z, t = p["depth"].values, p["time"].values
                assert int(p["profile_id"]) == number
                assert np.all(np.diff(t) > 0)
                steps = np.sign(np.diff(z))
                assert np.all(steps == steps[0]) and abs(z[-1] - z[0]) >= 2.0
                assert np.isclose(p["pressure"].values, 1025 * 9.81 * z / 1e4).all()
                assert np.isnan(p["temperature"].values).all()  # no CTD is simulated


def test_a_kinematic_run_has_no_profile_to_export(tmp_path, capsys):
    run = tmp_path / "run"
    main(["run", "--quiet", "--no-plot", "--out", str(run), "--set", "mission.samples=5"])
    capsys.readouterr()  # the run's own warnings
    code = main(["export", str(run), "--out", str(tmp_path / "dac")])
    err = capsys.readouterr().err
    assert code == 2 and "depth: expected dives or climbs" in err and err.count("\n") == 1
    assert main(["export", str(tmp_path / "nowhere"), "--out", str(tmp_path / "d")]) == 2
    assert "trajectory.nc: not found" in capsys.readouterr().err
    assert not os.listdir(tmp_path / "dac")
    (run / "trajectory.nc").write_text("not NetCDF")
    assert main(["export", str(run), "--out", str(tmp_path / "e")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "expected a uuvsim NetCDF log" in err
