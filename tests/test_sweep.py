"""Campaigns (uuvsim/campaign/): random faults, cases as data, both backends, stored results."""

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from uuvsim.campaign import Workers, run_campaign
from uuvsim.campaign.backends import run_dask, run_local
from uuvsim.campaign.cases import FILE_PREFIX, build_cases, run_case, split_values
from uuvsim.campaign.random_faults import generate_faults, parse_fault_spec
from uuvsim.campaign.summary import comparable, summarize
from uuvsim.errors import EXIT_CASES_FAILED, UserError
from uuvsim.resources import data_dir
from uuvsim.scenario import scenario_path

NAMES = [f"V{i}" for i in range(1, 6)]
SPEC = "comm=1,recoverable=1,unrecoverable=1"
SHORT = ["mission.samples=30", 'mpc.solver="sqp"']


def test_random_faults_are_deterministic_by_seed():
    spec = parse_fault_spec(SPEC)
    a = generate_faults(spec, NAMES, 121, seed=3)
    assert a == generate_faults(spec, NAMES, 121, seed=3)
    assert a != generate_faults(spec, NAMES, 121, seed=4)
    kinds = sorted((f["kind"], f["recoverable"]) for f in a.values())
    assert kinds == [("communication", True), ("vehicle", False), ("vehicle", True)]
    assert len({f["vehicle"] for f in a.values()}) == 3  # distinct vehicles
    assert all(10 <= f["start"] <= 86 for f in a.values())


def test_fault_spec_errors_name_the_key():
    with pytest.raises(UserError, match="expected KEY=VALUE"):
        parse_fault_spec("sensors=2")
    with pytest.raises(UserError, match="start=9:3: expected"):
        parse_fault_spec("comm=1,start=9:3")


def test_grid_values_split_outside_brackets():
    assert split_values('[1,2,"pi/2"],[3,4,0]') == ['[1,2,"pi/2"]', "[3,4,0]"]


def test_random_fault_times_fit_short_runs():
    spec = parse_fault_spec(SPEC)
    for samples in (1, 5, 10, 11):
        faults = generate_faults(spec, NAMES, samples, seed=0)
        assert all(0 <= f["start"] < samples for f in faults.values())
    with pytest.raises(UserError, match="start=50:60: expected a range that begins within"):
        generate_faults(parse_fault_spec("comm=1,start=50:60"), NAMES, 30, seed=0)


def test_a_bad_grid_value_stops_the_campaign_before_any_case_runs():
    with pytest.raises(UserError, match="mpc.horizon"):
        build_cases(scenario_path("paper_sect5"), {"mpc.horizon": ["5", "0"]}, overrides=SHORT)


# -- cases as data -----------------------------------------------------------------------------


def write_current(path: Path) -> Path:
    """A gridded current over the paper's area: 2 cm/s east, growing to the north."""
    x = np.array([0.0, 2500.0, 5000.0])
    y = np.array([-1000.0, 2000.0, 5000.0])
    X, Y = np.meshgrid(x, y, indexing="ij")
    u, v = 0.02 + 1e-5 * Y, 0.005 + 0 * X
    xr.Dataset({"u": (("x", "y"), u), "v": (("x", "y"), v)}, coords={"x": x, "y": y}).to_netcdf(
        path
    )
    return path


def write_child_scenario(folder: Path) -> Path:
    """``child.toml`` basing on a copy of paper_sect5, with a gridded current beside it."""
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy(data_dir("scenarios") / "paper_sect5.toml", folder / "base.toml")
    write_current(folder / "current.nc")
    (folder / "child.toml").write_text(
        'base = "base.toml"\nname = "child"\n\n[current]\nkind = "grid"\nfile = "current.nc"\n',
        encoding="utf-8",
    )
    return folder / "child.toml"


@pytest.fixture
def child_campaign(tmp_path, monkeypatch):
    write_child_scenario(tmp_path / "scen")
    monkeypatch.chdir(tmp_path / "scen")  # a relative scenario path, as a user types it
    return build_cases("child.toml", seeds=2, random_faults=parse_fault_spec(SPEC), overrides=SHORT)


def test_a_case_carries_its_scenario_and_files_not_paths(child_campaign, tmp_path, monkeypatch):
    case = child_campaign.cases[0]
    assert case.scenario["current"]["file"].startswith(FILE_PREFIX)
    assert "scen" not in json.dumps(case.scenario)  # no path of the client's disk
    assert list(child_campaign.files.values()) == [(tmp_path / "scen/current.nc").read_bytes()]
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    shutil.rmtree(tmp_path / "scen")  # the worker has nothing of the client's disk
    with_current = run_case(case, child_campaign.files)
    assert with_current["status"] == "ok", with_current.get("error")
    # the current is flown: without it the same case ends elsewhere
    still = replace(case, scenario={**case.scenario, "current": None})
    assert comparable([run_case(still)]) != comparable([with_current])
    # the file's content is needed, and a worker with other code refuses the case
    assert "not sent" in run_case(case, {})["error"]
    other = run_case(replace(case, code="uuvsim 0.0.0 (000000000000)"), child_campaign.files)
    assert other["status"] == "error" and "install the same uuvsim" in other["error"]


def test_same_metrics_on_both_backends(child_campaign):
    pytest.importorskip("dask.distributed")
    local = run_local(child_campaign, workers=2)
    dask = run_dask(child_campaign, workers=2)
    assert [r["status"] for r in local] == ["ok", "ok"]
    assert comparable(local) == comparable(dask)


# -- the campaign's folder: rows stored as they end, resume, exit status -----------------------


def sweep(*args, cwd=None, **kwargs):
    command = [sys.executable, "-m", "uuvsim.cli", "sweep", *args]
    return subprocess.run(command, cwd=cwd, capture_output=True, text=True, **kwargs)


def test_a_sweep_with_a_failing_case_exits_3_and_keeps_the_others(tmp_path):
    folder = tmp_path / "scen"
    write_child_scenario(folder)
    (folder / "broken.nc").write_bytes(b"not a NetCDF file")
    args = ["child.toml", "--seeds", "2", "--set", "mission.samples=10", "--no-plot"]
    grid = ["--grid", 'current.file="current.nc","broken.nc"']
    done = sweep(*args, *grid, "--out", str(tmp_path / "out"), cwd=folder)
    assert done.returncode == EXIT_CASES_FAILED, done.stderr
    assert "completed with errors: 2 of 4 cases" in done.stderr and "current.file" in done.stderr
    rows = json.loads((tmp_path / "out/cases.json").read_text())
    assert [r["status"] for r in rows] == ["ok", "ok", "error", "error"]


def test_out_is_checked_before_any_work_and_never_overwritten(tmp_path):
    taken = tmp_path / "file"
    taken.write_text("results of yesterday")
    bad = sweep("paper_sect5", "--out", str(taken))
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "--out" in bad.stderr
    assert taken.read_text() == "results of yesterday"
    out = tmp_path / "out"
    first = sweep("paper_sect5", "--set", "mission.samples=5", "--no-plot", "--out", str(out))
    assert first.returncode == 0, first.stderr
    again = sweep("paper_sect5", "--set", "mission.samples=5", "--out", str(out))
    assert again.returncode == 2 and "--resume" in again.stderr
    other = sweep("paper_sect5", "--set", "mission.samples=6", "--resume", str(out))
    assert other.returncode == 2 and "another" in other.stderr


def _wait_for_rows(path: Path, n: int, process, timeout=240.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end and process.poll() is None:
        if path.exists() and path.read_text().count("\n") >= n:
            return
        time.sleep(0.2)
    raise AssertionError(f"{path}: fewer than {n} rows ({process.poll()=})")


def test_an_interrupted_sweep_resumed_gives_the_same_summary(tmp_path):
    args = ["paper_sect5", "--seeds", "5", "--random-faults", SPEC, "--workers", "2", "--no-plot"]
    args += ["--set", "mission.samples=20"]
    straight = sweep(*args, "--out", str(tmp_path / "straight"))
    assert straight.returncode == 0, straight.stderr
    # the same campaign, killed (the whole process group, as a crash would) after 2 cases
    cut = tmp_path / "cut"
    command = [sys.executable, "-m", "uuvsim.cli", "sweep", *args, "--out", str(cut)]
    process = subprocess.Popen(command, start_new_session=True, stderr=subprocess.DEVNULL)
    try:
        _wait_for_rows(cut / "cases.jsonl", 2, process)
    finally:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    stored = (cut / "cases.jsonl").read_text().count("\n")
    assert 2 <= stored < 5 and not (cut / "summary.json").exists()
    resumed = sweep(*args, "--resume", str(cut))
    assert resumed.returncode == 0, resumed.stderr
    assert f"{stored} cases already in" in resumed.stderr
    summary = (cut / "summary.json").read_text()
    assert summary == (tmp_path / "straight/summary.json").read_text()
    runs = json.loads((cut / "campaign.json").read_text())["runs"]
    assert [r["cases_run"] for r in runs] == [5 - stored]  # the killed run never recorded its end
    # cases.csv: one value per cell, the faults and settling in columns of their own
    with open(cut / "cases.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    assert {"fault_r1_kind", "fault_r3_vehicle", "settling_1"} <= set(table[0])
    assert not any(str(v).startswith(("[", "{")) for row in table for v in row.values())


def test_kept_logs_are_sent_back_by_the_workers(tmp_path):
    campaign = build_cases(scenario_path("paper_sect5"), seeds=2, overrides=["mission.samples=8"])
    campaign.keep_logs = True
    rows, summary, run = run_campaign(campaign, tmp_path, Workers(count=2), plot=False)
    assert summary["completed"] == 2 and run["cases_run"] == 2
    for row in rows:
        folder = tmp_path / "cases" / f"{row['case']:04d}"
        metrics = json.loads((folder / "metrics.json").read_text())
        assert metrics["min_separation"] == row["min_separation"]
        with xr.open_dataset(folder / "trajectory.nc") as log:
            assert log.sizes["sample"] == 8
    assert summarize(rows) == summary


def test_re_formation_is_judged_only_where_the_formation_was_left_alone_long_enough():
    # three reconfigurations: re-formed in 10 with 40 samples to spare; knocked off again after 8
    # samples, never re-formed; re-formed in 30 with 30 samples before the next fault
    row = {
        "status": "ok",
        "settling": json.dumps([10, None, 30]),
        "undisturbed": json.dumps([40, 8, 30]),
        "reconfigurations": 3,
        "reformed": 2,
        "collision": False,
        "collision_distance": 0.3,
        "min_separation": 1.0,
        "min_separation_3d": 1.0,
        "initial_settling": 5,
        "agreed": True,
        "standstill_samples": 0,
        "standstill_longest": 0,
        "mpc_failures": 0,
        "mpc_deadlock_breaks": 0,
    }
    s = summarize([row])
    assert s["reformed_within"] == {"20": 1 / 3, "25": 1 / 3, "30": 2 / 3}
    judged = s["reformed_within_undisturbed"]
    assert judged["25"] == {"share": 0.5, "reconfigurations": 2}
    assert judged["30"] == {"share": 1.0, "reconfigurations": 2}
