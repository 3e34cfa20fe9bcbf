"""LOC in the loop: the A-EKF's estimates drive the ND-MPC; surfacing, GPS, WAN, the guard."""

import numpy as np
import pytest
import xarray as xr

from tests.test_formation import AFTER_F2, AFTER_F3
from uuvsim.agent.loc import aekf_settings
from uuvsim.agent.surface import SurfaceFunction
from uuvsim.estimation.replay import replay, replay_exact, rmse_relative
from uuvsim.output.metrics import compute_metrics
from uuvsim.output.run_files import write_outputs
from uuvsim.scenario import load_scenario, scenario_path
from uuvsim.sensors import VehicleSensors
from uuvsim.simulation import Simulation

NO_FAULTS = ["faults.f1.enabled=false", "faults.f2.enabled=false", "faults.f3.enabled=false"]


def run(*overrides):
    sc = load_scenario(scenario_path("paper_sect5_loc"), list(overrides))
    result = Simulation(sc).run()
    return result, compute_metrics(result)


@pytest.fixture(scope="module")
def loc_run():
    return run()


def check_paper_results(m, limit=15):
    recs = m["reconfigurations"]
    assert [(r["k"], r["cause"]) for r in recs] == [(60, "f2"), (100, "f3")]
    for rec, expected in zip(recs, (AFTER_F2, AFTER_F3), strict=True):
        assert all(rec[name] == matrix for name, matrix in expected.items())
        assert rec["agreed"]
        assert rec["settling_samples"] is not None and rec["settling_samples"] <= limit
    assert m["min_separation"] >= m["collision_distance"]


def test_paper_results_hold_with_the_aekf_in_the_loop(loc_run):
    result, m = loc_run
    check_paper_results(m)
    loc = m["localization"]
    assert loc["filter"] == "aekf"
    # estimated leader-follower offsets within a tenth of the tolerance on average
    assert loc["rmse_relative"] < 0.1 * m["formation_tolerance"] * 3
    assert set(loc["rmse_position"]["per_vehicle"]) == {"V1", "V2", "V3", "V4", "V5"}
    assert loc["gps_fixes"] > 0 and loc["emergences"] >= 2
    assert np.isfinite(loc["nees_mean"])
    # the controllers saw estimates, not the truth: the estimate differs from the truth
    rec = result.record
    assert np.nanmax(np.abs(rec.estimate[: rec.samples, :, :2] - rec.q[: rec.samples, :, :2])) > 0


@pytest.fixture(scope="module")
def lossy_run():
    return run("lan.loss_probability=0.2")


def test_a_fifth_of_the_messages_lost_still_reconfigures_and_keeps_formation(lossy_run):
    _, m = lossy_run
    check_paper_results(m)
    assert 0.15 < m["lan"]["messages_lost"] / (4 * m["lan"]["messages_sent"]) < 0.25
    assert m["formation_error"]["mean"] is not None


def test_the_main_leader_surfaces_for_gps_at_the_emerge_interval(loc_run):
    result, m = loc_run
    rec = result.record
    main = [a for a in result.agents if a.index == 2][0]  # V2 leads after f2
    assert main.surface.emersions >= 1
    depth_v1 = rec.depth[:55, 0]
    assert depth_v1.min() == 0.0  # V1 (the first main leader) reached the surface
    k_up = int(np.argmin(depth_v1))
    assert np.isfinite(rec.meas_gps[k_up, 0]).all()  # GPS at the surface
    assert np.isnan(rec.meas_gps[5, 0]).all()  # and not at depth
    assert m["surface"]["emergences"] == m["localization"]["emergences"]


def test_surface_function_and_gps_logic():
    s = SurfaceFunction(
        cruise_depth=20.0, emerge_interval=10, surface_samples=2, at_surface_depth=0.5
    )
    assert s.depth_target(5, 20.0, main_leader=True) == 20.0
    assert s.depth_target(10, 20.0, main_leader=True) == 0.0  # EMERGE due
    assert s.depth_target(11, 0.2, main_leader=True) == 0.0  # at the surface, stays
    assert s.depth_target(12, 0.0, main_leader=True) == 0.0
    assert s.depth_target(13, 0.0, main_leader=True) == 20.0  # dives back
    assert s.emersions == 1
    assert s.depth_target(14, 20.0, main_leader=False) == 20.0  # followers never on their own
    from uuvsim.scenario import Sensors

    sensors = VehicleSensors(Sensors(), length_m=100.0, seed=[0])
    poses = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    assert sensors.read(0, poses, np.array([0.3, 20.0]), leader=2).gps is not None
    reading = sensors.read(0, poses, np.array([20.0, 20.0]), leader=2)
    assert reading.gps is None and (np.isnan(reading.range) or abs(reading.range - 1.0) < 0.05)


def test_a_new_main_leader_surfaces_an_interval_after_the_fleets_last_fix():
    # the fleet navigates on one estimate: a vehicle that takes the lead at k = 12 after the
    # fleet's fix at k = 8 is due at 18, not straight away (its own timer never ran)
    s = SurfaceFunction(
        cruise_depth=20.0, emerge_interval=10, surface_samples=1, at_surface_depth=0.5
    )
    assert s.depth_target(12, 20.0, main_leader=True, last_fix=8) == 20.0
    assert s.depth_target(17, 20.0, main_leader=True, last_fix=8) == 20.0
    assert s.depth_target(18, 20.0, main_leader=True, last_fix=8) == 0.0
    # without LOC's fix it counts from its own last emersion, as before
    assert SurfaceFunction(20.0, 10, 1, 0.5).depth_target(12, 20.0, main_leader=True) == 0.0


def test_loc_knows_the_main_leaders_last_fix(loc_run):
    result, _ = loc_run
    rec = result.record
    m = rec.samples
    fixed = np.isfinite(rec.meas_gps[:m]).all(axis=2)  # (sample, vehicle)
    main = rec.leader[:m] == 0  # the vehicle following V0
    emersions = np.flatnonzero((fixed & main).any(axis=1))
    others = np.flatnonzero((fixed & ~main).any(axis=1))
    # every agent's filter (the hot standbys too) has taken in the main leader's fixes up to
    # the last sample; fixes of other vehicles (an escaped one floating) are not emersions
    last = {a.loc.last_fix for a in result.agents}
    assert emersions.size and last == {emersions[emersions < m - 1].max()}
    assert others.size and others.max() > max(last)


def test_a_task_change_over_the_wan_takes_effect_on_every_agent_when_received():
    result, m = run(
        *NO_FAULTS,
        "mission.samples=40",
        "surface.emerge_interval=20",
        "tasks=[{at = 5, v0_speed = 0.25}]",
    )
    ((task_id, k_received),) = m["surface"]["tasks_delivered"]
    assert k_received >= 20  # the leader was under water until its first emersion
    for agent in result.agents:
        (upd,) = agent.applied_updates
        assert upd.effective_k > k_received
        assert agent.v0.controls(upd.effective_k, 1)[0, 0] == pytest.approx(0.25)
        assert agent.v0.controls(upd.effective_k - 1, 1)[0, 0] == pytest.approx(0.2)


def test_divergence_guard_fires_when_the_filter_ignores_its_ranges(tmp_path):
    shear = 'current={kind="profile", depth=[0, 60], u=[0.0, 0.06], v=[0.0, 0.03]}'
    depths = [f"vehicles.{i}.depth_m={10 * (i + 1)}" for i in range(5)]
    result, m = run(
        *NO_FAULTS,
        "mission.samples=80",
        "localization.filter=ekf",
        "localization.assumed_range_sigma_m=1000",
        shear,
        *depths,
    )
    assert m["localization"]["divergence_guard_fired"] >= 1
    assert m["localization"]["emergences"] >= 5  # the whole fleet came up
    # the restarts are in the log: the offline replay restarts the filters where LOC did
    _, restarts = assert_replays_exactly(result, tmp_path)
    assert restarts >= 1


def assert_replays_exactly(result, folder):
    """The log re-runs every LOC filter to the logged estimate (1e-6), over the whole run."""
    write_outputs(result, folder, plot=False)
    sc, est = result.scenario, result.record.estimate
    with xr.open_dataset(folder / "trajectory.nc") as ds:
        again = replay_exact(
            ds,
            settings_of(sc, sc.localization.filter == "aekf"),
            sc.localization.initial_sigma_m / sc.mission.length_unit,
            est[0],
            drift=sc.localization.current_from_fixes,
        )
        restarts = int((ds["loc_step"].values == 2).sum())
    m = result.record.samples
    assert np.all(np.isfinite(est[:m])) and np.all(np.isfinite(again[:m]))
    np.testing.assert_allclose(again[:m], est[:m], rtol=0, atol=1e-6)
    return ds, restarts


def test_the_log_replays_the_filter_exactly_through_losses_f1_and_the_hand_over(
    lossy_run, tmp_path
):
    # what each filter received is logged: the replay matches over the whole run, while
    # re-running it on everything measured (as if nothing was lost) departs after f1
    result, _ = lossy_run
    ds, _ = assert_replays_exactly(result, tmp_path)
    main = ds["loc_main"].values
    assert main[0] == 1 and main[-1] == 2  # V2's filter took over from V1's at f2
    received = ds["loc_received"].values[1:].sum()
    assert 0.7 < received / (ds["loc_step"].values[1:].sum() * 5) < 0.9  # a fifth lost
    sc, est = result.scenario, result.record.estimate
    with xr.open_dataset(tmp_path / "trajectory.nc") as logged:
        ideal = replay(logged, settings_of(sc, True), sc.localization.initial_sigma_m / 100, est[0])
    assert np.abs(ideal - est).max() > 1e-3


def test_the_log_holds_what_reruns_the_filter_offline(tmp_path):
    # a run without f1 (no vehicle silent): the filter sees exactly the logged measurements
    result, _ = run("faults.f1.enabled=false", "mission.samples=70")
    write_outputs(result, tmp_path, plot=False)
    with xr.open_dataset(tmp_path / "trajectory.nc") as ds:
        for name in (
            "meas_heading",
            "meas_range",
            "range_to",
            "meas_gps_x",
            "meas_gps_y",
            "v",
            "s",
            "w",
            "x_est",
            "y_est",
            "theta_est",
            "nees",
        ):
            assert name in ds.variables
        sc = result.scenario
        settings = settings_of(sc, True)
        est0 = result.record.estimate[0]
        again = replay(ds, settings, sc.localization.initial_sigma_m / 100.0, start=est0)
    logged = result.record.estimate[:70]
    np.testing.assert_allclose(again[:60], logged[:60], atol=1e-6)


def test_aekf_beats_the_fixed_ekf_when_range_noise_is_three_times_what_it_assumes(tmp_path):
    ratios = []
    for seed in range(4):
        sc = load_scenario(
            scenario_path("paper_sect5_loc"),
            [
                "localization.filter=truth",
                "sensors.range_sigma_m=0.9",
                "localization.assumed_range_sigma_m=0.3",
                f"seed={seed}",
            ],
        )
        result = Simulation(sc).run()
        write_outputs(result, tmp_path / str(seed), plot=False)
        with xr.open_dataset(tmp_path / str(seed) / "trajectory.nc") as ds:
            errs = [rmse_relative(ds, replay(ds, settings_of(sc, a))) for a in (True, False)]
        assert errs[0] < errs[1], seed
        ratios.append(errs[0] / errs[1])
    assert np.mean(ratios) < 0.95


def settings_of(sc, adaptive: bool):
    """The filter settings a run of ``sc`` used, with adaptation on or off."""
    return aekf_settings(
        sc.localization,
        sc.sensors,
        sc.mission.length_unit,
        adaptive,
        sample_time_s=sc.mission.sample_time,
    )
