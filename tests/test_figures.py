"""Figures of every run: formation error, depth (when recorded), LAN use."""

import copy

import numpy as np

from uuvsim.figures import FIGURE_FILES, bytes_per_sample, write_figures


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
    assert set(written) == set(FIGURE_FILES)
    assert all(p.stat().st_size > 10_000 for p in written.values())
    assert getattr(result.record, "lan_bytes", None) is None  # the shared run is untouched
