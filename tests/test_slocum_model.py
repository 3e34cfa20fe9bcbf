"""The Slocum MJCF: folder contents, compilation, and 60 s of random commands without warnings."""

import mujoco
import numpy as np
import pytest

from uuvsim.errors import UserError
from uuvsim.plant.mujoco import MujocoPlant
from uuvsim.resources import data_dir

MODEL_DIR = data_dir("models") / "slocum"
SCENES = sorted(MODEL_DIR.glob("scene*.xml"))


def _warnings(data):
    return {mujoco.mjtWarning(i).name: w.number for i, w in enumerate(data.warning) if w.number}


def test_model_folder_has_its_files():
    for name in ("slocum.xml", "scene.xml", "README.md"):
        assert (MODEL_DIR / name).is_file(), name
    readme = (MODEL_DIR / "README.md").read_text()
    for word in ("mass", "buoyancy", "lift", "drag", "added mass", "Merckelbach"):
        assert word.lower() in readme.lower(), word


def test_vehicle_has_named_parts():
    model = mujoco.MjModel.from_xml_path(str(MODEL_DIR / "slocum.xml"))
    for joint in ("root", "battery", "rudder"):
        model.joint(joint)
    for site in ("cb", "pump", "imu", "pressure", "dvl", "altimeter", "gps", "wing_ac", "fin_ac"):
        model.site(site)
    assert {model.actuator(i).name for i in range(model.nu)} == {"battery", "rudder"}
    model.key("neutral_trim")
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.opt.density == 0.0  # built-in fluid forces off


def test_centre_of_gravity_below_centre_of_buoyancy():
    model = mujoco.MjModel.from_xml_path(str(MODEL_DIR / "slocum.xml"))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("neutral_trim").id)
    mujoco.mj_forward(model, data)
    body = model.body("glider").id
    offset = data.subtree_com[body] - data.site("cb").xpos
    assert -0.02 < offset[2] < -0.002  # a few mm bottom-heavy: righting moment
    assert abs(offset[0]) < 1e-3  # level at neutral trim


@pytest.mark.parametrize("scene", SCENES, ids=lambda p: p.name)
def test_scene_steps_60s_random_controls_without_warning(scene):
    model = mujoco.MjModel.from_xml_path(str(scene))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    rng = np.random.default_rng(0)
    lo, hi = model.actuator_ctrlrange.T
    while data.time < 60.0:
        data.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(model, data, nstep=25)
    assert np.all(np.isfinite(data.qpos))
    assert not _warnings(data)


def test_fleet_steps_60s_random_commands_with_hydrodynamics_without_warning():
    vehicles = [(f"g{i}", "slocum", 5.0 * i, 0.0, 0.3 * i, 20.0 + 3 * i) for i in range(3)]
    plant = MujocoPlant(vehicles, timestep=0.05, seabed_depth=40.0)
    rng = np.random.default_rng(1)
    lo = np.array([-0.45, -0.025, -500.0])
    for _ in range(30):
        for i in range(plant.n_vehicles):
            plant.set_command(i, rng.uniform(lo, -lo))
        plant.advance(2.0)
    assert plant.time == pytest.approx(60.0)
    assert np.all(np.isfinite(plant.poses()))
    assert not _warnings(plant.data)
    assert plant.model.body("g2/glider").id == plant.body_id(2)
    plant.model.actuator("g1/rudder"), plant.model.site("g0/imu")  # prefixed names


def test_fleet_places_vehicles_and_starts_neutral():
    plant = MujocoPlant([("a", "slocum", 10.0, -5.0, 1.0, 30.0), ("b", "slocum", 0, 0, 0, 5.0)])
    np.testing.assert_allclose(plant.poses()[0], [10.0, -5.0, 1.0], atol=1e-9)
    np.testing.assert_allclose(plant.depths(), [30.0, 5.0], atol=1e-9)
    plant.advance(20.0)
    np.testing.assert_allclose(plant.depths(), [30.0, 5.0], atol=0.01)


def test_unknown_vehicle_model_is_a_user_error():
    with pytest.raises(UserError, match="seaglider"):
        MujocoPlant([("a", "seaglider", 0, 0, 0, 10)])


def test_commands_are_rate_limited_and_clipped():
    plant = MujocoPlant([("a", "slocum", 0, 0, 0, 50.0)], timestep=0.05)
    plant.set_command(0, [1.0, 0.1, 900.0])  # beyond every limit
    plant.advance(2.0)
    s = plant.vehicle_state(0)
    assert s.pump_cc == pytest.approx(2.0 * 20.0)  # 20 cc/s
    np.testing.assert_allclose(s.command, [0.45, 0.025, 500.0])
    plant.advance(60.0)
    s = plant.vehicle_state(0)
    assert s.pump_cc == pytest.approx(500.0)
    assert s.rudder == pytest.approx(0.45, abs=0.02)
    assert s.battery == pytest.approx(0.025, abs=0.002)


def test_frozen_actuator_holds_its_position():
    plant = MujocoPlant([("a", "slocum", 0, 0, 0, 50.0)], timestep=0.05)
    plant.set_command(0, [0.0, 0.0, 100.0])
    plant.advance(2.0)
    plant.set_actuator_freeze(0, True, ["pump"])
    plant.set_command(0, [0.2, 0.0, -300.0])
    plant.advance(5.0)
    s = plant.vehicle_state(0)
    assert s.pump_cc == pytest.approx(40.0)
    assert s.frozen == (False, False, True)
    assert s.rudder > 0.1  # the rudder still obeys
    plant.set_actuator_freeze(0, False)
    plant.advance(1.0)
    assert plant.vehicle_state(0).pump_cc == pytest.approx(20.0)


def test_positive_rudder_turns_to_port():
    plant = MujocoPlant([("a", "slocum", 0, 0, 0, 50.0)], timestep=0.05)
    plant.set_command(0, [0.0, 0.004, -230.0])
    plant.advance(60.0)
    plant.set_command(0, [0.3, 0.004, -230.0])
    plant.advance(20.0)
    s = plant.vehicle_state(0)
    assert s.yaw_rate > np.radians(1.0)
    assert s.heading > np.radians(15.0)


def test_sensors_read_truth():
    plant = MujocoPlant([("a", "slocum", 0, 0, 0, 25.0)], timestep=0.05, seabed_depth=100.0)
    plant.advance(1.0)
    assert plant.sensor(0, "pressure_pos")[2] == pytest.approx(-25.05, abs=0.01)
    assert plant.sensor(0, "altimeter")[0] == pytest.approx(100 - 25 - 0.09, abs=0.05)
    assert plant.vehicle_state(0).altitude == pytest.approx(75.0, abs=0.01)


def test_flight_data_agrees_with_the_vehicle_state():
    from controllers.flight_data import FLIGHT_FIELDS
    from uuvsim.plant.currents import CurrentField

    current = CurrentField.from_config({"kind": "uniform", "u": 0.1, "v": -0.05})
    plant = MujocoPlant([("g", "slocum", 1.0, 2.0, 0.4, 20.0)], current, timestep=0.05)
    plant.set_command(0, [0.1, 0.01, -200.0])  # dive (battery forward), turning to port
    plant.advance(60.0)
    s, f = plant.vehicle_state(0), dict(zip(FLIGHT_FIELDS, plant.flight_data(0), strict=True))
    expected = {
        "depth": s.depth, "pitch": s.pitch, "heading": s.heading, "yaw_rate": s.yaw_rate,
        "speed_through_water": s.speed_through_water, "water_x": s.velocity_water[0],
        "water_y": s.velocity_water[1], "water_z": s.velocity_water[2],
        "ground_x": s.velocity_ground[0], "ground_y": s.velocity_ground[1],
        "rudder": s.rudder, "battery": s.battery, "pump_cc": s.pump_cc,
        "altitude": -1.0,  # the seabed lies beyond the altimeter's range: no bottom seen
    }  # fmt: skip
    assert set(expected) == set(FLIGHT_FIELDS)  # and no current: LOWCTRL cannot read the truth
    assert s.speed_through_water > 0.1 and abs(s.pitch) > 0.1  # a real glide, not a rest state
    for name, value in expected.items():
        assert f[name] == pytest.approx(value, abs=1e-12), name


def test_current_held_over_half_a_second_is_the_current_of_every_step(monkeypatch):
    # The plant reads the current at each vehicle once per CURRENT_HOLD_S; in a strongly sheared
    # current a dive through it must come out as if the current were read at every step.
    import uuvsim.plant.mujoco as plant_module
    from uuvsim.plant.currents import CurrentField

    shear = {"kind": "profile", "depth": [0.0, 100.0], "u": [0.0, 0.5], "v": [0.3, -0.3]}

    def dive(hold):
        monkeypatch.setattr(plant_module, "CURRENT_HOLD_S", hold)
        plant = MujocoPlant(
            [("g", "slocum", 0.0, 0.0, 0.0, 10.0)], CurrentField.from_config(shear), timestep=0.05
        )
        plant.set_command(0, [0.1, 0.01, -300.0])
        plant.advance(300.0)
        return plant.vehicle_state(0).position

    held, every_step = dive(0.5), dive(0.05)
    assert every_step[2] < -40.0  # it dived through 40 m of shear (0.2 m/s of it)
    assert np.linalg.norm(held - every_step) < 0.01  # metres, after 5 minutes (0.8 mm seen)


def test_an_integration_that_blows_up_stops_with_a_clear_error(tmp_path, monkeypatch):
    # MuJoCo resets a state with a huge velocity and goes on; the plant must not.
    from uuvsim.errors import SimulationError

    monkeypatch.chdir(tmp_path)  # MuJoCo appends its warning to MUJOCO_LOG.TXT in the cwd
    plant = MujocoPlant([("g", "slocum", 0.0, 0.0, 0.0, 20.0)], timestep=0.05)
    plant.data.qvel[0] = 1e11
    with pytest.raises(SimulationError, match="unstable"):
        plant.advance(0.5)
