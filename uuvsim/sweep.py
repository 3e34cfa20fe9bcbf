"""Campaigns: many cases of a scenario (grid x seeds x random fleets and faults) on a pool or Dask.

A *case* is the scenario with a set of ``--set`` overrides (one point of the grid and a seed) and,
drawn from that seed, optionally a random fleet (replacing the scenario's formation and vehicles)
and random faults (replacing its faults). :func:`run_case`
runs one case and returns its metrics as a flat dict; it never raises, so a case that crashes is a
row with its error and the campaign goes on. Both backends run the same :func:`run_case` in
separate worker processes, and a case depends on nothing but its definition, so the per-case
metrics are the same on either backend (timings aside: :data:`TIMING_COLUMNS`).
"""

from __future__ import annotations

import csv
import itertools
import json
import logging
import time
import traceback
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from uuvsim.campaign_faults import RandomFaultSpec, generate_faults
from uuvsim.campaign_fleets import RandomFleetSpec, bounds_of, generate_fleet
from uuvsim.errors import UserError

#: Columns that measure this machine rather than the case; left out when comparing backends.
TIMING_COLUMNS = ("wall_s", "mpc_median_ms", "mpc_p99_ms", "worker")


@dataclass(frozen=True)
class Case:
    """One run of a campaign: the scenario file and what is overridden in it."""

    index: int
    scenario: str
    overrides: tuple[str, ...]
    seed: int
    grid: dict = field(default_factory=dict)
    faults: dict | None = None  #: random faults drawn for this case (None: the scenario's own)
    fleet: dict | None = None  #: random fleet drawn for this case (None: the scenario's own)


def split_values(text: str) -> list[str]:
    """Split ``V1,V2,...`` at the commas that are not inside brackets or quotes."""
    out, depth, quote, cur = [], 0, None, ""
    for ch in text:
        if quote:
            quote = None if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{(":
            depth += 1
        elif ch in "]})":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append(cur.strip())
            cur = ""
            continue
        cur += ch
    out.append(cur.strip())
    return [v for v in out if v]


def parse_grid(items: Iterable[str]) -> dict[str, list[str]]:
    """``["mpc.rho_theta=0.5,1"]`` -> ``{"mpc.rho_theta": ["0.5", "1"]}``."""
    grid: dict[str, list[str]] = {}
    for item in items:
        key, sep, values = item.partition("=")
        if not sep or not key.strip() or not split_values(values):
            raise UserError(f"--grid: {item!r}: expected KEY=V1,V2,... with a dotted KEY")
        grid[key.strip()] = split_values(values)
    return grid


def build_cases(
    scenario: str | Path,
    grid: dict[str, list[str]] | None = None,
    seeds: int = 1,
    random_faults: RandomFaultSpec | None = None,
    overrides: Iterable[str] = (),
    random_fleets: RandomFleetSpec | None = None,
) -> list[Case]:
    """Every combination of the grid with seeds ``base, base + 1, ...`` (the scenario's seed).

    With ``random_fleets`` and ``random_faults`` each case's fleet and faults are drawn from its
    seed (its grid point does not change them, so the grid compares like with like); the faults
    fall on any vehicle of the case's fleet, the main leader included.
    """
    from uuvsim.scenario import load_scenario

    base = load_scenario(scenario, list(overrides))
    bounds = bounds_of(base) if random_fleets is not None else None
    grid = grid or {}
    keys = list(grid)
    cases = []
    for point in itertools.product(*(grid[k] for k in keys)):
        for s in range(max(seeds, 1)):
            seed = base.seed + s
            case_overrides = list(overrides) + [
                f"{k}={v}" for k, v in zip(keys, point, strict=True)
            ]
            case_overrides.append(f"seed={seed}")
            fleet = None if bounds is None else generate_fleet(random_fleets, bounds, seed)
            names = base.vehicle_names if fleet is None else [v["name"] for v in fleet["vehicles"]]
            faults = None
            if random_faults is not None:
                faults = generate_faults(random_faults, names, base.mission.samples, seed)
            cases.append(
                Case(
                    len(cases),
                    str(scenario),
                    tuple(case_overrides),
                    seed,
                    dict(zip(keys, point, strict=True)),
                    faults,
                    fleet,
                )
            )
    return cases


def case_scenario(case: Case):
    """The validated scenario of ``case``: its overrides, then its drawn fleet and faults."""
    from uuvsim.scenario import load_scenario, scenario_from_dict

    scenario = load_scenario(case.scenario, list(case.overrides))
    if case.fleet is None and case.faults is None:
        return scenario
    data = scenario.model_dump()
    if case.fleet is not None:
        first = data["vehicles"][0]  # every vehicle is of the base fleet's first one's model
        common = {"model": first["model"], "depth_m": first["depth_m"]}
        data["formation"]["slots"] = case.fleet["slots"]
        data["vehicles"] = [{**common, **v} for v in case.fleet["vehicles"]]
    if case.faults is not None:
        data["faults"] = case.faults
    return scenario_from_dict(data, f"{scenario.source} (case {case.index}, seed {case.seed})")


def run_case(case: Case) -> dict:
    """Run one case; its metrics as a flat dict. Never raises: an error is ``status = "error"``."""
    import os

    row = {"case": case.index, "seed": case.seed, **{f"grid.{k}": v for k, v in case.grid.items()}}
    row["faults"] = json.dumps(case.faults, sort_keys=True) if case.faults is not None else ""
    if case.fleet is not None:
        row["fleet_shape"] = case.fleet["shape"]
        row["fleet_size"] = len(case.fleet["vehicles"])
        row["fleet"] = json.dumps(case.fleet["slots"])
    row["worker"] = os.getpid()
    t0 = time.perf_counter()
    try:
        from uuvsim.report import compute_metrics
        from uuvsim.simulation import Simulation

        result = Simulation(case_scenario(case)).run()
        row.update(case_metrics(compute_metrics(result)))
        row["status"] = "ok" if result.interrupted is None else "stopped"
        row["error"] = result.interrupted or ""
    except Exception as err:  # a crashing case is data, not the end of the campaign
        row["status"] = "error"
        row["error"] = f"{type(err).__name__}: {err}".strip()
        row["traceback"] = traceback.format_exc(limit=6)
    row["wall_s"] = time.perf_counter() - t0
    return row


def case_metrics(m: dict) -> dict:
    """The per-case columns from a run's ``metrics.json`` dict."""
    recs = m.get("reconfigurations", [])
    settling = [r["settling_samples"] for r in recs]
    mpc = m.get("mpc", {})
    still = m.get("standstill") or {}
    return {
        "samples": m["samples"],
        "complete": m.get("complete"),
        "min_separation": m["min_separation"],
        "min_separation_3d": m["min_separation_3d"],
        "collision_distance": m["collision_distance"],
        # depth counts: a glider passing far below another has not come near it
        "collision": bool(m["min_separation_3d"] < m["collision_distance"]),
        "initial_settling": m["initial_settling_samples"],
        "reconfigurations": len(recs),
        "reformed": sum(s is not None for s in settling),
        "max_settling": max((s for s in settling if s is not None), default=None),
        "settling": json.dumps(settling),
        "agreed": all(r.get("agreed", True) for r in recs),
        "drops": len(m.get("drops", [])),
        "mission_delay_s": m.get("mission_delay_s", 0.0),
        "standstill_samples": still.get("samples", 0),
        "standstill_longest": still.get("longest", 0),
        "mpc_solves": mpc.get("solves"),
        "mpc_failures": mpc.get("failures"),
        "mpc_fallbacks": mpc.get("fallbacks"),
        "mpc_evasions": mpc.get("evasions"),
        "mpc_deadlock_breaks": mpc.get("deadlock_breaks"),
        "mpc_median_ms": mpc.get("median_ms"),
        "mpc_p99_ms": mpc.get("p99_ms"),
    }


def run_local(
    cases: list[Case], workers: int | None = None, progress: Callable[[], None] | None = None
) -> list[dict]:
    """Run the cases on a pool of worker processes; rows in case order."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    rows: dict[int, dict] = {}
    # spawn: workers start clean instead of inheriting the parent's CasADi and thread state
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        futures = {pool.submit(run_case, c): c for c in cases}
        for fut in as_completed(futures):
            case = futures[fut]
            rows[case.index] = _result_or_error(fut, case)
            if progress:
                progress()
    return [rows[c.index] for c in cases]


def run_dask(
    cases: list[Case],
    scheduler: str | None = None,
    workers: int | None = None,
    progress: Callable[[], None] | None = None,
) -> list[dict]:
    """Run the cases on Dask distributed: a ``LocalCluster``, or the scheduler at ``scheduler``."""
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise UserError(
            "--backend dask needs dask[distributed]: pip install 'uuvsim[dask]'"
        ) from None
    cluster = None
    # the in-process scheduler logs its life at INFO; keep that for -v (the root logger at INFO)
    dask_log = logging.getLogger("distributed")
    dask_level = dask_log.level
    if not logging.getLogger().isEnabledFor(logging.INFO):
        dask_log.setLevel(logging.WARNING)
    if scheduler is None:
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,  # one case per process: the solvers are not thread-parallel
            processes=True,
            dashboard_address=None,
        )
        client = Client(cluster)
    else:
        client = Client(scheduler)
    rows: dict[int, dict] = {}
    try:
        futures = client.map(run_case, cases, pure=False)
        by_key = {f.key: c for f, c in zip(futures, cases, strict=True)}
        for fut in as_completed(futures):
            case = by_key[fut.key]
            rows[case.index] = _result_or_error(fut, case)
            if progress:
                progress()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
        dask_log.setLevel(dask_level)
    return [rows[c.index] for c in cases]


def _result_or_error(future, case: Case) -> dict:
    """The case's row, or an error row if its worker died before returning one."""
    try:
        return future.result()
    except Exception as err:
        return {
            "case": case.index,
            "seed": case.seed,
            **{f"grid.{k}": v for k, v in case.grid.items()},
            "status": "error",
            "error": f"worker failed: {type(err).__name__}: {err}",
        }


REFORM_WITHIN = (20, 25, 30)  #: samples: the re-formation deadlines the summary counts against


def summarize(rows: list[dict]) -> dict:
    """Success rates, re-formation rate and the distributions of a campaign's results."""
    ok = [r for r in rows if r.get("status") == "ok"]
    settle = [
        s for r in ok for s in json.loads(r["settling"]) if s is not None
    ]  # per reconfiguration
    recs = sum(r["reconfigurations"] for r in ok)
    reformed = sum(r["reformed"] for r in ok)
    seps = [r["min_separation"] for r in ok]
    seps_3d = [r["min_separation_3d"] for r in ok]
    initial = [r["initial_settling"] for r in ok]
    success = [
        r
        for r in ok
        if not r["collision"]
        and r["initial_settling"] is not None
        and r["reformed"] == r["reconfigurations"]
    ]

    def dist(values):
        if not values:
            return None
        v = np.asarray(values, float)
        return {
            "min": float(v.min()),
            "median": float(np.median(v)),
            "p90": float(np.percentile(v, 90)),
            "max": float(v.max()),
        }

    return {
        "cases": len(rows),
        "completed": len(ok),
        "errors": len(rows) - len(ok),
        "success_rate": len(success) / len(rows) if rows else None,
        "collisions": sum(bool(r["collision"]) for r in ok),
        "horizontal_close_approaches": sum(
            r["min_separation"] < r["collision_distance"] for r in ok
        ),
        "reconfigurations": recs,
        "reformation_rate": reformed / recs if recs else None,
        # the share of the reconfigurations re-formed within 20, 25, 30 samples
        "reformed_within": {
            str(n): (sum(x <= n for x in settle) / recs if recs else None) for n in REFORM_WITHIN
        },
        "mission_delay_s": dist([r.get("mission_delay_s") or 0.0 for r in ok]),
        "settling_samples": dist(settle),
        "initial_settling_samples": dist([s for s in initial if s is not None]),
        "initial_formation_reached": sum(s is not None for s in initial),
        "min_separation": dist(seps),
        "min_separation_3d": dist(seps_3d),
        "solver_failures": sum(r["mpc_failures"] or 0 for r in ok),
        "cases_with_solver_failures": sum(bool(r["mpc_failures"]) for r in ok),
        "standstill_cases": sum(bool(r["standstill_samples"]) for r in ok),
        "standstill_cases_over_5": sum(r["standstill_longest"] > 5 for r in ok),
        "standstill_longest": max((r["standstill_longest"] for r in ok), default=0),
        "deadlock_breaks": sum(r["mpc_deadlock_breaks"] or 0 for r in ok),
        "disagreements": sum(not r["agreed"] for r in ok),
        "error_messages": sorted({r.get("error", "") for r in rows if r.get("status") != "ok"}),
    }


def write_results(rows: list[dict], summary: dict, out: Path, plot: bool = True) -> list[Path]:
    """``cases.csv``, ``cases.json``, ``summary.json`` and the plots into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    columns: list[str] = []
    for r in rows:
        columns += [k for k in r if k not in columns and k != "traceback"]
    written = [out / "cases.csv", out / "cases.json", out / "summary.json"]
    with open(written[0], "w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, columns, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    written[1].write_text(json.dumps(rows, indent=1, default=str), encoding="utf-8")
    written[2].write_text(json.dumps(summary, indent=1), encoding="utf-8")
    if plot:
        written.append(_plot(rows, out / "summary.png"))
    return written


def _plot(rows: list[dict], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r.get("status") == "ok"]
    settle = [s for r in ok for s in json.loads(r["settling"]) if s is not None]
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    axes[0].hist(settle, bins=range(0, max(settle, default=1) + 2), color="tab:blue")
    axes[0].set(xlabel="samples to re-form after a reconfiguration", ylabel="reconfigurations")
    seps = [r["min_separation_3d"] for r in ok]
    axes[1].hist(seps, bins=30, color="tab:green")
    if ok:
        axes[1].axvline(ok[0]["collision_distance"], color="tab:red", label="collision distance")
        axes[1].legend()
    axes[1].set(xlabel="minimum separation in 3-D [formation units]", ylabel="cases")
    fails = [r["mpc_failures"] or 0 for r in ok]
    axes[2].hist(fails, bins=range(0, max(fails, default=1) + 2), color="tab:orange")
    axes[2].set(xlabel="ND-MPC solver failures per case", ylabel="cases")
    fig.suptitle(f"{len(rows)} cases, {len(rows) - len(ok)} errors")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def comparable(rows: list[dict]) -> list[dict]:
    """The rows without the timing columns, for comparing two runs of the same campaign."""
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]
