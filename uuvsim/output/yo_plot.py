"""The figure of ``uuvsim yo``: depth, density, pump and speed through the water against time."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_yo(record, title: str, path) -> Path:
    """Draw a :class:`~uuvsim.plant.yo.YoRecord` as four panels against time; return the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(8, 7.2), dpi=120, sharex=True, layout="constrained")
    minutes = record.time / 60.0
    rows = (
        (record.depth, "depth [m]", "tab:blue"),
        (record.density, "density [kg/m³]", "tab:purple"),
        (record.pump, "pump [cc]", "tab:orange"),
        (record.speed, "speed through water [m/s]", "tab:green"),
    )
    for ax, (values, label, colour) in zip(axes, rows, strict=True):
        ax.plot(minutes, values, color=colour, lw=1.2)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].invert_yaxis()
    axes[2].axhline(0.0, color="grey", lw=0.8)
    axes[-1].set_xlabel("time [min]")
    axes[-1].set_xlim(minutes[0], minutes[-1] if len(minutes) > 1 else 1.0)
    axes[0].set_title(title)
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def write_yo_csv(record, path) -> Path:
    """Write the yo's arrays as CSV (time_s, depth_m, pressure_pa, density, pump_cc, ...)."""
    columns = ("time_s", "depth_m", "pressure_pa", "density_kg_m3", "pump_cc", "pitch_rad",
               "speed_m_s")  # fmt: skip
    data = np.column_stack([record.time, record.depth, record.pressure, record.density,
                            record.pump, record.pitch, record.speed])  # fmt: skip
    np.savetxt(path, data, delimiter=",", header=",".join(columns), comments="", fmt="%.6g")
    return Path(path)
