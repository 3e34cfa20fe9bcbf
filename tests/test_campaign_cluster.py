"""A campaign on a real Dask cluster: a scheduler and two workers started on their own.

The scheduler and the workers run in a working directory of their own, as on other hosts: they
share nothing with the client but the installed uuvsim. The sweep is given a relative scenario
path with a ``base`` and a gridded current, and its per-case metrics must equal the local pool's.
"""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from tests.test_sweep import SPEC, write_child_scenario
from uuvsim.campaign import cases as campaign_cases
from uuvsim.campaign.backends import run_dask, run_local
from uuvsim.campaign.cases import build_cases
from uuvsim.campaign.random_faults import parse_fault_spec
from uuvsim.campaign.summary import comparable
from uuvsim.errors import UserError

distributed = pytest.importorskip("dask.distributed")

OVERRIDES = ["mission.samples=30", 'mpc.solver="sqp"']


def _start(args, cwd, log):
    command = [sys.executable, "-m", "dask", *args]
    out = open(log, "w")  # noqa: SIM115 (closed with the process)
    return subprocess.Popen(command, cwd=cwd, stdout=out, stderr=out, start_new_session=True)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """``dask scheduler`` and two ``dask worker`` processes in a folder of their own."""
    home = tmp_path_factory.mktemp("cluster-home")
    scheduler_file = home / "scheduler.json"
    processes = [
        _start(
            ["scheduler", "--port", "0", "--no-dashboard", "--scheduler-file", str(scheduler_file)],
            home,
            home / "scheduler.log",
        )
    ]
    try:
        end = time.monotonic() + 60
        while not scheduler_file.exists() and time.monotonic() < end:
            time.sleep(0.2)
        address = json.loads(scheduler_file.read_text())["address"]
        worker = ["worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard"]
        workers = [_start(worker, home, home / f"worker{i}.log") for i in range(2)]
        processes += workers
        with distributed.Client(address) as client:
            client.wait_for_workers(2, timeout=120)
        yield {"address": address, "workers": workers, "home": home}
    finally:
        for p in processes:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
            p.wait()


@pytest.fixture
def client_folder(tmp_path, monkeypatch):
    write_child_scenario(tmp_path / "scen")
    monkeypatch.chdir(tmp_path / "scen")
    return tmp_path / "scen"


def _local_rows(seeds):
    campaign = build_cases(
        "child.toml", seeds=seeds, random_faults=parse_fault_spec(SPEC), overrides=OVERRIDES
    )
    return run_local(campaign, workers=2)


def _sweep(cluster, seeds, out):
    command = [sys.executable, "-m", "uuvsim.cli", "sweep", "child.toml", "--seeds", str(seeds)]
    command += ["--random-faults", SPEC, "--backend", "dask", "--scheduler", cluster["address"]]
    for item in OVERRIDES:
        command += ["--set", item]
    return command + ["--no-plot", "--out", str(out)]


def test_a_relative_scenario_with_base_and_current_runs_on_separate_workers(cluster, client_folder):
    done = subprocess.run(_sweep(cluster, 3, "out"), capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    rows = json.loads((client_folder / "out/cases.json").read_text())
    assert [r["status"] for r in rows] == ["ok"] * 3
    assert {r["worker"].split(":")[1] for r in rows} <= {str(p.pid) for p in cluster["workers"]}
    assert comparable(rows) == comparable(_local_rows(3))
    assert not list(cluster["home"].glob("*.toml"))  # the workers were sent no file to read


def test_a_worker_killed_mid_campaign_loses_no_case(cluster, client_folder):
    process = subprocess.Popen(_sweep(cluster, 6, "out"), stderr=subprocess.PIPE, text=True)
    rows_file = client_folder / "out/cases.jsonl"
    end = time.monotonic() + 300
    while not (rows_file.exists() and rows_file.read_text().count("\n") >= 1):
        assert time.monotonic() < end and process.poll() is None
        time.sleep(0.1)
    victim = cluster["workers"][0]
    os.killpg(victim.pid, signal.SIGKILL)  # mid-campaign: both workers have a case in hand
    victim.wait()
    _, stderr = process.communicate(timeout=600)
    assert process.returncode == 0, stderr
    rows = json.loads((client_folder / "out/cases.json").read_text())
    assert [r["status"] for r in rows] == ["ok"] * 6
    assert comparable(rows) == comparable(_local_rows(6))


def test_a_worker_with_other_code_is_refused_before_any_case(cluster, client_folder, monkeypatch):
    monkeypatch.setattr(campaign_cases, "_CODE_VERSION", "uuvsim 0.0.0 (000000000000)")
    campaign = build_cases("child.toml", overrides=OVERRIDES)
    with pytest.raises(UserError, match="install the same uuvsim on every worker"):
        run_dask(campaign, scheduler=cluster["address"])
