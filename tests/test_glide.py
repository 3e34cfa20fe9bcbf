"""Steady glides of the MuJoCo Slocum against the published flight model, and currents."""

import json

import numpy as np
import pytest

from controllers.pitch import PitchController
from uuvsim.cli import main
from uuvsim.plant.currents import CurrentField
from uuvsim.plant.glide import fly_steady_glide
from uuvsim.plant.hydrodynamics import SLOCUM, steady_glide
from uuvsim.plant.mujoco import MujocoPlant

DT = 0.05  # s, physics step; results agree with 0.02 s to 0.1 %


@pytest.fixture(scope="module")
def glides():
    """The glides checked against the flight model, each flown once."""
    return {cc: fly_steady_glide(26.0, cc, timestep=DT) for cc in (100, 230, -230, 450)}


def fly(plant, pitch, ballast, seconds, period=0.5, heading=None):
    """Hold ``pitch`` [rad], ``ballast`` [cc] and optionally ``heading`` [rad] on vehicle 0.

    Returns the states logged after every control period.
    """
    control, states = PitchController(), []
    for _ in range(int(seconds / period)):
        s = plant.vehicle_state(0)
        rudder = 0.0
        if heading is not None:  # PD heading hold; positive rudder turns to port
            error = np.angle(np.exp(1j * (heading - s.heading)))
            rudder = np.clip(2.0 * error - 5.0 * s.yaw_rate, -0.45, 0.45)
        plant.set_command(0, [rudder, control(pitch, s.pitch, period), ballast])
        plant.advance(period)
        states.append(plant.vehicle_state(0))
    return states


def test_neutral_ballast_holds_depth_while_pitching():
    plant = MujocoPlant([("g", "slocum", 0, 0, 0, 50.0)], timestep=DT)
    states = fly(plant, np.radians(20.0), 0.0, 90.0)
    w = np.array([s.velocity_ground[2] for s in states])
    assert np.max(np.abs(w)) < 0.01
    assert np.max(np.abs(w[-120:])) < 0.01  # the last 60 s
    assert abs(states[-1].depth - 50.0) < 0.3
    assert states[-1].pitch == pytest.approx(np.radians(20.0), abs=np.radians(1))


def test_neutral_ballast_after_a_dive_stops_the_vertical_motion():
    plant = MujocoPlant([("g", "slocum", 0, 0, 0, 50.0)], timestep=DT)
    fly(plant, np.radians(-26.0), -230.0, 60.0)
    fly(plant, 0.0, 0.0, 60.0)  # pump back to neutral, level the glider
    states = fly(plant, 0.0, 0.0, 60.0)
    w = np.array([s.velocity_ground[2] for s in states])
    assert np.max(np.abs(w)) < 0.01


def test_26_deg_230_cc_matches_the_slocum_flight_model(glides):
    g = glides[230]
    model = steady_glide(SLOCUM, np.radians(26.0), 230e-6)
    assert g.pitch_deg == pytest.approx(26.0, abs=0.3)
    assert 0.28 <= g.horizontal_speed <= 0.37
    assert g.horizontal_speed == pytest.approx(model.horizontal_speed, rel=0.02)
    assert g.speed_through_water == pytest.approx(model.speed, rel=0.02)
    assert abs(g.glide_angle_deg) == pytest.approx(np.degrees(model.glide_angle), abs=0.5)
    assert g.aoa_deg == pytest.approx(g.pitch_deg - g.glide_angle_deg)
    assert 1.0 < abs(g.aoa_deg) < 4.0
    assert g.vertical_speed > 0.1 and g.settle_s > 0


def test_the_glide_path_is_steeper_than_the_pitch_by_the_angle_of_attack(glides):
    # A glide angle of 21-26 deg at 26 deg pitch is sometimes quoted, from a "glide path
    # 23.6 deg" = 26 - 2.4. A steady glide whose lift balances the net buoyancy flies
    # a path steeper than its pitch (the published model's own solution is 28.4 deg), so the
    # band cannot be met; the figure that can be checked is the geometry itself.
    for g in glides.values():
        assert abs(g.glide_angle_deg) == pytest.approx(abs(g.pitch_deg) + abs(g.aoa_deg), abs=1e-6)
        assert abs(g.glide_angle_deg) > abs(g.pitch_deg)


def test_dive_and_climb_agree(glides):
    climb, dive = glides[230], glides[-230]
    assert dive.pitch_deg < 0 < climb.pitch_deg and dive.vertical_speed < 0
    assert dive.horizontal_speed == pytest.approx(climb.horizontal_speed, rel=0.1)
    assert abs(dive.glide_angle_deg) == pytest.approx(abs(climb.glide_angle_deg), rel=0.1)
    assert dive.speed_through_water == pytest.approx(climb.speed_through_water, rel=0.1)


def test_speed_grows_as_the_square_root_of_ballast(glides):
    ratio = {cc: glides[cc].speed_through_water / np.sqrt(cc) for cc in (100, 230, 450)}
    assert glides[100].speed_through_water < glides[230].speed_through_water
    assert glides[230].speed_through_water < glides[450].speed_through_water
    for cc in (100, 450):
        assert ratio[cc] == pytest.approx(ratio[230], rel=0.03)


def test_uniform_current_adds_to_the_through_water_velocity(glides):
    current = (0.15, -0.1)
    g = fly_steady_glide(26.0, 230.0, current=current, timestep=DT)
    still = glides[230]
    expected = np.array([still.horizontal_speed + current[0], current[1], still.vertical_speed])
    ground = np.array(g.ground_velocity)  # from the positions over the steady window
    assert np.linalg.norm(ground - expected) < 0.02 * np.linalg.norm(expected)
    assert g.speed_through_water == pytest.approx(still.speed_through_water, rel=0.01)


def test_depth_shear_bends_the_ground_track_of_a_dive():
    depth = [0.0, 100.0]
    shear = {"kind": "profile", "depth": depth, "u": [0.0, 0.0], "v": [0.0, 0.3]}
    field = CurrentField.from_config(shear)
    sheared = MujocoPlant([("g", "slocum", 0, 0, 0, 5.0)], field, timestep=DT)
    states = fly(sheared, np.radians(-26.0), -230.0, 300.0, period=1.0, heading=0.0)
    d = np.array([0.0, *[s.depth for s in states]])
    v_current = np.interp(d, depth, [0.0, 0.3])
    drift = np.sum(0.5 * (v_current[1:] + v_current[:-1]))  # trapezoid, 1 s steps
    y = states[-1].position[1]
    assert states[-1].depth > 40.0
    assert y == pytest.approx(drift, rel=0.03)  # drifts with the current where it is
    # The track curves: the crossing drift rate grows with depth.
    dy = np.diff([s.position[1] for s in states])
    assert dy[-10:].mean() > 3 * dy[10:20].mean() > 0
    assert abs(states[-1].heading) < np.radians(2.0)  # it was not steered across


def test_cli_reports_json(capsys):
    assert main(["glide", "--pitch", "26", "--ballast-cc", "-230", "--json"]) == 0
    figures = json.loads(capsys.readouterr().out)
    for key in (
        "pitch_deg",
        "glide_angle_deg",
        "aoa_deg",
        "speed_through_water",
        "horizontal_speed",
        "vertical_speed",
        "settle_s",
    ):
        assert key in figures
    assert figures["pitch_deg"] < 0 and figures["vertical_speed"] < 0


def test_cli_user_errors_exit_2(capsys):
    assert main(["glide", "--pitch", "26", "--ballast-cc", "230", "--model", "spray"]) == 2
    assert "spray" in capsys.readouterr().err
    assert main(["glide", "--pitch", "-26", "--ballast-cc", "230"]) == 2
    assert main(["glide", "--pitch", "26", "--ballast-cc", "9000"]) == 2
