"""``metrics.json``: the summary of a run, computed from its record and its events."""

from __future__ import annotations

import logging

import numpy as np

from uuvsim.agent.module import AgentStatus
from uuvsim.formation import graph_matrices
from uuvsim.output.measures import min_separation, settling_samples, solve_time_stats, standstill
from uuvsim.simulation import RunResult

log = logging.getLogger(__name__)


def settling_mask(result: RunResult) -> np.ndarray:
    """Errors that count for settling: followers (not the main leader) not in fault."""
    rec = result.record
    m = rec.samples
    return (rec.fault_state[:m] == AgentStatus.NORMAL) & (rec.leader[:m] > 0)


def healthy_mask(result: RunResult) -> np.ndarray:
    """Vehicles flying formation: healthy or only silent, with a slot (the main leader too)."""
    rec = result.record
    m = rec.samples
    flying = (rec.fault_state[:m] == AgentStatus.NORMAL) | (
        rec.fault_state[:m] == AgentStatus.COMMUNICATION_FAULT
    )
    return flying & (rec.leader[:m] >= 0)


def _disturbances(result: RunResult) -> list[int]:
    """Samples at which the formation is knocked off again: a reconfiguration, a vehicle fault.

    A vehicle fault disturbs when it starts (its followers track the stopped vehicle until FTC
    replaces it) and when it ends (the recovered vehicle rejoins); a communication fault
    disturbs only through the reconfiguration it may cause.
    """
    out = [r.k for r in result.reconfigurations]
    for spec in result.injector.specs:
        if spec.kind == "vehicle":
            out.append(spec.start)
            if spec.recoverable and spec.duration is not None:
                out.append(spec.start + spec.duration)
    return sorted(out)


def v0_track(result: RunResult) -> np.ndarray:
    """V0's position at every sample of the run as the fleet flew it (formation units)."""
    return result.record.v0[: result.record.samples, :2].copy()


def compute_metrics(result: RunResult) -> dict:
    """The summary of a run as a JSON-ready dict (see the README for every field)."""
    sc, rec = result.scenario, result.record
    m = rec.samples
    names = sc.vehicle_names
    tol = sc.formation.tolerance
    errors, mask = rec.error[:m], settling_mask(result)
    counters = rec.counters
    return {
        "scenario": sc.name,
        "plant": sc.plant.kind,
        "samples": int(m),
        "complete": result.interrupted is None,
        "interrupted": result.interrupted,
        "seed": sc.seed,
        "wall_s": round(result.wall_s, 4),
        # simulated seconds per wall-clock second
        "realtime_factor": (
            round(m * result.units.sample_s / result.wall_s, 1) if result.wall_s > 0 else None
        ),
        "sample_time_s": result.units.sample_s,
        "length_unit_m": result.units.length_m,
        "formation_tolerance": tol,
        "collision_distance": sc.mpc.collision_distance,
        "min_separation": min_separation(rec.q[:m, :, 0], rec.q[:m, :, 1]),
        "min_separation_3d": min_separation(
            rec.q[:m, :, 0], rec.q[:m, :, 1], rec.depth[:m] / result.units.length_m
        ),
        "initial_settling_samples": settling_samples(errors, mask, 0, tol),
        "max_formation_error_settled": _max_error_after(errors, mask, result),
        # how far V0 fell behind its fixed schedule (paced V0; 0 on the fixed schedule)
        "mission_delay_s": float(rec.v0_delay[m - 1] * result.units.sample_s) if m else 0.0,
        "standstill": standstill(
            rec.q[:m], errors, healthy_mask(result), rec.leader[:m], v0_track(result), tol, names
        ),
        "faults": _fault_entries(result),
        "reconfigurations": _reconfiguration_entries(result, errors, mask),
        "recoveries": _recovery_entries(result, errors, mask),
        "drops": [{"k": d.k, "vehicle": names[d.vehicle - 1]} for d in result.drops],
        "bottom_strikes": [{"k": k, "vehicle": names[i]} for k, i in rec.bottom_strikes],
        "mpc": _mpc_counters(result),
        "lan": counters.lan.as_dict(len(names), int(m), counters.lan_capacity),
        "localization": localization_metrics(result),
        "formation_error": formation_error_metrics(result),
        "surface": {
            "emergences": sum(counters.emersions),
            "wan_contacts": counters.wan_contacts,
            "tasks_delivered": sorted(counters.tasks_delivered.items()),
        },
    }


def _fault_entries(result: RunResult) -> list[dict]:
    """Each injected fault, and whether FTC reconfigured for it."""
    names = result.scenario.vehicle_names
    faults = []
    for spec in result.injector.specs:
        entry = spec.as_dict(names)
        entry["reconfigured"] = any(
            r.vehicle == spec.vehicle and r.k >= spec.start and _cause(result, r) == spec.name
            for r in result.reconfigurations
        )
        faults.append(entry)
    return faults


def _reconfiguration_entries(result: RunResult, errors, mask) -> list[dict]:
    """Each reconfiguration: cause, new slots, the graph matrices and how long re-forming took."""
    names, m = result.scenario.vehicle_names, result.record.samples
    tol = result.scenario.formation.tolerance
    disturbances = _disturbances(result)
    reconfigs = []
    for r in result.reconfigurations:
        mats = graph_matrices(result.plan.tree, r.assignment, len(names)).as_lists()
        reconfigs.append(
            {
                "k": r.k,
                "cause": _cause(result, r),
                "kind": r.kind,
                "vehicle": names[r.vehicle - 1],
                "slots": {str(s): (names[v - 1] if v else None) for s, v in r.assignment.items()},
                **mats,
                "agreed": r.agreed,
                "settling_samples": settling_samples(errors, mask, r.k, tol),
                "undisturbed_samples": min([k for k in disturbances if k > r.k] + [m]) - r.k,
            }
        )
    return reconfigs


def _recovery_entries(result: RunResult, errors, mask) -> list[dict]:
    """Each recovered vehicle fault, and how long the vehicle took to regain its slot."""
    names, m = result.scenario.vehicle_names, result.record.samples
    tol = result.scenario.formation.tolerance
    recoveries = []
    for spec in result.injector.specs:
        recovers = spec.recoverable and spec.duration is not None
        if spec.kind == "vehicle" and recovers and spec.start + spec.duration < m:
            k_rec = spec.start + spec.duration
            own = np.zeros_like(mask)
            own[:, spec.vehicle - 1] = mask[:, spec.vehicle - 1]
            recoveries.append(
                {
                    "fault": spec.name,
                    "vehicle": names[spec.vehicle - 1],
                    "k": k_rec,
                    "settling_samples": settling_samples(errors, own, k_rec, tol),
                }
            )
    return recoveries


def _mpc_counters(result: RunResult) -> dict:
    """FORMCTRL's solver counters summed over the fleet, and its solve times."""
    stats = result.record.counters.formctrl
    solve_ms = [t for s in stats for t in s.solve_ms]
    return {
        "solves": sum(s.solves for s in stats),
        "failures": sum(s.failures for s in stats),
        "fallbacks": sum(s.fallbacks for s in stats),
        "evasions": sum(s.evasions for s in stats),
        "deadlock_breaks": sum(s.deadlock_breaks for s in stats),
        "stability_relaxed": sum(s.stability_relaxed for s in stats),
        **solve_time_stats(solve_ms),
    }


def formation_error_metrics(result: RunResult) -> dict:
    """Largest and mean follower error (formation units), followers not in fault."""
    rec = result.record
    m = rec.samples
    mask = settling_mask(result)
    errors = np.where(mask, rec.error[:m], np.nan)
    worst = np.nanmax(np.where(mask, errors, -np.inf), axis=1)
    worst = worst[np.isfinite(worst)]
    return {
        "mean": float(np.nanmean(errors)) if np.isfinite(errors).any() else None,
        "p95_of_worst": float(np.percentile(worst, 95)) if worst.size else None,
    }


def localization_metrics(result: RunResult) -> dict | None:
    """RMSE of the main leader's estimate against the truth, NEES, GPS fixes, emergences."""
    rec = result.record
    m = rec.samples
    if result.scenario.localization.filter == "truth" or not np.isfinite(rec.estimate[:m]).any():
        return None
    ok = np.isfinite(rec.estimate[:m, :, 0])
    err = np.hypot(*(rec.estimate[:m, :, :2] - rec.q[:m, :, :2]).transpose(2, 0, 1))
    per_vehicle = [
        float(np.sqrt(np.mean(err[ok[:, i], i] ** 2))) if ok[:, i].any() else None
        for i in range(len(rec.names))
    ]
    rel = []
    for k in range(m):
        for i in range(len(rec.names)):
            j = rec.leader[k, i] - 1
            if j >= 0 and ok[k, i] and ok[k, j]:
                true_off = rec.q[k, j, :2] - rec.q[k, i, :2]
                est_off = rec.estimate[k, j, :2] - rec.estimate[k, i, :2]
                rel.append(float(np.sum((true_off - est_off) ** 2)))
    nees = rec.nees[:m][np.isfinite(rec.nees[:m])]
    dims = rec.nees_dim[:m][np.isfinite(rec.nees[:m])]
    counters = rec.counters
    gps_fixes = [g for g in counters.gps_fixes if g is not None]
    guard_fired = [g for g in counters.guard_fired if g is not None]
    return {
        "filter": result.scenario.localization.filter,
        "rmse_position": {
            "per_vehicle": dict(zip(rec.names, per_vehicle, strict=True)),
            "overall": float(np.sqrt(np.mean(err[ok] ** 2))),
        },
        "rmse_relative": float(np.sqrt(np.mean(rel))) if rel else None,
        "nees_mean": float(np.mean(nees)) if nees.size else None,
        "nees_dimension_mean": float(np.mean(dims)) if dims.size else None,
        "gps_fixes": max(gps_fixes, default=0),
        "emergences": sum(counters.emersions),
        "divergence_guard_fired": sum(guard_fired),
        "units": "formation units",
    }


def _cause(result: RunResult, reconfig) -> str | None:
    spec = result.injector.fault_for(reconfig.vehicle, reconfig.k, reconfig.kind)
    return spec.name if spec else None


def _max_error_after(errors, mask, result) -> float | None:
    """Largest follower error once the initial formation was reached (NaN-safe)."""
    start = settling_samples(errors, mask, 0, result.scenario.formation.tolerance)
    if start is None:
        return None
    masked = np.where(mask[start:], errors[start:], 0.0)
    return float(np.nanmax(masked)) if masked.size else None


def formation_failures(metrics: dict) -> list[str]:
    """What went wrong with the formation in a completed run, in words (empty: nothing).

    A collision is two vehicles, faulty ones included, closer in 3-D than the collision distance;
    a formation not reached at the start, or not re-formed after a reconfiguration, by the end.
    """
    problems = []
    if metrics["min_separation_3d"] < metrics["collision_distance"]:
        problems.append(
            f"COLLISION: two vehicles came within {metrics['min_separation_3d']:.3f} of each "
            f"other in 3-D (collision distance {metrics['collision_distance']})"
        )
    if metrics["initial_settling_samples"] is None:
        problems.append("the initial formation was never reached")
    for r in metrics["reconfigurations"]:
        if r["settling_samples"] is None:
            problems.append(
                f"the formation never re-formed after the reconfiguration at k={r['k']}"
            )
    return problems
