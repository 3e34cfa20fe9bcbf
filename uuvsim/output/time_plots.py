"""Figures of every run besides Fig. 6: formation error, depth and LAN use against time.

Each ``plot_*`` function takes a :class:`~uuvsim.simulation.RunResult` and a path and writes one
PNG; :func:`write_figures` writes all that apply to a run into a folder. The trajectory plot
(the paper's Fig. 6) stays in :mod:`uuvsim.output.trajectory_plot`.

Examples
--------
>>> from uuvsim.output.time_plots import write_figures
>>> written = write_figures(result, "out")  # doctest: +SKIP
>>> sorted(written)  # doctest: +SKIP
['formation_error', 'lan']
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: Figure name -> file written by :func:`write_figures`.
FIGURE_FILES = {
    "formation_error": "formation_error.png",
    "depth": "depth.png",
    "lan": "lan.png",
    "water": "water.png",
}
ERROR_FLOOR = 1e-3  # formation units; errors below are drawn at it on the log axis
FAULT_COLOURS = {"communication": "tab:orange", "vehicle": "tab:red"}  # as the video's states


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


LEGEND_MAX = 12  #: vehicles named in a legend; a larger fleet gets a colour bar of numbers


def vehicle_colours(n: int) -> list:
    """One colour per vehicle: the ten of tab10 for a small fleet, a viridis ramp beyond."""
    plt = _pyplot()
    if n <= 10:
        return [plt.get_cmap("tab10")(i) for i in range(n)]
    return [plt.get_cmap("viridis")(i / max(n - 1, 1)) for i in range(n)]


def vehicle_key(fig, ax, names: list[str], extra_legend: bool = True) -> None:
    """Name the vehicles: a legend beside the axes, or for a large fleet a colour bar.

    A 50-vehicle legend would run off the figure; a colour bar of vehicle numbers reads at any
    size (the colours are :func:`vehicle_colours`). Other labelled lines stay in a legend.
    """
    plt = _pyplot()
    if len(names) <= LEGEND_MAX:
        ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=7)
        return
    norm = plt.Normalize(1, len(names))
    bar = fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap="viridis"), ax=ax, pad=0.01)
    bar.set_label("vehicle number", fontsize=8)
    named = [h for h in ax.get_lines() if not h.get_label().startswith(("_", *names))]
    if extra_legend and named:
        ax.legend(handles=named, loc="upper right", fontsize=7)


def _time(result) -> tuple[np.ndarray, int]:
    m = result.record.samples
    return np.arange(m) * result.units.sample_s, m


def _mark_events(ax, result, label: bool = True) -> None:
    """Shade each fault's span, draw reconfigurations and drops as vertical lines."""
    ts = result.units.sample_s
    m = result.record.samples
    names = result.record.names
    for f in result.injector.specs:
        if f.start >= m:
            continue
        end = m - 1 if f.duration is None else min(f.start + f.duration, m - 1)
        colour = FAULT_COLOURS.get(f.kind, "tab:gray")
        ax.axvspan(f.start * ts, end * ts, color=colour, alpha=0.12, lw=0)
        if label:
            ax.annotate(
                f"{f.name}: {names[f.vehicle - 1]}",
                (f.start * ts, 1.0),
                xycoords=("data", "axes fraction"),
                xytext=(3, -12),
                textcoords="offset points",
                color=colour,
                fontsize=8,
            )
    for r in result.reconfigurations:
        ax.axvline(r.k * ts, color="tab:blue", ls="--", lw=0.9)
        if label:
            ax.annotate(
                "rearranged",
                (r.k * ts, 1.0),
                xycoords=("data", "axes fraction"),
                xytext=(3, -24),
                textcoords="offset points",
                color="tab:blue",
                fontsize=8,
            )
    for d in result.drops:
        ax.axvline(d.k * ts, color="0.4", ls=":", lw=0.9)


def plot_formation_error(result, path) -> Path:
    """Formation error of every vehicle against time [m], faults and rearrangements marked.

    Solid while the vehicle keeps formation (normal), faint while it is in fault or escaping;
    the dashed line is the scenario's tolerance.
    """
    plt = _pyplot()
    rec, units = result.record, result.units
    t, m = _time(result)
    err = np.maximum(rec.error[:m], ERROR_FLOOR) * units.length_m
    normal = rec.fault_state[:m] == 0
    fig, ax = plt.subplots(figsize=(8, 3.6), dpi=120, layout="constrained")
    colours = vehicle_colours(len(rec.names))
    for i, name in enumerate(rec.names):
        colour = colours[i]
        ax.plot(t, np.where(normal[:, i], err[:, i], np.nan), color=colour, lw=1.3, label=name)
        ax.plot(t, np.where(~normal[:, i], err[:, i], np.nan), color=colour, lw=1.0, alpha=0.35)
    tol = result.scenario.formation.tolerance * units.length_m
    ax.axhline(tol, color="k", ls="--", lw=0.8, label=f"tolerance {tol:g} m")
    _mark_events(ax, result)
    # Errors span four decades (settled ~1e-3, a stopped leader ~1): a log axis shows both.
    ax.set_yscale("log")
    ax.set_ylim(bottom=ERROR_FLOOR * units.length_m)
    ax.set_ylabel("formation error [m]")
    return _save_against_time(fig, ax, result, t, "formation error (faint: in fault)", path)


def _save_against_time(fig, ax, result, t, title: str, path) -> Path:
    """Finish a figure against time (axis, title, grid, the vehicles' key) and write it."""
    ax.set_xlabel("time [s]")
    ax.set_xlim(t[0], t[-1] if len(t) > 1 else 1.0)
    ax.set_title(f"{result.scenario.name}: {title}")
    ax.grid(alpha=0.3)
    vehicle_key(fig, ax, result.record.names)
    fig.savefig(path)
    _pyplot().close(fig)
    return Path(path)


def plot_depth(result, path) -> Path | None:
    """Depth of every vehicle against time (the gliders' sawtooth), faults marked.

    Returns None, writing nothing, if the record has no depth or a constant one (the kinematic
    plant holds every vehicle at its cruise depth).
    """
    depth = getattr(result.record, "depth", None)
    m = result.record.samples
    d = None if depth is None else np.asarray(depth, float)[:m]
    if d is None or not np.isfinite(d).any() or np.nanmax(d) - np.nanmin(d) < 1e-6:
        return None
    plt = _pyplot()
    rec = result.record
    t, m = _time(result)
    fig, ax = plt.subplots(figsize=(8, 3.6), dpi=120, layout="constrained")
    colours = vehicle_colours(len(rec.names))
    for i, name in enumerate(rec.names):
        ax.plot(t, np.asarray(depth)[:m, i], color=colours[i], lw=1.2, label=name)
    _mark_events(ax, result)
    ax.invert_yaxis()  # depth positive down, drawn down
    ax.set_ylabel("depth [m]")
    return _save_against_time(fig, ax, result, t, "depth", path)


def plot_water(result, path) -> Path | None:
    """The water each vehicle flew through: depth, density and hull volume against time.

    Returns None, writing nothing, for a run without a stratified ocean.
    """
    rec = result.record
    if getattr(rec, "density", None) is None:
        return None
    plt = _pyplot()
    t, m = _time(result)
    fig, axes = plt.subplots(3, 1, figsize=(8, 6.4), dpi=120, sharex=True, layout="constrained")
    colours = vehicle_colours(len(rec.names))
    rows = (
        (rec.depth, "depth [m]"),
        (rec.density, "density [kg/m³]"),
        (rec.hull_volume * 1e3, "hull volume [l]"),
    )
    for ax, (values, label) in zip(axes, rows, strict=True):
        for i, name in enumerate(rec.names):
            ax.plot(t, values[:m, i], color=colours[i], lw=1.1, label=name)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].invert_yaxis()
    _mark_events(axes[0], result)
    axes[-1].set_xlabel("time [s]")
    axes[-1].set_xlim(t[0], t[-1] if m > 1 else 1.0)
    axes[0].set_title(f"{result.scenario.name}: the water flown through")
    vehicle_key(fig, axes[0], rec.names)
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def bytes_per_sample(result) -> np.ndarray:
    """Mean bytes each agent sent per formation sample, shape (n,)."""
    by_sender = result.record.counters.lan.bytes_by_sender
    n, m = len(result.record.names), max(result.record.samples, 1)
    return np.array([by_sender.get(i, 0) / m for i in range(1, n + 1)], float)


def _capacity(result) -> float | None:
    """Bytes one agent can send per sample on the channel, if the channel has a limit."""
    return result.record.counters.lan_capacity


def plot_lan(result, path) -> Path:
    """LAN use: bytes per sample sent by each agent (mean; and over time if recorded).

    The time series needs ``record.lan_bytes`` (samples x vehicles, bytes sent by each agent
    in each sample); without it only the means are drawn. Fault spans are shaded there as in
    the other figures (a communication fault is a silent modem).
    """
    plt = _pyplot()
    rec = result.record
    t, m = _time(result)
    mean = bytes_per_sample(result)
    series = getattr(rec, "lan_bytes", None)
    ncols = 2 if series is not None else 1
    fig, axes = plt.subplots(
        1,
        ncols,
        figsize=(8 if ncols == 2 else 5, 3.6),
        dpi=120,
        squeeze=False,
        gridspec_kw={"width_ratios": [1, 2.4][:ncols]},
    )
    ax = axes[0, 0]
    colours = [f"C{i % 10}" for i in range(len(rec.names))]
    ax.bar(rec.names, mean, color=colours)
    for x, v in enumerate(mean):
        ax.annotate(f"{v:.0f}", (x, v), ha="center", va="bottom", fontsize=8)
    capacity = _capacity(result)
    if capacity:
        ax.axhline(capacity, color="k", ls="--", lw=0.8)
        ax.annotate(
            "channel capacity",
            (0, capacity),
            xytext=(0, 3),
            textcoords="offset points",
            fontsize=7,
        )
    ax.set_ylabel("bytes per sample (mean)")
    ax.set_title("sent per agent")
    ax.grid(alpha=0.3, axis="y")
    if series is not None:
        ax = axes[0, 1]
        s = np.asarray(series, float)[:m]
        for i, name in enumerate(rec.names):
            ax.step(t, s[:, i], where="post", color=colours[i], lw=1.0, label=name)
        _mark_events(ax, result)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("bytes sent in the sample")
        ax.set_title("over time")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=2, loc="lower right")
    fig.suptitle(f"{result.scenario.name}: LAN use", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def write_figures(result, out, names=tuple(FIGURE_FILES)) -> dict[str, Path]:
    """Write the figures that apply to ``result`` into folder ``out``.

    Parameters
    ----------
    result : uuvsim.simulation.RunResult
        The run.
    out : path-like
        Folder (created if needed).
    names : iterable of str
        Which of :data:`FIGURE_FILES` to write.

    Returns
    -------
    dict of str to Path
        The figures written (``depth`` is left out for a run without depth).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    plotters = {
        "formation_error": plot_formation_error,
        "depth": plot_depth,
        "lan": plot_lan,
        "water": plot_water,
    }
    written = {}
    for name in names:
        path = plotters[name](result, out / FIGURE_FILES[name])
        if path is not None:
            written[name] = path
    return written
