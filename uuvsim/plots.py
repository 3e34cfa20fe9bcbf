"""Figures of a run: the trajectory plot in the manner of the paper's Fig. 6."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uuvsim.simulation import RunResult


def snapshot_samples(result: RunResult) -> list[int]:
    """The significant moments: start, fault onsets, reconfigurations, end."""
    m = result.record.samples
    ks = {0, m - 1}
    ks |= {f.start for f in result.injector.specs if f.start < m and f.kind == "vehicle"}
    ks |= {r.k for r in result.reconfigurations}
    ks |= {min(r.k + 15, m - 1) for r in result.reconfigurations}
    return sorted(ks)


def plot_trajectories(result: RunResult, path: Path) -> None:
    """Trajectories of every vehicle, the fleet drawn at the significant moments, fault markers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rec = result.record
    m = rec.samples
    q = rec.q[:m]
    names = rec.names
    colors = plt.get_cmap("tab10")(np.arange(len(names)) % 10)
    fig, ax = plt.subplots(figsize=(7.5, 7.5), dpi=120)
    v0 = rec.v0[:m]
    ax.plot(v0[:, 0], v0[:, 1], "--", color="0.6", lw=1, label="V0 (virtual)")
    for i, name in enumerate(names):
        ax.plot(q[:, i, 0], q[:, i, 1], color=colors[i], lw=1.2, label=name)
    for k in snapshot_samples(result):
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
        ax.annotate(
            f"k={k}",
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
            ax.annotate(spec.name, (x, y), color="red", xytext=(6, 6), textcoords="offset points")
    ax.set_aspect("equal")
    ax.set_xlabel(f"x [{result.units.length_m:g} m]")
    ax.set_ylabel(f"y [{result.units.length_m:g} m]")
    ax.set_title(f"{result.scenario.name}: trajectories, fleet at significant samples")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
