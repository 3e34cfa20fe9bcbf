"""Campaigns (uuvsim/sweep.py) and random faults (uuvsim/campaign_faults.py)."""

import json

import pytest

from uuvsim.campaign_faults import generate_faults, parse_fault_spec
from uuvsim.errors import UserError
from uuvsim.scenario import scenario_path
from uuvsim.sweep import (
    build_cases,
    comparable,
    run_dask,
    run_local,
    split_values,
    summarize,
    write_results,
)

NAMES = [f"V{i}" for i in range(1, 6)]
SPEC = "comm=1,recoverable=1,unrecoverable=1"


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


@pytest.fixture(scope="module")
def cases():
    # 2 seeds with random faults, plus a grid point whose horizon 0 makes every case fail
    return build_cases(
        scenario_path("paper_sect5"),
        {"mpc.horizon": ["5", "0"]},
        seeds=2,
        random_faults=parse_fault_spec(SPEC),
        overrides=["mission.samples=30", 'mpc.solver="sqp"'],
    )


def test_small_sweep_same_metrics_on_both_backends_and_errors_recorded(cases, tmp_path):
    pytest.importorskip("dask.distributed")
    local = run_local(cases, workers=2)
    dask = run_dask(cases, workers=2)
    assert comparable(local) == comparable(dask)
    assert [r["status"] for r in local] == ["ok", "ok", "error", "error"]
    assert "mpc.horizon" in local[2]["error"]
    summary = summarize(local)
    assert summary["cases"] == 4 and summary["errors"] == 2 and summary["collisions"] == 0
    written = write_results(local, summary, tmp_path)
    assert all(p.exists() for p in written)
    rows = json.loads((tmp_path / "cases.json").read_text())
    assert [r["case"] for r in rows] == [0, 1, 2, 3]


def test_random_fault_times_fit_short_runs():
    spec = parse_fault_spec(SPEC)
    for samples in (1, 5, 10, 11):
        faults = generate_faults(spec, NAMES, samples, seed=0)
        assert all(0 <= f["start"] < samples for f in faults.values())
    with pytest.raises(UserError, match="start=50:60: expected a range that begins within"):
        generate_faults(parse_fault_spec("comm=1,start=50:60"), NAMES, 30, seed=0)
