"""Water from an ocean model: temperature and salinity gridded in NetCDF, TEOS-10 density."""

import gsw
import numpy as np
import pytest
import xarray as xr

from uuvsim.cli import main
from uuvsim.errors import ScenarioError
from uuvsim.plant.ocean import OceanConfig
from uuvsim.plant.ocean_grid import GriddedOcean, ocean_from_file
from uuvsim.resources import data_dir
from uuvsim.tools.example_ocean import write_example_ocean

SCENARIOS = data_dir("scenarios")
EXAMPLE = OceanConfig(file=str(SCENARIOS / "ocean_model.nc"), z="depth", t="time")
ORIGIN = (36.8, -121.9)


def test_the_shipped_example_files_are_what_the_generator_writes(tmp_path):
    (tmp_path / "ocean_profile.csv").write_text((SCENARIOS / "ocean_profile.csv").read_text())
    for made in write_example_ocean(tmp_path):
        with xr.open_dataset(made) as new, xr.open_dataset(SCENARIOS / made.name) as shipped:
            xr.testing.assert_identical(new, shipped)


def test_density_is_teos10_at_the_nodes_and_close_to_it_between():
    ocean = GriddedOcean(EXAMPLE, "t", ORIGIN)
    grid = ocean.grid
    rng = np.random.default_rng(1)
    x, y = rng.uniform(-500, 1400, 200), rng.uniform(-500, 1300, 200)
    depth, t = rng.uniform(0, 300, 200), rng.uniform(0, 21600, 200)
    rho, temp, pressure = ocean.water(x, y, depth, t)
    # TEOS-10 on the interpolated temperature and salinity at each point
    ts = grid.at(x, y, depth, t)
    p_dbar = gsw.p_from_z(-depth, ORIGIN[0])
    sa = gsw.SA_from_SP(ts[:, 1], p_dbar, ORIGIN[1], ORIGIN[0])
    exact = gsw.rho(sa, gsw.CT_from_t(sa, ts[:, 0], p_dbar), p_dbar)
    assert np.abs(rho - exact).max() < 0.01  # the module's stated figure
    np.testing.assert_allclose(temp, ts[:, 0], atol=1e-9)
    np.testing.assert_allclose(pressure, p_dbar * 1e4, rtol=1e-4)


def test_the_front_and_the_warming_surface_are_where_the_file_puts_them():
    ocean = GriddedOcean(EXAMPLE, "t", ORIGIN)
    # the thermocline is 6 m shallower in the north: at 30 m the north is colder and denser
    rho, temp, _ = ocean.water([0.0, 0.0], [-500.0, 1330.0], [30.0, 30.0], 0.0)
    assert temp[1] < temp[0] - 0.5 and rho[1] > rho[0] + 0.1
    # six hours later the surface layer is 0.4 degC warmer, the water below unchanged
    _, early, _ = ocean.water(0.0, 0.0, [2.0, 60.0], 0.0)
    _, late, _ = ocean.water(0.0, 0.0, [2.0, 60.0], 21600.0)
    assert late[0] - early[0] == pytest.approx(0.4 * 0.9, abs=0.01)
    assert late[1] == pytest.approx(early[1], abs=1e-9)


def test_a_column_of_the_grid_is_a_cast_for_ballast_and_glide():
    ocean = GriddedOcean(EXAMPLE, "t", ORIGIN)
    cast = ocean.column(0.0, 0.0, 0.0)
    depth = np.array([5.0, 30.0, 120.0])
    rho, temp, _ = ocean.water(0.0, 0.0, depth, 0.0)
    np.testing.assert_allclose(cast.temperature(depth), temp, atol=1e-9)
    np.testing.assert_allclose(cast.density(depth), rho, atol=0.02)
    same = ocean_from_file(SCENARIOS / "ocean_model.nc")
    assert same.source.endswith("ocean_model.nc")


def _write(path, dims=("depth", "lat", "lon"), t_units="degC", z_units="m", lat_units=None):
    depth, lat, lon = [0.0, 50.0, 200.0], [36.79, 36.81], [-121.91, -121.89]
    sizes = {"depth": 3, "lat": 2, "lon": 2, "station": 2}
    shape = tuple(sizes[d] for d in dims)
    coords = {"depth": ("depth", depth, {"units": z_units})}
    coords["lat"] = ("lat", lat, {"units": lat_units or "degrees_north"})
    coords["lon"] = ("lon", lon, {"units": "degrees_east"})
    coords = {k: v for k, v in coords.items() if k in dims}
    data = {
        "temperature": (dims, np.full(shape, 12.0), {"units": t_units}),
        "salinity": (dims, np.full(shape, 34.0), {"units": "1"}),
    }
    xr.Dataset(data, coords=coords).to_netcdf(path)
    return path


@pytest.mark.parametrize(
    "kwargs, field, words",
    [
        ({"t_units": "K"}, "ocean.temperature_var", "'temperature'"),
        ({"z_units": "km"}, "ocean.z", "'depth'"),
        ({"lat_units": "radians"}, "ocean.y", "'lat'"),
        ({"dims": ("depth", "station")}, "ocean.temperature_var", "dimensions"),
        ({"dims": ("lat", "lon")}, "ocean.z", "no depth coordinate"),
    ],
)
def test_a_file_with_wrong_dimensions_or_units_is_refused_naming_file_and_variable(
    tmp_path, kwargs, field, words
):
    path = _write(tmp_path / "bad.nc", **kwargs)
    with pytest.raises(ScenarioError) as err:
        GriddedOcean(OceanConfig(file=str(path), z="depth"), "m.toml", ORIGIN)
    assert err.value.field == field and "bad.nc" in str(err.value) and words in str(err.value)


def test_a_bad_ocean_file_ends_a_run_in_one_line_with_code_2(tmp_path, capsys):
    path = _write(tmp_path / "kelvin.nc", t_units="K")
    code = main(["run", "paper_sect5_mujoco", "--out", str(tmp_path / "out"), "--quiet",
                 "--set", f'ocean={{file="{path}", z="depth"}}'])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert "kelvin.nc" in err[0] and "ocean.temperature_var" in err[0] and "'K'" in err[0]


def test_the_mission_in_an_ocean_models_water_feels_its_density(tmp_path):
    out = tmp_path / "run"
    main(["run", "paper_sect5_mujoco_slope", "--out", str(out), "--no-plot", "--quiet",
          "--set", "mission.samples=12"])  # fmt: skip
    with xr.open_dataset(out / "trajectory.nc") as log:
        rho = log["density"].values[1:]
        depth = log["depth"].values[1:]
        x, y, t = log["x"].values[1:], log["y"].values[1:], log["time"].values
    ocean = GriddedOcean(EXAMPLE, "t", ORIGIN)
    seconds = ((t - t[0]) / np.timedelta64(1, "s"))[1:, None]
    expected, _, _ = ocean.water(x, y, depth, np.broadcast_to(seconds, x.shape))
    # the plant holds the water of a stretch's middle; a glider moves 0.1 m/s vertically
    assert np.nanmax(np.abs(rho - expected)) < 0.05
    assert np.nanmax(rho) - np.nanmin(rho) > 0.5  # the gliders cross the thermocline


def _cmems_like(path, lon=(-121.91, -121.89), times=None, z_attrs=None, depth=(0.0, 50.0, 200.0)):
    """A file laid out as Copernicus gives it: thetao (potential, degrees_C), so, lat/lon."""
    lat, lons = np.array([36.79, 36.81]), np.array(lon)
    dims, shape = ("depth", "latitude", "longitude"), (len(depth), 2, 2)
    profile = np.interp(np.abs(depth), [0.0, 50.0, 200.0], [15.0, 10.0, 8.0])
    theta = np.broadcast_to(profile[:, None, None], shape)
    coords = {
        "depth": ("depth", np.array(depth), z_attrs or {"units": "m", "positive": "down"}),
        "latitude": ("latitude", lat, {"units": "degrees_north"}),
        "longitude": ("longitude", lons, {"units": "degrees_east"}),
    }
    if times is not None:
        dims, shape = ("time", *dims), (len(times), *shape)
        theta = np.broadcast_to(theta, shape)
        coords["time"] = ("time", np.array(times, dtype="datetime64[ns]"))
    data = {
        "thetao": (dims, theta.copy(), {"units": "degrees_C",
                   "standard_name": "sea_water_potential_temperature"}),
        "so": (dims, np.full(shape, 34.0), {"units": "1e-3",
               "standard_name": "sea_water_salinity"}),
    }  # fmt: skip
    xr.Dataset(data, coords=coords).to_netcdf(path)
    return path


def test_an_ocean_models_file_is_read_by_its_standard_names_with_potential_temperature(tmp_path):
    path = _cmems_like(tmp_path / "cmems.nc")
    cast = ocean_from_file(path)  # thetao/so, latitude/longitude, degrees_C: found by their names
    p_dbar = gsw.p_from_z(-200.0, 36.8)
    sa = gsw.SA_from_SP(34.0, p_dbar, -121.9, 36.8)
    expected = gsw.rho(sa, gsw.CT_from_pt(sa, 8.0), p_dbar)  # potential 8 degC at 200 m
    assert cast.density(200.0) == pytest.approx(float(expected), abs=0.02)
    assert cast.temperature(200.0) > 8.0  # in situ: warmer than the potential temperature


def test_longitudes_0_360_and_a_depth_axis_pointing_up_read_as_the_usual_ones(tmp_path):
    usual = ocean_from_file(_cmems_like(tmp_path / "a.nc"))
    wrapped = ocean_from_file(_cmems_like(tmp_path / "b.nc", lon=(238.09, 238.11)))
    up = ocean_from_file(_cmems_like(tmp_path / "c.nc", z_attrs={"units": "m", "positive": "up"},
                                     depth=(-200.0, -50.0, 0.0)))  # fmt: skip
    for depth in (10.0, 120.0):
        assert wrapped.density(depth) == pytest.approx(usual.density(depth), abs=1e-9)
    assert up.density(120.0) > up.density(10.0) and up.temperature(199.0) < 10.0
    with pytest.raises(ScenarioError, match="above the sea"):
        ocean_from_file(_cmems_like(tmp_path / "d.nc", z_attrs={"units": "m"},
                                    depth=(-200.0, -50.0, 0.0)))  # fmt: skip
    with pytest.raises(ScenarioError, match="repeats a value"):
        ocean_from_file(_cmems_like(tmp_path / "e.nc", depth=(0.0, 50.0, 50.0)))


def test_the_files_times_count_from_the_missions_start_which_must_lie_within_them(tmp_path):
    days = ["2025-05-31T00:00", "2025-06-02T00:00"]
    path = _cmems_like(tmp_path / "t.nc", times=days)
    config = OceanConfig(file=str(path), temperature_var="thetao", salinity_var="so",
                         temperature_kind="potential", z="depth", t="time", lat="latitude",
                         lon="longitude")  # fmt: skip
    ocean = GriddedOcean(config, "m", ORIGIN, epoch=np.datetime64("2025-06-01T00:00"))
    assert ocean.grid.time_span() == (-86400.0, 86400.0)
    base = ["--out", str(tmp_path / "o"), "--quiet", "--set", f"ocean={config.model_dump_json()}"]
    code = main(["run", "paper_sect5_mujoco", *base, "--set",
                 'mission.start_time="2025-07-01T00:00:00Z"'])  # fmt: skip
    assert code == 2  # a month after the file's last time


def test_a_vehicle_starting_outside_the_ocean_grid_is_refused(tmp_path, capsys):
    path = _cmems_like(tmp_path / "far.nc", lon=(-120.01, -120.0))  # 170 km east
    ocean = (f'ocean={{file="{path}", temperature_var="thetao", salinity_var="so", '
             f'z="depth", lat="latitude", lon="longitude"}}')  # fmt: skip
    code = main(["run", "paper_sect5_mujoco", "--out", str(tmp_path / "o"), "--quiet",
                 "--set", ocean])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "outside the grid" in err[0] and "far.nc" in err[0]
