"""Current configuration and lookups, including a gridded NetCDF field written here."""

import numpy as np
import pytest
import xarray as xr

from uuvsim.errors import ScenarioError
from uuvsim.plant.currents import CurrentConfig, CurrentField


def test_none_and_uniform():
    u, v = CurrentField.from_config(None).velocity(1.0, 2.0, 3.0, 4.0)
    assert (u, v) == (0.0, 0.0)
    field = CurrentField.from_config({"kind": "uniform", "u": 0.2, "v": -0.1})
    u, v = field.velocity(np.zeros(5), np.ones(5), np.arange(5.0), 10.0)
    assert u.shape == (5,)
    np.testing.assert_allclose(u, 0.2)
    np.testing.assert_allclose(v, -0.1)


def test_depth_profile_interpolates_and_holds_beyond_the_ends():
    cfg = {"kind": "profile", "depth": [0, 100], "u": [0.0, 0.2], "v": [0.1, -0.1]}
    u, v = CurrentField.from_config(cfg).velocity(0, 0, np.array([-5.0, 0, 25, 100, 500]), 0)
    np.testing.assert_allclose(u, [0.0, 0.0, 0.05, 0.2, 0.2])
    np.testing.assert_allclose(v, [0.1, 0.1, 0.05, -0.1, -0.1])


def test_tidal_harmonics():
    cfg = {
        "kind": "tidal",
        "u": 0.05,
        "constituents": [{"u_amp": 0.2, "v_amp": 0.1, "period": 1000.0, "phase_deg": 90.0}],
    }
    field = CurrentField.from_config(cfg)
    t = np.array([0.0, 250.0, 500.0])
    u, v = field.velocity(0, 0, 0, t)
    np.testing.assert_allclose(u, 0.05 + 0.2 * np.cos(2 * np.pi * t / 1000 + np.pi / 2), atol=1e-12)
    np.testing.assert_allclose(v, [0.0, -0.1, 0.0], atol=1e-12)


def _gm(seed, sigma=0.1, tau=600.0):
    return CurrentField.from_config(
        {"kind": "tidal", "gauss_markov": {"sigma": sigma, "tau": tau, "dt": 10.0, "seed": seed}}
    )


def test_gauss_markov_is_seeded_and_independent_of_query_order():
    t = np.linspace(0, 200000, 4001)
    a = _gm(7).velocity(0, 0, 0, t)
    b_field = _gm(7)
    b_field.velocity(0, 0, 0, 150000.0)  # asking for a late time first changes nothing
    b = b_field.velocity(0, 0, 0, t)
    c = _gm(8).velocity(0, 0, 0, t)
    np.testing.assert_array_equal(a[0], b[0])
    assert not np.allclose(a[0], c[0])


def test_gauss_markov_statistics():
    t = np.arange(0, 3e6, 10.0)
    u, v = _gm(1, sigma=0.1, tau=600.0).velocity(0, 0, 0, t)
    assert np.std(u) == pytest.approx(0.1, rel=0.1)
    lag = 60  # samples, 600 s = tau
    corr = np.corrcoef(u[:-lag], u[lag:])[0, 1]
    assert corr == pytest.approx(np.exp(-1), abs=0.07)
    assert abs(np.corrcoef(u, v)[0, 1]) < 0.1


def _write_grid(path, with_time=True, z_name="z"):
    x = np.array([0.0, 100.0, 200.0])
    y = np.array([0.0, 50.0])
    z = np.array([0.0, 10.0, 40.0])
    t = np.array([0.0, 3600.0])
    X, Y, Z, T = np.meshgrid(x, y, z, t, indexing="ij")
    # A field linear in every coordinate is reproduced exactly by linear interpolation.
    u = 0.001 * X + 0.002 * Y - 0.003 * Z + 1e-5 * T
    v = -0.0005 * X + 0.01 * Z
    dims = ("x", "y", z_name, "t")
    coords = {"x": x, "y": y, z_name: z, "t": t}
    if not with_time:
        u, v, dims = u[..., 0], v[..., 0], dims[:3]
        coords.pop("t")
    ds = xr.Dataset({"u": (dims, u), "v": (dims, v)}, coords=coords)
    # Store axes in an unusual order to check the reader transposes by name.
    ds = ds.transpose(*reversed(dims))
    ds.to_netcdf(path)
    return path


def test_gridded_netcdf_field(tmp_path):
    path = _write_grid(tmp_path / "current.nc")
    field = CurrentField.from_config({"kind": "grid", "file": str(path)})
    x = np.array([50.0, 150.0, 10.0])
    y = np.array([25.0, 10.0, 40.0])
    z = np.array([5.0, 30.0, 0.0])
    t = 1800.0
    u, v = field.velocity(x, y, z, t)
    np.testing.assert_allclose(u, 0.001 * x + 0.002 * y - 0.003 * z + 1e-5 * t, atol=1e-12)
    np.testing.assert_allclose(v, -0.0005 * x + 0.01 * z, atol=1e-12)
    # Outside the grid the edge value holds.
    u_out, _ = field.velocity(500.0, 25.0, 5.0, 1800.0)
    u_edge, _ = field.velocity(200.0, 25.0, 5.0, 1800.0)
    assert u_out == pytest.approx(u_edge)


def test_gridded_field_relative_to_scenario_folder_without_time(tmp_path):
    _write_grid(tmp_path / "still.nc", with_time=False, z_name="depth")
    cfg = {"kind": "grid", "file": "still.nc", "z": "depth"}
    field = CurrentField.from_config(cfg, source="s.toml", base_dir=tmp_path)
    u0, _ = field.velocity(100.0, 0.0, 10.0, 0.0)
    u1, _ = field.velocity(100.0, 0.0, 10.0, 1e6)
    assert u0 == pytest.approx(0.1 - 0.03) and u1 == pytest.approx(u0)


def test_grid_with_height_coordinate(tmp_path):
    z = np.array([-40.0, 0.0])  # heights, up
    ds = xr.Dataset(
        {"u": (("z",), np.array([0.4, 0.0])), "v": (("z",), np.zeros(2))}, coords={"z": z}
    )
    ds.to_netcdf(tmp_path / "up.nc")
    field = CurrentField.from_config(
        {"kind": "grid", "file": str(tmp_path / "up.nc"), "z_positive": "up"}
    )
    assert field.velocity(0, 0, 10.0, 0)[0] == pytest.approx(0.1)  # depth 10 m


@pytest.mark.parametrize(
    "cfg, field",
    [
        ({"kind": "uniform", "u": 0.1, "w": 0.0}, "current.w"),
        ({"kind": "vortex"}, "current.kind"),
        ({"u": 0.1}, "current.kind"),
        ({"kind": "profile", "depth": [0, 10], "u": [0.0], "v": [0.0, 0.0]}, "current"),
        ({"kind": "profile", "depth": [10, 0], "u": [0, 0], "v": [0, 0]}, "current"),
        ({"kind": "tidal", "gauss_markov": {"sigma": 0.1, "tau": -1}}, "current.gauss_markov.tau"),
        ({"kind": "uniform", "u": "fast"}, "current.u"),
    ],
)
def test_bad_config_names_the_field(cfg, field):
    with pytest.raises(ScenarioError) as err:
        CurrentConfig.parse(cfg, source="mission.toml")
    assert err.value.source == "mission.toml"
    assert err.value.field == field


def test_missing_file_and_variable_name_the_file_and_field(tmp_path):
    with pytest.raises(ScenarioError, match="nowhere.nc") as err:
        CurrentField.from_config({"kind": "grid", "file": "nowhere.nc"}, "m.toml", tmp_path)
    assert err.value.field == "current.file" and err.value.source == "m.toml"
    path = _write_grid(tmp_path / "c.nc")
    with pytest.raises(ScenarioError, match="c.nc") as err:
        CurrentField.from_config({"kind": "grid", "file": str(path), "v_var": "northward"}, "m")
    assert err.value.field == "current.v_var"
    assert "northward" in str(err.value)
    bad = tmp_path / "bad.nc"
    bad.write_text("not a netcdf file")
    with pytest.raises(ScenarioError, match="bad.nc"):
        CurrentField.from_config({"kind": "grid", "file": str(bad)}, "m")
