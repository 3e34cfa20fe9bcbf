"""Figures of a run: the trajectory plot in the manner of the paper's Fig. 6."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uuvsim.output.time_plots import LEGEND_MAX, vehicle_colours, vehicle_key
from uuvsim.simulation import RunResult

LABEL_GAP = 1.5  #: formation units: fleets' centres closer than this share a k label


def snapshot_samples(result: RunResult) -> list[int]:
    """The significant moments: start, fault onsets, reconfigurations, end."""
    m = result.record.samples
    ks = {0, m - 1}
    ks |= {f.start for f in result.injector.specs if f.start < m and f.kind == "vehicle"}
    ks |= {r.k for r in result.reconfigurations}
    ks |= {min(r.k + 15, m - 1) for r in result.reconfigurations}
    return sorted(ks)


def _snapshot_labels(result: RunResult, q: np.ndarray) -> list[tuple[int, str]]:
    """Each snapshot with its label; snapshots whose fleets nearly coincide share one label.

    ``k=55`` and ``k=60`` a unit apart would print over each other: the first gets
    ``k=55/60`` and the second none.
    """
    ks = snapshot_samples(result)
    centres = {k: q[k, :, :2].mean(axis=0) for k in ks}
    labels, taken = [], {}
    for k in ks:
        near = [j for j in taken if np.linalg.norm(centres[j] - centres[k]) < LABEL_GAP]
        if near:
            taken[near[0]].append(k)
            labels.append((k, None))
        else:
            taken[k] = [k]
            labels.append((k, k))
    return [
        (k, None if ref is None else "k=" + "/".join(map(str, taken[ref]))) for k, ref in labels
    ]


def plot_trajectories(result: RunResult, path: Path) -> None:
    """Trajectories of every vehicle, the fleet drawn at the significant moments, fault markers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rec = result.record
    m = rec.samples
    q = rec.q[:m]
    names = rec.names
    colors = vehicle_colours(len(names))
    fig, ax = plt.subplots(figsize=(7.5, 7.5), dpi=120, layout="constrained")
    v0 = rec.v0[:m]
    ax.plot(v0[:, 0], v0[:, 1], "--", color="0.6", lw=1, label="V0 (virtual)")
    for i, name in enumerate(names):
        ax.plot(q[:, i, 0], q[:, i, 1], color=colors[i], lw=1.2, label=name)
    for k, label in _snapshot_labels(result, q):
        for i in range(len(names)):
            lead = rec.leader[k, i]
            if lead > 0:
                j = lead - 1
                ax.plot(q[k, [i, j], 0], q[k, [i, j], 1], color="0.3", lw=0.6, alpha=0.7)
        for i in range(len(names)):
            x, y, th = q[k, i]
            faulty = rec.fault_state[k, i] != 0
            ax.plot(
                x,
                y,
                marker=(3, 0, np.degrees(th) - 90),
                ms=9,
                color=colors[i],
                mec="k" if not faulty else "red",
                mew=1.5 if faulty else 0.5,
            )
        if label:
            ax.annotate(
                label,
                q[k, :, :2].mean(axis=0),
                fontsize=7,
                color="0.25",
                xytext=(12, 0),
                textcoords="offset points",
            )
    for spec in result.injector.specs:
        if spec.start < m:
            x, y = q[spec.start, spec.vehicle - 1, :2]
            ax.plot(x, y, "x", color="red", ms=11, mew=2)
            # below the marker: the fleet's k labels sit to the right of its centre
            ax.annotate(spec.name, (x, y), color="red", xytext=(4, -14), textcoords="offset points")
    ax.set_aspect("equal")
    ax.set_xlabel(f"x [{result.units.length_m:g} m]")
    ax.set_ylabel(f"y [{result.units.length_m:g} m]")
    ax.set_title(f"{result.scenario.name}: trajectories, fleet at significant samples")
    ax.grid(alpha=0.3)
    if len(names) <= LEGEND_MAX:
        ax.legend(loc="best", fontsize=8)
    else:
        vehicle_key(fig, ax, names)
    fig.savefig(path)
    plt.close(fig)
