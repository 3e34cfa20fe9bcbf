"""The MuJoCo glider against gliderflight, the published Slocum flight model, in stratified water.

gliderflight (Merckelbach et al. 2019) is given what a real glider's log gives it: time,
pressure, pitch, buoyancy change and the in-situ density; with the same coefficients, mass,
hull volume and compressibility, its steady and dynamic solutions are compared with the speed
through the water the MuJoCo glider flew.
"""

import gliderflight
import numpy as np
import pytest

from uuvsim.plant.glide import fly_steady_glide
from uuvsim.plant.hydrodynamics import SLOCUM
from uuvsim.plant.mujoco import MujocoPlant
from uuvsim.plant.ocean import Ocean
from uuvsim.plant.yo import fly_yo
from uuvsim.resources import data_dir

PROFILE = data_dir("scenarios") / "ocean_profile.csv"


def _model(kind, mass, volume):
    """gliderflight's model with the MuJoCo Slocum's coefficients (models/slocum/README.md)."""
    surge, _, heave = SLOCUM.added_mass
    if kind == "dynamic":
        model = gliderflight.DynamicGliderModel(
            rho0=1025.0, k1=surge / mass, k2=heave / mass, max_CPUs=1
        )
    else:
        model = gliderflight.SteadyStateGliderModel(rho0=1025.0)
    model.define(mg=mass, Vg=volume, Cd0=SLOCUM.cd0, S=SLOCUM.area, ah=SLOCUM.hull_lift_slope,
                 Cd1_hull=SLOCUM.hull_induced_drag, epsilon=5e-10)  # fmt: skip
    return model


@pytest.mark.parametrize("depth", [50.0, 300.0, 900.0])
@pytest.mark.parametrize("ballast_cc", [-230.0, 230.0])
def test_steady_glides_at_depth_match_gliderflights_steady_model(depth, ballast_cc):
    ocean = Ocean.from_csv(PROFILE)
    glide = fly_steady_glide(26.0, ballast_cc, depth=depth, ocean=ocean)
    plant = MujocoPlant([("g", "slocum", 0, 0, 0, 10.0)])
    model = _model("steady", plant.mass(0), plant.hull_volume(0))
    z = glide.depth_m
    n = 3  # a constant record: gliderflight differentiates the pressure for the depth rate
    result = model.solve({
        "time": np.arange(n, dtype=float), "pressure": np.full(n, ocean.pressure(z) / 1e5),
        "pitch": np.full(n, np.radians(glide.pitch_deg)), "buoyancy_change": np.full(n, ballast_cc),
        "density": np.full(n, glide.density_kg_m3),
    })  # fmt: skip
    angle = np.degrees(result.pitch[1] + result.alpha[1])
    assert glide.speed_through_water == pytest.approx(result.U[1], rel=0.01)
    assert glide.glide_angle_deg == pytest.approx(angle, abs=0.2)


def test_a_yo_through_the_stratified_cast_matches_gliderflights_dynamic_model():
    yo = fly_yo(Ocean.from_csv(PROFILE), (10.0, 150.0), 2400.0)  # two dives, two climbs
    plant = MujocoPlant([("g", "slocum", 0, 0, 0, 10.0)])
    model = _model("dynamic", plant.mass(0), plant.hull_volume(0))
    result = model.solve({"time": yo.time, "pressure": yo.pressure / 1e5, "pitch": yo.pitch,
                          "buoyancy_change": yo.pump, "density": yo.density})  # fmt: skip
    flown = yo.time > 120.0  # both start from rest; the first dive's transient is not the model's
    rms = np.sqrt(np.mean((result.U[flown] - yo.speed[flown]) ** 2))
    assert rms < 0.04  # measured 0.005 m/s
    assert yo.depth.max() > 140.0 and np.ptp(yo.density) > 1.5 and np.ptp(yo.pump) > 400


def test_uuvsim_yo_draws_the_dive_and_writes_its_arrays(tmp_path, capsys):
    import json

    from uuvsim.cli import main

    code = main(["yo", "--ocean", str(data_dir("scenarios") / "ocean_model.nc"), "--depth-band",
                 "10,60", "--minutes", "12", "--plot", str(tmp_path / "yo.png"), "--csv",
                 str(tmp_path / "yo.csv"), "--json"])  # fmt: skip
    figures = json.loads(capsys.readouterr().out)
    assert code == 0 and (tmp_path / "yo.png").stat().st_size > 10_000
    table = np.genfromtxt(tmp_path / "yo.csv", delimiter=",", names=True)
    assert len(table) == 12 * 60 * 2 and figures["inflections"] >= 2
    assert figures["depth_m"][1] == pytest.approx(table["depth_m"].max())
    assert 9.0 < figures["depth_m"][0] and figures["depth_m"][1] < 62.0  # the band, inflected
    assert figures["density_kg_m3"][1] - figures["density_kg_m3"][0] > 1.0  # the thermocline


def test_uuvsim_yo_refuses_a_bad_band_in_one_line(capsys):
    from uuvsim.cli import main

    assert main(["yo", "--depth-band", "60,10"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "depth band" in err[0]
