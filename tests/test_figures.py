"""Figures of every run: formation error, depth (when recorded), LAN use."""

import copy

import numpy as np

from uuvsim.output.time_plots import FIGURE_FILES, bytes_per_sample, write_figures


def test_figures_of_a_kinematic_run(paper_run, tmp_path):
    result, metrics = paper_run
    written = write_figures(result, tmp_path)
    for path in written.values():
        assert path.stat().st_size > 10_000
    depth = result.record.depth[: result.record.samples]
    varies = np.nanmax(depth) - np.nanmin(depth) > 1e-6  # e.g. an escaping vehicle surfacing
    assert set(written) == {"formation_error", "lan"} | ({"depth"} if varies else set())
    assert (tmp_path / FIGURE_FILES["depth"]).exists() == varies
    mean = bytes_per_sample(result)
    assert mean.shape == (5,) and np.all(mean > 0)
    assert np.isclose(mean.sum() * result.record.samples, metrics["lan"]["bytes_sent"])


def test_depth_and_lan_series_when_recorded(paper_run, tmp_path):
    result, _ = paper_run
    fake = copy.copy(result)
    fake.record = copy.copy(result.record)
    m = result.record.samples
    t = np.arange(m)[:, None] + 9 * np.arange(5)
    fake.record.depth = 10 + 8 * np.abs((t % 40) / 20 - 1)  # the gliders' sawtooth
    fake.record.lan_bytes = np.full((m, 5), 100)
    written = write_figures(fake, tmp_path)
    assert set(written) == set(FIGURE_FILES) - {"water"}  # the water only in a stratified ocean
    assert all(p.stat().st_size > 10_000 for p in written.values())
    assert getattr(result.record, "lan_bytes", None) is None  # the shared run is untouched


def test_a_fleet_of_fifty_gets_a_colour_bar_not_a_legend_and_no_warning(tmp_path):
    import warnings

    import matplotlib.pyplot as plt

    from uuvsim.output.time_plots import vehicle_colours, vehicle_key
    from uuvsim.output.trajectory_plot import plot_trajectories
    from uuvsim.scenario import load_scenario, scenario_path
    from uuvsim.simulation import Simulation

    result = Simulation(load_scenario(scenario_path("wedge50"), ["mission.samples=3"])).run()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a legend too tall for tight_layout warned here
        write_figures(result, tmp_path)
        plot_trajectories(result, tmp_path / "trajectories.png")
    names = [f"V{i}" for i in range(1, 51)]
    fig, ax = plt.subplots()
    for i, colour in enumerate(vehicle_colours(50)):
        ax.plot([0, 1], [i, i], color=colour, label=names[i])
    ax.axhline(0.5, label="tolerance")
    vehicle_key(fig, ax, names)
    assert len(fig.axes) == 2  # the colour bar
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["tolerance"]
    plt.close(fig)


def test_nearby_snapshots_share_one_label(paper_run):
    from uuvsim.output.trajectory_plot import _snapshot_labels

    result, _ = paper_run
    labels = dict(_snapshot_labels(result, result.record.q[: result.record.samples]))
    assert labels[55] == "k=55/60" and labels[60] is None
    assert labels[0] == "k=0"
