"""Dead reckoning through the water, the current from surface fixes, and the replay of both."""

import numpy as np
import xarray as xr

from tests.test_loc import assert_replays_exactly, settings_of
from uuvsim.estimation.drift import SurfaceDrift
from uuvsim.estimation.replay import replay
from uuvsim.output.run_files import write_outputs
from uuvsim.plant.currents import CurrentField
from uuvsim.plant.kinematic import KinematicPlant
from uuvsim.scenario import load_scenario, scenario_path
from uuvsim.sensors import VehicleSensors
from uuvsim.simulation import Simulation

EAST = {"kind": "uniform", "u": 0.3, "v": -0.1}


def test_kinematic_water_track_is_the_commanded_movement_without_the_current():
    plant = KinematicPlant(["a"], [[0.0, 0.0, 0.5]], current=CurrentField.from_config(EAST))
    plant.reset_water_track()
    plant.set_command(0, [2.0, 0.5, 0.1])
    plant.advance(10.0)
    np.testing.assert_allclose(plant.water_track()[0], [20.0, 5.0, 1.0], atol=1e-12)
    # over ground the current moved it too, 3 m east and 1 m south
    moved = plant.poses()[0, :2]
    c, s = np.cos(0.5), np.sin(0.5)
    np.testing.assert_allclose(moved - [c * 20 - s * 5, s * 20 + c * 5], [3.0, -1.0], atol=1e-12)


def test_mujoco_water_track_follows_the_hull_through_the_water():
    from uuvsim.plant.mujoco import MujocoPlant

    current = CurrentField.from_config({"kind": "uniform", "u": 0.1})
    plant = MujocoPlant([("g", "slocum", 0.0, 0.0, 0.0, 50.0)], current=current, timestep=0.05)
    plant.set_command(0, [0.1, 0.005, -230.0])  # dive at about 27 deg, turning
    plant.advance(120.0)  # settle into the glide
    start = plant.poses()[0].copy()
    plant.reset_water_track()
    for _ in range(60):
        plant.advance(0.5)
    end = plant.poses()[0]
    track = plant.water_track()[0]
    # ground movement = movement through the water + 30 s of current, in the start frame
    c, s = np.cos(start[2]), np.sin(start[2])
    ground = end[:2] - start[:2] - np.array([0.1 * 30.0, 0.0])
    forward, lateral = c * ground[0] + s * ground[1], -s * ground[0] + c * ground[1]
    assert track[0] > 3.0  # it glides forward through the water
    assert abs(track[0] - forward) < 0.05 and abs(track[1] - lateral) < 0.05


def test_dead_reckoning_noise_has_the_scenario_sigma_and_its_own_stream():
    sc = load_scenario(
        scenario_path("paper_sect5_loc"),
        ["sensors.water_track_sigma_m_s=0.01", "sensors.turn_sigma_deg=0.5"],
    )
    sensors = VehicleSensors(sc.sensors, 100.0, [0, 7, 0], sample_time_s=100.0)
    quiet = VehicleSensors(
        load_scenario(scenario_path("paper_sect5_loc")).sensors, 100.0, [0, 7, 0], 100.0
    )
    poses, depths = np.zeros((2, 3)), np.full(2, 20.0)
    truth = np.array([50.0, 2.0, 0.2])
    draws = np.array([sensors.read(0, poses, depths, 2, truth).movement for _ in range(4000)])
    plain = [quiet.read(0, poses, depths, 2, truth) for _ in range(3)]
    assert np.allclose(draws.mean(axis=0), [0.5, 0.02, 0.2], atol=0.01)
    # 0.01 m/s over 100 s is 1 m, 0.01 units; the gyro's 0.5 deg per sample
    np.testing.assert_allclose(draws.std(axis=0), [0.01, 0.01, np.radians(0.5)], rtol=0.05)
    assert plain[0].movement == (0.5, 0.02, 0.2)  # no noise set: the movement as it was
    # the other sensors draw as they did without dead reckoning: same seed, same headings
    noisy = VehicleSensors(sc.sensors, 100.0, [0, 7, 0], sample_time_s=100.0)
    none = VehicleSensors(sc.sensors, 100.0, [0, 7, 0], sample_time_s=100.0)
    for _ in range(3):
        a, b = noisy.read(0, poses, depths, 2, truth), none.read(0, poses, depths, 2)
        assert (a.heading, a.range, a.depth_m) == (b.heading, b.range, b.depth_m)


def test_surface_drift_learns_the_current_and_the_replay_reproduces_the_estimate(tmp_path):
    # 0.03 m/s east, 0.01 m/s south: per 100 s sample 0.03 and -0.01 units of 100 m
    overrides = [
        'current.kind="uniform"',
        "current.u=0.03",
        "current.v=-0.01",
        "localization.current_from_fixes=true",
        "localization.current_sigma_m_s=0.03",
        "faults.f1.enabled=false",
        "mission.samples=70",
    ]
    sc = load_scenario(scenario_path("paper_sect5_loc"), overrides)
    sim = Simulation(sc)
    result = sim.run()
    main = next(a for a in sim.agents if a.is_main_leader)
    np.testing.assert_allclose(main.loc.drift.per_sample, [0.03, -0.01], atol=0.003)
    # after the first surfacing (k = 40) the main leader's estimate drifts with the water
    est, truth = result.record.estimate, result.record.q
    late = np.abs(est[50:70, :, :2] - truth[50:70, :, :2]).max()
    early = np.abs(est[35:40, :, :2] - truth[35:40, :, :2]).max()
    assert late < 0.5 * early
    write_outputs(result, tmp_path, plot=False)
    with xr.open_dataset(tmp_path / "trajectory.nc") as ds:
        assert {"dr_forward", "dr_lateral", "dr_turn"} <= set(ds.variables)
        again = replay(
            ds,
            settings_of(sc, True),
            sc.localization.initial_sigma_m / 100.0,
            start=est[0],
            drift=SurfaceDrift(),
        )
    np.testing.assert_allclose(again[:60], est[:60], atol=1e-6)
    assert_replays_exactly(result, tmp_path / "exact")  # the drift estimate, replayed too


def test_ranges_to_every_vehicle_are_logged_and_replayed(tmp_path):
    overrides = ['sensors.range_to="all"', "faults.f1.enabled=false", "mission.samples=50"]
    sc = load_scenario(scenario_path("paper_sect5_loc"), overrides)
    result = Simulation(sc).run()
    write_outputs(result, tmp_path, plot=False)
    est = result.record.estimate
    with xr.open_dataset(tmp_path / "trajectory.nc") as ds:
        ranges = ds["meas_range_all"].values
        # four ranges per vehicle and sample, less the 5 % dropouts; none to itself
        assert np.all(np.isnan(ranges[:, np.arange(5), np.arange(5)]))
        assert 0.9 < np.isfinite(ranges).sum() / (50 * 5 * 4) < 1.0
        again = replay(
            ds, settings_of(sc, True), sc.localization.initial_sigma_m / 100.0, start=est[0]
        )
    np.testing.assert_allclose(again[:45], est[:45], atol=1e-6)
    assert_replays_exactly(result, tmp_path / "exact")  # ranges to all, replayed to the end
    # more ranges, a better relative estimate than with the leader's range alone
    leader_only = Simulation(load_scenario(scenario_path("paper_sect5_loc"), overrides[1:])).run()
    assert rmse(est, result) < rmse(leader_only.record.estimate, leader_only)


def rmse(est, result):
    q = result.record.q[: result.record.samples]
    lead = result.record.leader[: result.record.samples]
    errs = [
        (est[k, lead[k, i] - 1, :2] - est[k, i, :2]) - (q[k, lead[k, i] - 1, :2] - q[k, i, :2])
        for k in range(1, len(q))
        for i in range(5)
        if lead[k, i] > 0
    ]
    return float(np.sqrt(np.mean(np.sum(np.square(errs), axis=1))))
