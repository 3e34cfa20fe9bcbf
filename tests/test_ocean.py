"""Stratified water and a compressible hull: TEOS-10 density by depth, buoyancy, ballast."""

import json

import gsw
import numpy as np
import pytest

from controllers.lowctrl import FleetLowctrl, GliderLowctrl
from uuvsim.cli import main
from uuvsim.plant.hydrodynamics import GRAVITY, SLOCUM, steady_glide
from uuvsim.plant.mujoco import MujocoPlant
from uuvsim.plant.ocean import HullElasticity, Ocean, Water, ballast
from uuvsim.resources import data_dir
from uuvsim.units import FormationUnits

PROFILE = data_dir("scenarios") / "ocean_profile.csv"
UNIFORM = dict(depth_m=[0.0, 2000.0], temperature_c=[10.0, 10.0], salinity_psu=[35.0, 35.0])


def test_the_tabulated_density_is_teos10_between_the_grid_points():
    ocean = Ocean.from_csv(PROFILE)
    depth = np.linspace(0.3, 990.7, 400)  # off the 1 m grid
    depths, temps, salts = ocean.cast
    t, s = np.interp(depth, depths, temps), np.interp(depth, depths, salts)
    p = gsw.p_from_z(-depth, 36.8)
    sa = gsw.SA_from_SP(s, p, -121.9, 36.8)
    exact = gsw.rho(sa, gsw.CT_from_t(sa, t, p), p)
    assert np.abs(ocean.density(depth) - exact).max() < 1e-4
    assert ocean.density(50.0) - ocean.density(10.0) == pytest.approx(1.3, abs=0.05)


def test_a_glider_at_rest_at_depth_is_buoyed_by_the_local_water_and_its_compressed_hull():
    ocean = Ocean.from_csv(PROFILE)
    hull = HullElasticity(5e-10, 7e-5, 10.0)
    plant = MujocoPlant([("g", "slocum", 0, 0, 0, 300.0)], water=Water(ocean, hull))
    rho, volume = plant.water_at(0)
    v0 = plant.hull_volume(0)
    p, temp = ocean.pressure(300.0), ocean.temperature(300.0)
    assert rho == pytest.approx(ocean.density(300.0), rel=1e-12)
    assert volume == pytest.approx(v0 * (1 - 5e-10 * p + 7e-5 * (temp - 10.0)), rel=1e-12)
    assert 1e6 * (v0 - volume) == pytest.approx(1e6 * v0 * (5e-10 * p + 7e-5 * 3.0), rel=1e-9)
    # the applied force: buoyancy of that water on that volume (at rest: no hydrodynamics)
    plant.advance(plant.model.opt.timestep)
    force = plant.data.qfrc_applied[plant._dadr[0] + 2]
    assert force == pytest.approx(rho * GRAVITY * volume, rel=1e-4)
    tank = MujocoPlant([("g", "slocum", 0, 0, 0, 300.0)])
    assert tank.water_at(0) == (1025.0, tank.hull_volume(0))  # no ocean: the tank


def test_denser_water_slows_a_dive_as_the_net_buoyancy_says():
    # same pump (-230 cc), same pitch: in water 2.3 kg/m3 denser the glider, ballasted for
    # 1025, has less net weight, and the steady speed follows sqrt(net buoyancy)
    from uuvsim.plant.glide import fly_steady_glide

    tank = fly_steady_glide(26.0, -230.0, depth=60.0)
    ocean = Ocean(**UNIFORM)
    dense = fly_steady_glide(26.0, -230.0, depth=60.0, ocean=ocean)
    plant = MujocoPlant([("g", "slocum", 0, 0, 0, 60.0)])
    mass = plant.mass(0)

    def net_volume(rho, volume):  # m^3 of water whose weight is the net weight
        return abs(rho * (volume - 230e-6) - mass) / rho

    expected = steady_glide(
        SLOCUM, np.radians(26.0), net_volume(dense.density_kg_m3, dense.hull_volume_l / 1e3),
        dense.density_kg_m3,
    ).speed / steady_glide(
        SLOCUM, np.radians(26.0), net_volume(1025.0, tank.hull_volume_l / 1e3), 1025.0
    ).speed  # fmt: skip
    assert dense.density_kg_m3 - tank.density_kg_m3 == pytest.approx(2.27, abs=0.05)
    assert expected < 0.8  # a change worth measuring: about a quarter slower
    assert dense.speed_through_water / tank.speed_through_water == pytest.approx(expected, rel=0.01)


def test_the_compiled_flight_in_stratified_water_is_the_flight_tick_by_tick_to_the_bit():
    runs = []
    for compiled in (False, True):
        plant = MujocoPlant(
            [("a", "slocum", 0, 0, 0, 12.0), ("b", "slocum", 40, 0, 1.0, 45.0)],
            timestep=0.05, water=Water(Ocean.from_csv(PROFILE), HullElasticity(5e-10, 7e-5, 10.0)),
        )  # fmt: skip
        units = FormationUnits(30.0, 30.0)
        ctrls = [GliderLowctrl(plant, i, units, depth_band=(10.0, 50.0)) for i in range(2)]
        fleet = FleetLowctrl(ctrls)
        for k in range(4):
            for c in ctrls:
                c.set_setpoint([0.3, 0.0, 0.2 * (-1) ** k])
            if compiled:
                assert fleet.fly(60, 0.5)
            else:
                for _ in range(60):
                    plant.set_commands(fleet.tick(0.5))
                    plant.advance(0.5)
        runs.append(np.concatenate([plant.data.qpos, plant.data.qvel, plant._rho, plant._volume]))
    assert np.array_equal(runs[0], runs[1])
    assert np.ptp(runs[0][-4:-2]) > 0.1  # two depths, two densities: the water mattered


def test_ballast_makes_the_glider_neutral_where_it_says(capsys):
    ocean = Ocean.from_csv(PROFILE)
    plant = MujocoPlant([("g", "slocum", 0, 0, 0, 30.0)], water=Water(ocean))
    mass, v0 = plant.mass(0), plant.hull_volume(0)
    trim = ballast(ocean, (10.0, 50.0), mass, v0, HullElasticity())
    for row in trim["depths"]:
        rho, volume = ocean.density(row["depth_m"]), row["hull_volume_l"] / 1e3
        # neutral: the water displaced with the pump at the stated volume weighs the glider
        assert rho * (volume + row["neutral_pump_cc"] * 1e-6) == pytest.approx(mass, rel=1e-12)
        assert rho * volume == pytest.approx(mass + row["trim_kg"], rel=1e-12)
    assert trim["depths"][0]["neutral_pump_cc"] > 0 > trim["depths"][2]["neutral_pump_cc"]
    code = main(["ballast", "--ocean", str(PROFILE), "--depth-band", "10,50", "--json"])
    printed = json.loads(capsys.readouterr().out)
    assert code == 0 and printed["trim_kg"] == pytest.approx(trim["trim_kg"])


def test_below_the_cast_pressure_and_density_go_on_growing_with_depth():
    ocean = Ocean.from_csv(PROFILE)  # the cast ends at 1000 m
    assert ocean.pressure(1500.0) == pytest.approx(1e4 * gsw.p_from_z(-1500.0, 36.8), rel=1e-6)
    assert ocean.density(1500.0) > ocean.density(1000.0) + 2.0
    assert ocean.temperature(1500.0) == ocean.temperature(1000.0)


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        (
            "ocean={depth_m=[0, 10, 20], temperature_c=[10, 10], salinity_psu=[35, 35, 35]}",
            "temperature_c: expected one value per depth",
        ),
        ("ocean={profile='cast.csv', depth_m=[0, 10]}", "expected one of: profile = CSV FILE"),
        ("plant.kind=kinematic", 'ocean: expected plant.kind = "mujoco"'),
    ],
)
def test_a_bad_ocean_section_is_refused_at_load_naming_the_field(override, expected):
    from uuvsim.errors import UserError
    from uuvsim.scenario import load_scenario, scenario_path

    with pytest.raises(UserError, match="ocean") as err:
        load_scenario(scenario_path("paper_sect5_mujoco_ocean"), [override])
    assert expected in str(err.value) and "\n" not in str(err.value)


def test_the_glider_dac_export_of_a_stratified_run_carries_its_density(tmp_path):
    import netCDF4

    main(["run", "paper_sect5_mujoco_ocean", "--set", "mission.samples=30", "--out",
          str(tmp_path / "run"), "--no-plot", "--quiet"])  # fmt: skip
    assert main(["export", str(tmp_path / "run"), "--format", "ioos-dac", "--out",
                 str(tmp_path / "dac")]) == 0  # fmt: skip
    first = sorted((tmp_path / "dac").glob("*.nc"))[0]
    with netCDF4.Dataset(first) as nc:
        density, pressure = nc["density"][:], nc["pressure"][:]
    assert np.ptp(density) > 0.3 and density.min() > 1024.5  # the cast's, not the tank's 1025
    assert np.all(np.diff(pressure) * np.diff(density) >= -1e-9)  # denser deeper


def test_a_glider_ballasted_for_its_water_is_neutral_at_the_depth_asked():
    ocean = Ocean.from_csv(PROFILE)
    plant = MujocoPlant([("g", "slocum", 0, 0, 0, 40.0)], water=Water(ocean, ballast_depth=40.0))
    rho, volume = plant.water_at(0)
    assert rho * volume == pytest.approx(plant.mass(0), rel=1e-12)  # neutral at zero pump
    plant.advance(plant.model.opt.timestep)
    force = plant.data.qfrc_applied[plant._dadr[0] + 2]
    assert force == pytest.approx(plant.mass(0) * GRAVITY, rel=1e-4)
    untrimmed = MujocoPlant([("g", "slocum", 0, 0, 0, 40.0)], water=Water(ocean))
    assert untrimmed.water_at(0)[0] * untrimmed.water_at(0)[1] > plant.mass(0) + 0.02


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        ("depth_m,temperature_c\n0,10\n", "salinity_psu: expected a column of that name"),
        (
            "depth_m,temperature_c,salinity_psu\n0,10,35\n5,x,35\n",
            "temperature_c: expected a number on line 3, got 'x'",
        ),
        ("depth_m,temperature_c,salinity_psu\n", "expected a header"),
        ("depth_m,temperature_c,salinity_psu\n10,10,35\n5,10,35\n", "depth_m: expected depths"),
        ("depth_m,temperature_c,salinity_psu\n0,10,35\n5,10,55\n", "salinity_psu: expected"),
    ],
)
def test_a_bad_profile_is_one_line_naming_the_file_and_the_column(
    tmp_path, capsys, content, expected
):
    path = tmp_path / "cast.csv"
    path.write_text(content)
    code = main(["ballast", "--ocean", str(path), "--depth-band", "10,50"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and str(path) in err[0] and expected in err[0]


def test_the_paper_mission_in_stratified_water_keeps_its_band_and_re_forms(tmp_path):
    import xarray as xr

    code = main(["run", "paper_sect5_mujoco_ocean", "--out", str(tmp_path), "--quiet"])
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert code == 0 and all(r["settling_samples"] is not None for r in metrics["reconfigurations"])
    ocean = Ocean.from_csv(PROFILE)
    with xr.open_dataset(tmp_path / "trajectory.nc") as ds:
        depth, density = ds.depth.values, ds.density.values
        assert ds.density.attrs["standard_name"] == "sea_water_density"
        assert float(ds.hull_volume.max()) < 52.684  # never larger than at the surface
    assert np.nanmax(depth) < 52.0  # LOWCTRL still inflects at the band's bottom
    # the density logged is the cast's at the depth logged (held over the last half second)
    assert np.nanmax(np.abs(density - ocean.density(depth))) < 0.01
    assert (tmp_path / "water.png").stat().st_size > 10_000


def test_a_run_in_the_tank_logs_no_water():
    import xarray as xr

    from uuvsim.scenario import load_scenario, scenario_path
    from uuvsim.simulation import Simulation

    sc = load_scenario(scenario_path("paper_sect5_mujoco"), ["mission.samples=3"])
    ds = Simulation(sc).run().record.to_dataset(30.0, 30.0, {})
    assert isinstance(ds, xr.Dataset) and "density" not in ds and "hull_volume" not in ds


@pytest.mark.parametrize("depth", [50.0, 300.0, 900.0])
@pytest.mark.parametrize("ballast_cc", [-230.0, 230.0])
def test_steady_glides_at_depth_match_the_flight_model_in_that_water(depth, ballast_cc):
    # the published steady-glide equations (gliderflight's), given the density, the pressure
    # and eps of the window the MuJoCo glider settled in: its net buoyancy is what they need
    from uuvsim.plant.glide import fly_steady_glide

    glide = fly_steady_glide(26.0, ballast_cc, depth=depth, ocean=Ocean.from_csv(PROFILE))
    mass = MujocoPlant([("g", "slocum", 0, 0, 0, 10.0)]).mass(0)
    rho, volume = glide.density_kg_m3, glide.hull_volume_l / 1e3
    net = (rho * (volume + ballast_cc * 1e-6) - mass) / rho  # m^3, positive climbs
    model = steady_glide(SLOCUM, np.radians(26.0), abs(net), rho)
    assert np.sign(glide.vertical_speed) == np.sign(net) == np.sign(ballast_cc)
    assert glide.speed_through_water == pytest.approx(model.speed, rel=0.01)
    assert abs(abs(glide.glide_angle_deg) - np.degrees(model.glide_angle)) < 0.2
