"""What a campaign's rows add up to: ``summary.json``, ``cases.csv``, ``cases.json`` and a plot.

:func:`summarize` depends only on the rows (no timings, no backend), so a campaign run straight
through, resumed after an interruption, or run on another backend gives the same ``summary.json``.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

#: Columns that measure this machine rather than the case; left out when comparing backends.
TIMING_COLUMNS = ("wall_s", "mpc_median_ms", "mpc_p99_ms", "worker", "worker_peak_rss_mb")

REFORM_WITHIN = (20, 25, 30)  #: samples: the re-formation deadlines the summary counts against
PER_RECONFIGURATION = ("settling", "undisturbed")  #: row columns holding a JSON list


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
        # the same among the reconfigurations left that long before the next fault or
        # reconfiguration: a formation knocked off again before the deadline cannot be judged
        "reformed_within_undisturbed": _within_undisturbed(ok),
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


def flat_row(row: dict) -> dict:
    """A row as ``cases.csv`` holds it: one value per column, no JSON inside a cell.

    ``settling`` becomes ``settling_1``, ``settling_2`` ... (one per reconfiguration, empty:
    never), ``undisturbed`` likewise, ``faults`` becomes ``fault_<name>_<field>``; the fleet's
    slots and the traceback stay in ``cases.json`` only.
    """
    flat = {}
    for key, value in row.items():
        if key in ("traceback", "fleet"):
            continue
        if key in PER_RECONFIGURATION and value:
            for i, samples in enumerate(json.loads(value), 1):
                flat[f"{key}_{i}"] = "" if samples is None else samples
        elif key == "faults" and value:
            for name, fault in json.loads(value).items():
                for field, v in fault.items():
                    flat[f"fault_{name}_{field}"] = "" if v is None else v
        elif key not in (*PER_RECONFIGURATION, "faults"):
            flat[key] = value
    return flat


def write_results(rows: list[dict], summary: dict, out: Path, plot: bool = True) -> list[Path]:
    """``cases.csv``, ``cases.json``, ``summary.json`` and the plots into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    flat = [flat_row(r) for r in rows]
    columns: list[str] = []
    for r in flat:
        columns += [k for k in r if k not in columns]
    written = [out / "cases.csv", out / "cases.json", out / "summary.json"]
    with open(written[0], "w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, columns, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(flat)
    written[1].write_text(json.dumps(rows, indent=1, default=str), encoding="utf-8")
    written[2].write_text(json.dumps(summary, indent=1), encoding="utf-8")
    if plot:
        written.append(_plot(rows, out / "summary.png"))
    return written


def _within_undisturbed(rows: list[dict]) -> dict:
    """Per deadline n: ``{"share", "reconfigurations"}`` over those undisturbed for n samples."""
    pairs = []
    for r in rows:
        settling = json.loads(r["settling"])
        undisturbed = json.loads(r.get("undisturbed") or "null") or [None] * len(settling)
        pairs += zip(settling, undisturbed, strict=True)
    out = {}
    for n in REFORM_WITHIN:
        judged = [s for s, u in pairs if u is not None and u >= n]
        share = sum(s is not None and s <= n for s in judged) / len(judged) if judged else None
        out[str(n)] = {"share": share, "reconfigurations": len(judged)}
    return out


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
