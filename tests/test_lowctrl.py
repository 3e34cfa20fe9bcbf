"""LOWCTRL on the MuJoCo glider: heading and speed steps, depth band, surfacing, faults."""

import json

import numpy as np
import pytest

from controllers.lowctrl import FleetLowctrl, GainsError, GliderLowctrl, load_gains
from uuvsim.agent.lowctrl import LowLevelFault
from uuvsim.plant.currents import CurrentField
from uuvsim.plant.mujoco import MujocoPlant
from uuvsim.tools.tune import heading_step, speed_step, step_figures
from uuvsim.units import FormationUnits

DT = 0.05  # s, physics step


@pytest.fixture(scope="module")
def gains():
    return load_gains()


@pytest.mark.parametrize("current", [(0.0, 0.0), (0.0, 0.1)])
def test_30_deg_heading_step_settles_without_overshoot(gains, current):
    # Heading east, the 0.1 m/s current (north) is a cross current.
    t, y = heading_step(gains, 30.0, current=current, physics_dt=DT, pre=30.0, run=60.0)
    f = step_figures(t, y, 30.0)
    assert f.overshoot <= 10.0
    assert f.settling_time < 30.0  # inside +-0.6 deg
    assert abs(f.steady_state_error) < 0.6


def test_30_deg_course_step_in_a_cross_current_settles(gains):
    # Course over ground: the current estimate sets the crab angle, the integral the rest.
    t, y = heading_step(
        gains, 30.0, current=(0.0, 0.1), track="course", physics_dt=DT, pre=30.0, run=90.0
    )
    f = step_figures(t, y, 30.0, settling=0.05)
    assert f.overshoot <= 10.0
    assert f.settling_time < 45.0
    assert abs(f.steady_state_error) < 1.5


def test_course_tracking_flies_against_the_current_it_is_told_not_the_true_one(gains):
    # LOWCTRL reads no current from the plant: told still water in a 0.1 m/s cross current it
    # crabs only as far as the integral takes it; told the current it holds the course sooner
    args = dict(current=(0.0, 0.1), track="course", physics_dt=DT, pre=30.0, run=60.0)
    t, told = heading_step(gains, 30.0, **args)
    _, unaware = heading_step(gains, 30.0, known_current=(0.0, 0.0), **args)
    late = t > 30.0
    assert np.abs(told[late] - 30.0).max() < 1.5
    assert np.abs(unaware[late] - 30.0).mean() > 2 * np.abs(told[late] - 30.0).mean()


def test_a_speed_step_inside_the_envelope_is_tracked(gains):
    t, y, v0 = speed_step(gains, 0.05, physics_dt=DT, pre=90.0, run=120.0)
    f = step_figures(t, y, 0.05, settling=0.1)
    assert 0.25 < v0 < 0.4
    assert f.overshoot <= 10.0
    assert f.settling_time < 60.0
    assert abs(f.steady_state_error) < 0.003  # m/s


def _fly(plant, ctrl, seconds, log=None):
    for _ in range(int(round(seconds / ctrl.dt))):
        plant.set_command(0, ctrl.tick())
        plant.advance(ctrl.dt)
        if log is not None:
            log.append((plant.depths()[0], ctrl.mode))


def test_depth_band_is_kept_with_inflections():
    plant = MujocoPlant([("g", "slocum", 0, 0, 0, 12.0)], timestep=DT, seabed_depth=200)
    ctrl = GliderLowctrl(plant, 0, FormationUnits(30.0, 30.0), depth_band=(10, 30))
    ctrl.set_setpoint([0.3, 0.0, 0.0])  # 0.3 m/s
    log = []
    _fly(plant, ctrl, 500.0, log)
    depth = np.array([d for d, _ in log])
    modes = [m for _, m in log]
    switches = sum(a != b for a, b in zip(modes, modes[1:], strict=False))
    assert switches >= 3  # dive, climb, dive, climb
    assert depth.max() < 32.0 and depth[200:].min() > 8.0  # the band, give or take 2 m


def test_surfacing_on_depth_target_zero():
    plant = MujocoPlant([("g", "slocum", 0, 0, 0, 20.0)], timestep=DT, seabed_depth=200)
    ctrl = GliderLowctrl(plant, 0, FormationUnits(30.0, 30.0), depth_band=(10, 30))
    ctrl.set_setpoint([0.3, 0.0, 0.0], depth_target_m=0.0)
    _fly(plant, ctrl, 240.0)
    assert ctrl.mode == "surfaced"
    assert plant.depths()[0] < 0.5
    # floating, it cannot fly what FORMCTRL asks: the applied movement says so
    assert np.all(ctrl.set_setpoint([0.3, 0.0, 0.5], depth_target_m=0.0) == 0)
    plant.reset_water_track()
    _fly(plant, ctrl, 30.0)
    assert np.all(np.abs(plant.water_track()[0, :2]) < 0.3)  # metres through the water
    # told to dive again, it flies the setpoint
    assert ctrl.set_setpoint([0.3, 0.0, 0.5], depth_target_m=20.0)[0] > 0


def test_escape_surfaces_a_frozen_glider_with_the_drop_weight():
    plant = MujocoPlant([("g", "slocum", 0, 0, 0, 20.0)], timestep=DT, seabed_depth=200)
    ctrl = GliderLowctrl(plant, 0, FormationUnits(30.0, 30.0), depth_band=(10, 60))
    ctrl.set_setpoint([0.3, 0.0, 0.0])
    _fly(plant, ctrl, 60.0)  # diving at full dive ballast
    ctrl.fault = LowLevelFault(recoverable=False)
    plant.set_actuator_freeze(0, True)
    assert ctrl.health() == (False, False)
    applied = ctrl.set_setpoint([0.3, 0.0, 0.1], emergency=True)
    assert np.all(applied == 0)  # the fleet plans round an escaping glider as not moving
    assert plant.weight_dropped(0)
    _fly(plant, ctrl, 400.0)
    assert plant.depths()[0] < 0.5


def test_set_setpoint_returns_what_the_glider_flies():
    plant = MujocoPlant([("g", "slocum", 0, 0, 0, 20.0)], timestep=DT)
    units = FormationUnits(30.0, 30.0)
    ctrl = GliderLowctrl(plant, 0, units)
    # from rest the glider flies less than the 0.3 commanded within the sample, and says so
    v, s, w = ctrl.set_setpoint([0.3, 0.2, 0.5])
    assert 0 < v < 0.3 and s == 0 and w == pytest.approx(0.5)
    # Below the slowest glide and beyond the turn-rate limit (3 deg/s over 30 s = pi/2).
    v, s, w = ctrl.set_setpoint([0.0, 0.0, 3.0])
    # (flown at the slowest glide, so at most that far)
    v_min = ctrl.gains.speed.k_horizontal * np.sqrt(ctrl.gains.speed.min_pump_cc)
    assert 0 < v <= v_min + 1e-9
    assert ctrl.speed_ref == pytest.approx(v_min)
    assert s == 0 and w == pytest.approx(np.pi / 2)


def _glider_flown(depth, samples, setpoint, seabed_depth=200, **ctrl_kwargs):
    """A glider started at ``depth`` m and flown ``samples`` 30 s samples at ``setpoint``."""
    plant = MujocoPlant([("g", "slocum", 0, 0, 0, depth)], timestep=DT, seabed_depth=seabed_depth)
    ctrl = GliderLowctrl(plant, 0, FormationUnits(30.0, 30.0), **ctrl_kwargs)
    for _ in range(samples):
        ctrl.set_setpoint(setpoint)
        _fly(plant, ctrl, 30.0)
    return plant, ctrl


def _applied_and_flown(plant, ctrl, setpoint, **kwargs):
    """Set ``setpoint``, fly one 30 s sample; return the applied and the water track flown."""
    applied = ctrl.set_setpoint(setpoint, **kwargs)
    plant.reset_water_track()
    _fly(plant, ctrl, 30.0)
    return applied, plant.water_track()[0]


def test_a_frozen_glider_reports_the_movement_it_glides_on():
    # frozen in a fast turning dive, the glider does not stop: what LOWCTRL reports as applied
    # is what it flies over the next sample (zero would miss it by 13 m)
    plant, ctrl = _glider_flown(20.0, 3, [0.44, 0.0, 0.15], 400, depth_band=(10.0, 300.0))
    units = ctrl.units
    ctrl.fault = LowLevelFault(recoverable=True)
    plant.set_actuator_freeze(0, True)
    for _ in range(3):
        (forward, sway, turn), flown = _applied_and_flown(plant, ctrl, [0.1, 0.0, -0.3])
        flown_forward, _, flown_turn = flown
        assert flown_forward / units.length_m > 0.3
        assert forward == pytest.approx(flown_forward / units.length_m, rel=0.05)
        assert sway == 0 and turn == pytest.approx(flown_turn, abs=0.02)
        assert abs(flown_turn) > 0.05  # the rudder froze over


def _three_gliders(dt=0.5):
    specs = [("a", "slocum", 0, 0, 0, 12.0), ("b", "slocum", 40, 0, 1.0, 30.0),
             ("c", "slocum", 0, 40, 2.0, 45.0)]  # fmt: skip
    plant = MujocoPlant(
        specs,
        CurrentField.from_config({"kind": "uniform", "u": 0.05, "v": 0.02}),
        timestep=DT,
        seabed_depth=200,
    )
    units = FormationUnits(30.0, 30.0)
    ctrls = [GliderLowctrl(plant, i, units, depth_band=(10.0, 50.0), dt=dt) for i in range(3)]
    return plant, ctrls


def test_an_emersion_climbs_at_the_speed_asked_and_escape_at_full_pump():
    pumps = {}
    for emergency in (False, True):
        plant = MujocoPlant([("g", "slocum", 0, 0, 0, 40.0)], timestep=DT, seabed_depth=200)
        ctrl = GliderLowctrl(plant, 0, FormationUnits(30.0, 30.0))
        ctrl.set_setpoint([0.15, 0.0, 0.0])
        _fly(plant, ctrl, 60.0)
        start = plant.depths()[0]
        for _ in range(5):
            ctrl.set_setpoint([0.15, 0.0, 0.0], depth_target_m=0.0, emergency=emergency)
            _fly(plant, ctrl, 30.0)
        assert ctrl.mode == "surface" and 1.0 < plant.depths()[0] < start  # on its way up
        pumps[emergency] = plant.vehicle_state(0).pump_cc
    full = ctrl.gains.speed.max_pump_cc
    asked = (0.15 / ctrl.gains.speed.k_horizontal) ** 2  # the steady glide at 0.15 m/s
    assert pumps[False] < 0.5 * full and abs(pumps[False] - asked) < 0.5 * asked
    assert pumps[True] > 0.95 * full


def test_the_fleet_tick_flies_as_each_controller_does_to_the_bit():
    # the same three gliders flown by their own ticks and by one fleet tick, with a turn, a
    # speed change, a fault (the failed path) and a recovery between the samples
    runs = []
    for fleet in (False, True):
        plant, ctrls = _three_gliders()
        together = FleetLowctrl(ctrls) if fleet else None
        commands = []
        for k in range(6):
            for i, c in enumerate(ctrls):
                c.set_setpoint([0.25 + 0.04 * i, 0.0, 0.3 * (-1) ** (k + i)])
            ctrls[1].fault = LowLevelFault(recoverable=True) if k in (2, 3) else None
            for _ in range(20):
                if fleet:
                    plant.set_commands(together.tick(ctrls[0].dt))
                else:
                    for i, c in enumerate(ctrls):
                        plant.set_command(i, c.tick())
                plant.advance(ctrls[0].dt)
                commands.append(plant.snapshot()["command"].copy())
        runs.append((np.array(commands), plant.poses(), [c.mode for c in ctrls]))
    (c0, p0, m0), (c1, p1, m1) = runs
    assert np.array_equal(c0, c1) and np.array_equal(p0, p1) and m0 == m1
    assert np.ptp(c0[:, 1, 2]) > 100  # the pumps really moved, the failed one too after it


def _shear(plant):
    # a current that changes with depth (0.1 m/s of shear over the 10-50 m band): the compiled
    # flight reads it from a table, tick by tick it is read in Python
    plant.current = CurrentField.from_config(
        {"kind": "profile", "depth": [0, 10, 50], "u": [0.12, 0.1, 0.0], "v": [0.0, 0.02, 0.05]}
    )


@pytest.mark.parametrize("dt", [0.5, 0.3, 0.75])  # a stretch per tick, shorter, longer
def test_a_sample_flown_in_one_compiled_call_is_the_flight_tick_by_tick_to_the_bit(dt):
    # six samples of 20 ticks, with turns, a fault and a recovery (the failed path), the
    # water track integrated over each sample after the first, in a current that changes with
    # depth, at LOWCTRL sample times that split the 0.5 s stretches of held current differently
    runs = []
    for compiled in (False, True):
        plant, ctrls = _three_gliders(dt)
        _shear(plant)
        fleet = FleetLowctrl(ctrls)
        tracks, commands = [], []
        for k in range(6):
            if k > 0:  # the first sample without a water track
                plant.reset_water_track()
            for i, c in enumerate(ctrls):
                c.set_setpoint([0.25 + 0.04 * i, 0.0, 0.3 * (-1) ** (k + i)])
            ctrls[1].fault = LowLevelFault(recoverable=True) if k in (2, 3) else None
            if compiled:
                assert fleet.fly(20, dt)
            else:
                for _ in range(20):
                    plant.set_commands(fleet.tick(dt))
                    plant.advance(dt)
            tracks.append(plant.water_track())
            commands.append(plant.snapshot()["command"].copy())
        state = np.concatenate([plant.data.qpos, plant.data.qvel, [plant.time]])
        runs.append((state, np.array(tracks), np.array(commands), [c.mode for c in ctrls]))
    (s0, t0, c0, m0), (s1, t1, c1, m1) = runs
    assert np.array_equal(s0, s1) and np.array_equal(c0, c1) and m0 == m1
    assert np.array_equal(t0, t1, equal_nan=True) and np.isnan(t0[0]).all()
    assert np.ptp(c0[:, 1, 2]) > 100 and np.ptp(t0[1:, :, 0]) > 1.0  # they really flew


def test_the_compiled_flight_leaves_a_changing_current_to_the_tick_by_tick_loop():
    plant, ctrls = _three_gliders()
    plant.current = CurrentField.from_config(
        {"kind": "tidal", "u": 0.05, "constituents": [{"u_amp": 0.1, "period": 44700.0}]}
    )
    before = plant.snapshot()["mujoco"]
    assert not FleetLowctrl(ctrls).fly(20, ctrls[0].dt)
    assert np.array_equal(plant.snapshot()["mujoco"], before) and plant.time == 0.0


def test_the_compiled_flight_stops_on_a_bad_command_or_an_instability(tmp_path, monkeypatch):
    from uuvsim.errors import SimulationError

    plant, ctrls = _three_gliders()
    fleet = FleetLowctrl(ctrls)
    assert fleet.fly(4, ctrls[0].dt) and plant.time == pytest.approx(2.0)
    ctrls[2]._state[0]["cmd_pump"] = np.nan
    with pytest.raises(ValueError, match="command of c must be 3 finite numbers"):
        fleet.fly(4, ctrls[0].dt)
    assert plant.time == pytest.approx(2.0)  # stopped before stepping
    ctrls[2]._state[0]["cmd_pump"] = 0.0
    monkeypatch.chdir(tmp_path)  # MuJoCo appends its warning to MUJOCO_LOG.TXT in the cwd
    plant.data.qvel[0] = 1e11
    with pytest.raises(SimulationError, match="unstable"):
        fleet.fly(4, ctrls[0].dt)


@pytest.mark.parametrize("compiled", [False, True])
def test_an_instability_on_the_last_step_of_a_stretch_stops_the_flight(
    compiled, tmp_path, monkeypatch
):
    # one physics step per tick: MuJoCo's warning comes on the stretch's last step, after
    # which it has reset the state to a finite one
    from uuvsim.errors import SimulationError

    plant, ctrls = _three_gliders(dt=DT)
    fleet = FleetLowctrl(ctrls)
    monkeypatch.chdir(tmp_path)  # MuJoCo appends its warning to MUJOCO_LOG.TXT in the cwd
    plant.data.qvel[0] = 1e11
    with pytest.raises(SimulationError, match="unstable"):
        if compiled:
            fleet.fly(1, DT)
        else:
            plant.advance(DT)


def test_a_snapshot_restores_the_held_current():
    # in a sheared current the held value is that of a mid-stretch depth: a restore must bring
    # it back, not read the field again where the vehicles are
    plant, ctrls = _three_gliders()
    _shear(plant)
    fleet = FleetLowctrl(ctrls)
    for c in ctrls:
        c.set_setpoint([0.3, 0.0, 0.2])
    fleet.fly(10, ctrls[0].dt)
    snap, flight = plant.snapshot(), plant.flight_data_fleet(np.empty((3, 15))).copy()
    fleet.fly(10, ctrls[0].dt)
    plant.restore(snap)
    assert np.array_equal(plant.flight_data_fleet(np.empty((3, 15))), flight)


def test_a_replaced_lowctrl_is_the_one_the_simulation_flies():
    from uuvsim.scenario import load_scenario, scenario_path
    from uuvsim.simulation import Simulation

    sim = Simulation(load_scenario(scenario_path("paper_sect5_mujoco"), ["mission.samples=2"]))
    old = sim.agents[0].lowctrl
    new = GliderLowctrl(sim.plant, 0, old.units, old.gains, old.depth_band, old.dt)
    sim.agents[0].lowctrl = new
    sim.run()
    assert sim.fleet_lowctrl.drives([a.lowctrl for a in sim.agents])
    assert new._state[0]["ref_t"] > 0 and old._state[0]["ref_t"] == 0  # only the new one ticked


def test_plant_set_commands_names_the_vehicle_with_a_bad_command():
    plant, ctrls = _three_gliders()
    bad = np.zeros((3, 3))
    bad[2, 1] = np.nan
    with pytest.raises(ValueError, match="command of c must be 3 finite numbers"):
        plant.set_commands(bad)
    with pytest.raises(ValueError, match=r"shape \(3, 3\)"):
        plant.set_commands(np.zeros((2, 3)))


def test_a_bad_gains_file_names_the_file_and_the_field(tmp_path, gains):
    data = gains.model_dump()
    data["heading"]["kp"] = -1.0
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(GainsError, match=r"bad\.json: heading\.kp"):
        load_gains(path)
    data["heading"]["kp"] = 1.0
    del data["speed"]
    path.write_text(json.dumps(data))
    with pytest.raises(GainsError, match=r"bad\.json: speed: Field required"):
        load_gains(path)
    path.write_text("{not json")
    with pytest.raises(GainsError, match="bad.json"):
        load_gains(path)
    with pytest.raises(GainsError, match="uuvsim tune"):
        load_gains(tmp_path / "missing.json")


def test_same_inputs_same_flight():
    def flight():
        field = CurrentField.from_config({"kind": "uniform", "u": 0.05, "v": 0.1})
        plant = MujocoPlant([("g", "slocum", 0, 0, 0, 15.0)], field, timestep=DT)
        ctrl = GliderLowctrl(plant, 0, FormationUnits(30.0, 30.0))
        ctrl.set_setpoint([0.3, 0.0, 0.3])
        _fly(plant, ctrl, 30.0)
        return plant.poses()

    assert np.array_equal(flight(), flight())


def test_the_applied_movement_is_the_one_flown():
    # a speed step: the predicted movement is what the glider flies over the sample, to well
    # within what the commanded one misses
    plant, ctrl = _glider_flown(20.0, 8, [0.15, 0.0, 0.0])
    units = ctrl.units
    applied, track = _applied_and_flown(plant, ctrl, [0.4, 0.0, 0.0])
    applied, flown = applied[0], track[0] / units.length_m
    assert abs(applied - flown) < 0.3 * abs(0.4 - flown)


def test_the_applied_movement_of_a_surfacing_is_the_one_flown():
    # a surfacing climbs to the surface, stops and floats; its dive back starts from rest: each
    # sample's prediction is what the glider flies
    plant, ctrl = _glider_flown(12.0, 4, [0.2, 0.0, 0.0], depth_band=(10.0, 30.0))
    units = ctrl.units
    targets = [0.0] * 5 + [20.0]
    for target in targets:
        applied, track = _applied_and_flown(plant, ctrl, [0.1, 0.0, 0.0], depth_target_m=target)
        applied, flown = applied[0], track[0] / units.length_m
        assert abs(applied - flown) < 0.03 + 0.2 * abs(0.1 - flown), (target, applied, flown)
    assert ctrl.mode == "dive"


def test_the_compiled_wrap_is_the_reference_wrap_off_minus_pi():
    from controllers.angles import wrap, wrap_angle

    angles = np.random.default_rng(3).uniform(-20.0, 20.0, 2000)
    compiled = np.array([wrap(a) for a in angles])
    assert np.abs(compiled - wrap_angle(angles)).max() < 1e-12
    assert wrap(np.pi) == pytest.approx(np.pi) and wrap_angle(np.pi) == pytest.approx(-np.pi)
