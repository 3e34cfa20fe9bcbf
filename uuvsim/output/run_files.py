"""A run's folder: ``metrics.json``, the NetCDF log and the figures, each written whole."""

from __future__ import annotations

import json
from pathlib import Path

from uuvsim.output.log_metadata import acdd_attributes
from uuvsim.output.metrics import compute_metrics
from uuvsim.simulation import RunResult

LOG_NAME = "trajectory.nc"
METRICS_NAME = "metrics.json"
PLOT_NAME = "trajectories.png"


def write_outputs(result: RunResult, out_dir: Path, plot: bool = True) -> dict:
    """Write ``metrics.json``, the NetCDF log and the plot into ``out_dir``; return the metrics."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    metrics = compute_metrics(result)
    sc = result.scenario
    attrs = {
        **acdd_attributes(result),
        "scenario": sc.name,
        "seed": sc.seed,
        "reconfigurations": metrics["reconfigurations"],
        "complete_reason": result.interrupted or "",
    }
    result.record.write_netcdf(
        out_dir / LOG_NAME,
        result.units.length_m,
        result.units.sample_s,
        {k: v for k, v in attrs.items() if v != ""},  # an empty attribute says nothing
        origin=(sc.mission.origin.lat, sc.mission.origin.lon),
        start=sc.mission.start_time,
    )
    tmp = out_dir / (METRICS_NAME + ".part")
    tmp.write_text(json.dumps(metrics, indent=2) + "\n")
    tmp.replace(out_dir / METRICS_NAME)
    if plot and result.record.samples:
        from uuvsim.output.time_plots import write_figures
        from uuvsim.output.trajectory_plot import plot_trajectories

        plot_trajectories(result, out_dir / PLOT_NAME)
        write_figures(result, out_dir)  # formation error, depth (if it varies), LAN use
    return metrics
