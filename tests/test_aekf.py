"""Tests of the LOC adaptive EKF (uuvsim.estimation).

The fleet is the paper's five vehicles at their eq. (23) poses, each steered by its own smooth
surge and yaw profile, so that the leader-follower bearings are observable through relative
motion. Truth adds movement noise (and, where the model is meant to be wrong, an unknown current)
to eq. (2); sensors add Gaussian noise to ranges, headings and GPS fixes.
"""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import ExtendedKalmanFilter
from scipy.stats import chi2

from uuvsim.errors import UserError
from uuvsim.estimation import (
    AdaptiveEkf,
    AekfSettings,
    Measurements,
    MeasurementSigmas,
    displacements,
    measurement_model,
    motion_jacobians,
    nees,
    predict_poses,
    range_pairs_from_geometry,
    relative_nees,
    state_error,
    wrap_angle,
)

N_VEHICLES = 5
START_POSES = np.array(  # eq. (23): x, y, heading of V1..V5
    [
        [23, 2, np.pi / 2],
        [19, -0.5, 3 * np.pi / 4],
        [24, -1, np.pi / 4],
        [22, 0, 4 * np.pi / 3],
        [21, -2, np.pi / 3],
    ]
).ravel()
GEOMETRY = [0, 1, 1, 2, 3]  # the paper's G_f: V2, V3 follow V1; V4 follows V2; V5 follows V3
PAIRS = range_pairs_from_geometry(GEOMETRY)
SENSOR_STD = MeasurementSigmas(range=0.05, heading=0.02, gps=0.1)
INITIAL_VAR = np.array([0.04, 0.04, 0.004])  # per vehicle: x, y, heading


def commanded_movements(k: int) -> np.ndarray:
    """Each vehicle's (v, s, w) at sample k: distinct periods, so relative velocities vary."""
    idx = np.arange(N_VEHICLES)
    surge = 0.3 + 0.1 * np.sin(2 * np.pi * k / (20 + 3 * idx) + idx)
    yaw = 0.2 * np.sin(2 * np.pi * k / (25 + 4 * idx) + 0.7 * idx)
    return np.column_stack([surge, np.zeros(N_VEHICLES), yaw]).ravel()


def simulate(
    settings: AekfSettings,
    seed: int,
    steps: int,
    movement_std: tuple[float, float, float],
    range_std: float = SENSOR_STD.range,
    drift: np.ndarray | None = None,
    gps_every: int = 0,
    gps_ids: tuple[int, ...] = tuple(range(N_VEHICLES)),
    pairs_at=lambda k: PAIRS,
    dropout: float = 0.0,
):
    """Run truth and filter side by side; return the true states and the filter's steps."""
    rng = np.random.default_rng(seed)
    truth = START_POSES.copy()
    ekf = AdaptiveEkf(
        truth + rng.normal(0.0, np.sqrt(np.tile(INITIAL_VAR, N_VEHICLES))), INITIAL_VAR, settings
    )
    truths, steps_out = [], []
    for k in range(steps):
        u = commanded_movements(k)
        truth = predict_poses(truth, u + rng.normal(0.0, np.tile(movement_std, N_VEHICLES)))
        if drift is not None:
            truth = truth + drift
        pairs = np.asarray(pairs_at(k))
        ranges = np.hypot(
            *(truth.reshape(-1, 3)[pairs[:, 0], :2] - truth.reshape(-1, 3)[pairs[:, 1], :2]).T
        )
        ranges = ranges + rng.normal(0.0, range_std, len(pairs))
        headings = wrap_angle(truth[2::3] + rng.normal(0.0, SENSOR_STD.heading, N_VEHICLES))
        if dropout:
            ranges[rng.random(len(ranges)) < dropout] = np.nan
            headings[rng.random(len(headings)) < dropout] = np.nan
        fix = {}
        if gps_every and (k + 1) % gps_every == 0:
            ids = np.array(gps_ids)
            xy = truth.reshape(-1, 3)[ids, :2]
            fix = {"gps_ids": ids, "gps": xy + rng.normal(0.0, SENSOR_STD.gps, xy.shape)}
        meas = Measurements(
            range_pairs=pairs,
            ranges=ranges,
            heading_ids=np.arange(N_VEHICLES),
            headings=headings,
            **fix,
        )
        steps_out.append(ekf.step(u, meas))
        truths.append(truth.copy())
    return truths, steps_out


def settings_for(movement_std, adaptive: bool, **kw) -> AekfSettings:
    return AekfSettings(
        q_nominal=tuple(np.square(movement_std)), sigma_v0=SENSOR_STD, adaptive=adaptive, **kw
    )


def relative_rmse(truths, steps, burn_in: int = 10) -> float:
    """RMSE of the leader position seen from each follower, d^{ji} (x, y), over pairs and steps."""
    sq = [
        np.mean((displacements(s.x, PAIRS)[:, :2] - displacements(q, PAIRS)[:, :2]) ** 2)
        for q, s in zip(truths[burn_in:], steps[burn_in:], strict=True)
    ]
    return float(np.sqrt(np.mean(sq)))


# -- models -------------------------------------------------------------------------------------


def numeric_jacobian(fun, x, eps=1e-6):
    cols = []
    for j in range(x.size):
        dx = np.zeros_like(x)
        dx[j] = eps
        cols.append((fun(x + dx) - fun(x - dx)) / (2 * eps))
    return np.column_stack(cols)


def test_motion_jacobians_match_finite_differences():
    rng = np.random.default_rng(0)
    q, u = START_POSES + rng.normal(0, 0.1, 15), commanded_movements(3) + rng.normal(0, 0.1, 15)
    state_jac, control_jac = motion_jacobians(q, u)
    np.testing.assert_allclose(
        state_jac, numeric_jacobian(lambda x: predict_poses(x, u), q), atol=1e-8
    )
    np.testing.assert_allclose(
        control_jac, numeric_jacobian(lambda v: predict_poses(q, v), u), atol=1e-8
    )


def test_measurement_jacobian_matches_finite_differences():
    meas = Measurements(
        range_pairs=[(0, 1), (3, 1), (2, 4)],
        ranges=[1, 1, 1],
        heading_ids=[4, 0],
        headings=[0, 0],
        gps_ids=[2],
        gps=[[0, 0]],
    )
    z_pred, jac, angle_rows = measurement_model(START_POSES, meas)
    np.testing.assert_allclose(
        jac, numeric_jacobian(lambda x: measurement_model(x, meas)[0], START_POSES), atol=1e-8
    )
    assert z_pred[0] == pytest.approx(np.hypot(4.0, 2.5))
    assert angle_rows.tolist() == [False] * 3 + [True] * 2 + [False] * 2


def test_geometry_vector_and_bad_input():
    assert range_pairs_from_geometry([0, 1, 1, 2, 3]) == [(0, 1), (0, 2), (1, 3), (2, 4)]
    with pytest.raises(UserError, match="G_f"):
        range_pairs_from_geometry([0, 2, 7])
    with pytest.raises(UserError, match="q_nominal"):
        AekfSettings(q_nominal=(1.0, 2.0))
    with pytest.raises(UserError, match="index"):
        AdaptiveEkf(START_POSES, INITIAL_VAR).update(Measurements(heading_ids=[5], headings=[0]))


def test_heading_innovation_is_wrapped():
    ekf = AdaptiveEkf([0.0, 0.0, np.pi - 0.01], [0.1, 0.1, 0.01], AekfSettings(adaptive=False))
    step = ekf.update(Measurements(heading_ids=[0], headings=[-np.pi + 0.01]))
    assert step.innovations[0] == pytest.approx(0.02)


# -- (1) consistency where the model is right ---------------------------------------------------

MODEL_STD = (0.02, 0.02, 0.01)  # movement noise per sample, used by truth and filter alike
RUNS, STEPS, BURN_IN = 20, 70, 10


def mean_nees(adaptive: bool, gps_every: int, relative: bool) -> float:
    values = []
    for run in range(RUNS):
        truths, steps = simulate(
            settings_for(MODEL_STD, adaptive), 100 + run, STEPS, MODEL_STD, gps_every=gps_every
        )
        for q, s in zip(truths[BURN_IN:], steps[BURN_IN:], strict=True):
            values.append(
                relative_nees(s.x, q, s.P, PAIRS) if relative else nees(state_error(s.x, q), s.P)
            )
    return float(np.mean(values))


def nees_bounds(dim: int) -> tuple[float, float]:
    # Two-sided 99 % bounds with the degrees of freedom of the independent runs only; averaging
    # over (correlated) steps as well can only narrow the spread, so these bounds are safe.
    lo, hi = chi2.ppf([0.005, 0.995], RUNS * dim) / RUNS
    return float(lo), float(hi)


def test_fixed_ekf_nees_near_state_dimension_with_gps_fixes():
    lo, hi = nees_bounds(3 * N_VEHICLES)
    assert lo < mean_nees(adaptive=False, gps_every=5, relative=False) < hi


def test_fixed_ekf_relative_nees_consistent_without_gps():
    lo, hi = nees_bounds(3 * len(PAIRS))
    assert lo < mean_nees(adaptive=False, gps_every=0, relative=True) < hi


def test_adaptive_ekf_nees_stays_within_a_factor_two():
    # Eqs. (14)-(15) clip each innovation-based estimate at zero before averaging, which biases
    # the adapted variances; the A-EKF is therefore only roughly consistent, not chi-square exact.
    dim = 3 * len(PAIRS)
    assert 0.5 * dim < mean_nees(adaptive=True, gps_every=0, relative=True) < 2.0 * dim


# -- (2) wrong noise model: the adaptive filter wins --------------------------------------------

NOMINAL_STD = (0.005, 0.005, 0.0025)  # what the filter believes about its dead reckoning


def wrong_model_drift() -> np.ndarray:
    """Constant unmodelled drift per sample: a common current plus a shear across depths."""
    drift = np.zeros(3 * N_VEHICLES)
    drift[0::3] = 0.01 + 0.02 * np.array([1.0, 0.5, 0.0, -0.5, -1.0])
    drift[1::3] = 0.02 * np.array([0.3, -0.2, 0.5, 0.1, -0.4])
    return drift


def wrong_model_rmse(adaptive: bool, runs: int = 10) -> float:
    rmse = []
    for run in range(runs):
        truths, steps = simulate(
            settings_for(NOMINAL_STD, adaptive),
            200 + run,
            100,
            NOMINAL_STD,
            range_std=3 * SENSOR_STD.range,
            drift=wrong_model_drift(),
            gps_every=20,
            gps_ids=(0,),
        )
        rmse.append(relative_rmse(truths, steps) ** 2)
    return float(np.sqrt(np.mean(rmse)))


def test_adaptive_beats_fixed_ekf_when_noise_model_is_wrong():
    fixed, adaptive = wrong_model_rmse(False), wrong_model_rmse(True)
    assert adaptive < 0.8 * fixed


# -- (3) the fixed path is filterpy's EKF -------------------------------------------------------


class FleetEkf(ExtendedKalmanFilter):
    """filterpy's EKF with the fleet's nonlinear prediction (its default predict is linear)."""

    def predict_x(self, u=0):
        self.x = predict_poses(self.x, u)


def test_fixed_path_equals_filterpy_ekf():
    settings = settings_for(MODEL_STD, adaptive=False, sigma_eta0=1.3)
    ours = AdaptiveEkf(START_POSES, INITIAL_VAR, settings)
    ref = FleetEkf(dim_x=15, dim_z=1)
    ref.x, ref.P = START_POSES.copy(), np.diag(np.tile(INITIAL_VAR, N_VEHICLES))
    movement_cov = np.kron(np.eye(N_VEHICLES), np.diag(np.square(MODEL_STD)))
    rng = np.random.default_rng(5)
    for k in range(40):
        u = commanded_movements(k)
        state_jac, control_jac = motion_jacobians(ref.x, u)
        ref.F, ref.Q = state_jac, 1.3**2 * control_jac @ movement_cov @ control_jac.T
        ref.predict(u)
        ours.predict(u)
        # Dropouts and GPS fixes on some steps, so the measurement set changes size.
        heading_ids = np.flatnonzero(rng.random(N_VEHICLES) > 0.3)
        meas = Measurements(
            range_pairs=PAIRS,
            ranges=rng.uniform(1, 3, len(PAIRS)),
            heading_ids=heading_ids,
            headings=wrap_angle(ref.x[3 * heading_ids + 2] + rng.normal(0, 0.05, heading_ids.size)),
            gps_ids=[1] if k % 7 == 0 else [],
            gps=ref.x[3:5][None] if k % 7 == 0 else [],
        )
        step = ours.update(meas)
        kinds = measurement_model(ref.x, meas)[2]
        variances = np.array([settings.sigma_v0.variance(key[0]) for key in meas.keys()])

        def residual(z, z_pred, angle_rows=kinds):
            r = z - z_pred
            r[angle_rows] = wrap_angle(r[angle_rows])
            return r

        ref.update(
            meas.vector(),
            lambda x, m=meas: measurement_model(x, m)[1],
            lambda x, m=meas: measurement_model(x, m)[0],
            R=np.diag(variances),
            residual=residual,
        )
        np.testing.assert_allclose(step.x, ref.x, rtol=0, atol=1e-10)
        np.testing.assert_allclose(step.P, ref.P, rtol=0, atol=1e-12)
        np.testing.assert_allclose(step.innovations, ref.y, rtol=0, atol=1e-10)


# -- (4) dropouts and a changing pair list ------------------------------------------------------


def test_nan_dropouts_equal_omitted_measurements():
    for adaptive in (False, True):
        a = AdaptiveEkf(START_POSES, INITIAL_VAR, settings_for(MODEL_STD, adaptive))
        b = AdaptiveEkf(START_POSES, INITIAL_VAR, settings_for(MODEL_STD, adaptive))
        u = commanded_movements(0)
        with_nan = Measurements(
            range_pairs=PAIRS,
            ranges=[2.0, np.nan, 1.5, np.nan],
            heading_ids=[0, 1],
            headings=[1.5, np.nan],
        )
        omitted = Measurements(
            range_pairs=[PAIRS[0], PAIRS[2]], ranges=[2.0, 1.5], heading_ids=[0], headings=[1.5]
        )
        sa, sb = a.step(u, with_nan), b.step(u, omitted)
        np.testing.assert_array_equal(sa.x, sb.x)
        np.testing.assert_array_equal(sa.P, sb.P)
        assert sa.measurement_keys == [("range", 0, 1), ("range", 1, 3), ("heading", 0)]


def test_no_measurements_keeps_the_prediction():
    ekf = AdaptiveEkf(START_POSES, INITIAL_VAR, settings_for(MODEL_STD, True))
    x_prior, P_prior = ekf.predict(commanded_movements(0))
    step = ekf.update(Measurements())
    np.testing.assert_array_equal(step.x, x_prior)
    np.testing.assert_array_equal(step.P, P_prior)
    assert step.innovations.size == 0


def test_reconfigured_pairs_and_dropouts_keep_filter_consistent():
    # At k = 40 V1 drops out of the formation graph (as after a fault) and V4 leads V2, V3.
    after = range_pairs_from_geometry([0, 4, 4, 0, 3])

    def pairs_at(k):
        return PAIRS if k < 40 else after

    for adaptive in (False, True):
        truths, steps = simulate(
            settings_for(MODEL_STD, adaptive), 7, 90, MODEL_STD, pairs_at=pairs_at, dropout=0.2
        )
        rel = [
            relative_nees(s.x, q, s.P, after) for q, s in zip(truths[50:], steps[50:], strict=True)
        ]
        assert np.mean(rel) < 3 * 3 * len(after)
        assert ("range", 2, 4) in steps[-1].measurement_keys
        assert ("range", 0, 1) not in steps[-1].measurement_keys
        assert all(np.all(np.linalg.eigvalsh(s.P) > 0) for s in steps)


def test_range_pair_order_shares_one_noise_estimate():
    ekf = AdaptiveEkf(START_POSES, INITIAL_VAR, settings_for(MODEL_STD, True))
    ekf.step(commanded_movements(0), Measurements(range_pairs=[(0, 1)], ranges=[9.0]))
    ekf.step(commanded_movements(1), Measurements(range_pairs=[(1, 0)], ranges=[9.0]))
    assert ekf.measurement_variance(("range", 0, 1)) > SENSOR_STD.range**2
    assert ekf.measurement_variance(("range", 0, 2)) == SENSOR_STD.range**2


# -- (5) determinism ----------------------------------------------------------------------------


def test_same_seed_same_result():
    first = simulate(settings_for(MODEL_STD, True), 11, 30, MODEL_STD, gps_every=10, dropout=0.1)
    again = simulate(settings_for(MODEL_STD, True), 11, 30, MODEL_STD, gps_every=10, dropout=0.1)
    other = simulate(settings_for(MODEL_STD, True), 12, 30, MODEL_STD, gps_every=10, dropout=0.1)
    for a, b in zip(first[1], again[1], strict=True):
        np.testing.assert_array_equal(a.x, b.x)
        np.testing.assert_array_equal(a.P, b.P)
        assert a.sigma_eta2 == b.sigma_eta2
    assert not np.array_equal(first[1][-1].x, other[1][-1].x)


def test_common_drift_lets_one_gps_fix_move_the_whole_fleet():
    moved = []
    for drift in (0.0, 0.01):
        settings = AekfSettings(q_nominal=(1e-4, 1e-4, 1e-4), adaptive=False, common_drift=drift)
        ekf = AdaptiveEkf(np.zeros(6), np.full(6, 1e-4), settings)
        ekf.predict(np.zeros(6))
        ekf.update(Measurements(gps_ids=[0], gps=np.array([[0.5, 0.0]])))
        moved.append(ekf.x[3])  # the other vehicle's x, which no measurement saw
    assert abs(moved[0]) < 1e-9  # independent movement noise: the fix moves its own vehicle only
    assert moved[1] > 0.2  # a drift common to both: the fix moves both


def test_translate_moves_positions_and_keeps_the_covariance():
    ekf = AdaptiveEkf(np.arange(6.0), np.full(6, 1e-2))
    P = ekf.P
    ekf.translate([0.5, -0.25])
    np.testing.assert_allclose(ekf.x, [0.5, 0.75, 2.0, 3.5, 3.75, 5.0])
    np.testing.assert_array_equal(ekf.P, P)
