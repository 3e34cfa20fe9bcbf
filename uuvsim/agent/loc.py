"""LOC: localisation (paper §3.2, §4.1).

Sample time: one formation sample. Every agent broadcasts its measurements (heading, depth,
range to its leader, GPS at the surface), its dead-reckoned movement through the water over the
last sample and its applied control. The main leader runs the A-EKF on them and broadcasts its
estimate of every pose, predicted for the sample at which it arrives; every agent takes its
navigation solution from the newest estimate it has, carried forward with the vehicles'
broadcast plans. FORMCTRL computes its displacements from that solution.

The filter runs one sample behind the estimate it broadcasts: the movement of k-1 -> k is only
measured at k, so the prior for k-1 is predicted with the movements the vehicles measured (what
they really did, the commands they were given being only what they tried to do), updated with
the measurements of k-1, and then carried to k with the applied controls of k-1 for the
broadcast. On the kinematic plant, without dead-reckoning noise, both movements are the same.

The divergence guard (§4.1) runs on the main leader: once the *estimated* formation is settled,
FORMCTRL keeps the estimated displacements at their desired values, so a measured leader-follower
range that stays far from its desired distance means the estimate has drifted from the truth;
the guard then orders the fleet to emerge for GPS fixes and restarts the filter.
"""

from __future__ import annotations

import copy
from collections import deque
from dataclasses import dataclass

import numpy as np

from uuvsim.estimation import AdaptiveEkf, AekfSettings, Measurements, MeasurementSigmas
from uuvsim.estimation.aekf import initial_variances
from uuvsim.estimation.drift import SurfaceDrift
from uuvsim.estimation.models import predict_poses
from uuvsim.network.messages import Estimate, Measurement

SETTLED_SAMPLES = 3  # samples the estimated formation must be settled before the guard arms
#: covariance of a guessed movement: half the largest move and turn per sample, squared
GUESS_COV = np.diag([0.25**2, 0.25**2, 0.5**2])


class Localization:
    """LOC of one agent.

    Parameters
    ----------
    index, n_vehicles : int
        This vehicle (1-based) and the fleet size.
    settings : AekfSettings
        The filter's settings (``settings.adaptive``: the A-EKF, or the plain EKF with fixed Q
        and R).
    initial : ndarray (n, 3)
        The fleet's poses from the GPS fixes before the dive (the Supervisor's briefing).
    initial_sigma : float
        Their standard deviation, formation units.
    guard_threshold : float
        Divergence guard threshold, formation units.
    guard_samples : int
        Samples the gap must last.
    drift : SurfaceDrift, optional
        Estimates the current's drift from GPS fixes and adds it to every predicted movement;
        None: the filter knows no current.
    """

    def __init__(
        self,
        index: int,
        n_vehicles: int,
        settings: AekfSettings,
        initial: np.ndarray,
        initial_sigma: float,
        guard_threshold: float = 0.5,
        guard_samples: int = 5,
        drift: SurfaceDrift | None = None,
    ):
        self.index = index
        self.n = n_vehicles
        self.settings = settings
        self.initial_sigma = initial_sigma
        self.filter: AdaptiveEkf | None = None
        self.drift = drift
        if drift is not None:
            drift.fixed_at(0, range(1, n_vehicles + 1))  # the briefing's fixes before the dive
        self.nav_drift = np.zeros(2)  # drift per sample that came with the newest estimate
        self.nav_base = (0, np.array(initial, float))  # (sample, poses) of the newest estimate
        self.guard_threshold = guard_threshold
        self.guard_gaps: deque[float] = deque(maxlen=guard_samples)
        self.settled_for = 0
        self.guard_fired = 0
        self.gps_fixes = 0
        self.last_fix = 0  # sample of the main leader's newest GPS fix (0: the briefing's)
        self.last_step = None
        self.inputs: FilterInputs | None = None  # what the last filter step took from the LAN
        self._main_before = 0  # the main leader as this agent knew it at the last filter step
        self.filter_k = 0  # the sample the filter's state is for
        self.prior: tuple[np.ndarray, np.ndarray] | None = None  # (x, P) broadcast for k
        # the movements the last broadcast prior was predicted with, and which were guesses
        self._carried: np.ndarray | None = None
        self._guessed: set[int] = set()

    # -- every agent --------------------------------------------------------------------------
    def take_estimate(self, estimate: Estimate | None) -> None:
        """Use a main leader's newer estimate as the navigation solution."""
        if estimate is not None and estimate.for_k >= self.nav_base[0]:
            self.nav_base = (estimate.for_k, np.array(estimate.poses, float))
            if estimate.drift is not None:
                self.nav_drift = np.array(estimate.drift, float)

    def navigation(self, k: int, knowledge) -> np.ndarray:
        """Poses of the fleet at ``k``: the newest estimate carried forward with the plans."""
        k0, poses = self.nav_base
        q = poses.copy()
        for t in range(k0, k):
            u = np.array([knowledge.predicted_controls(j, t)[0] for j in range(1, self.n + 1)])
            q = predict_poses(q.ravel(), u.ravel()).reshape(self.n, 3)
            q[:, :2] += self.nav_drift
        return q

    @staticmethod
    def measurement(k: int, index: int, readings, applied) -> Measurement:
        """The Measurement message of this sample."""
        return Measurement(
            index,
            k,
            readings.leader,
            readings.range,
            readings.heading,
            readings.depth_m,
            tuple(float(x) for x in applied),
            readings.gps,
            readings.movement,
            readings.ranges,
        )

    # -- the main leader ----------------------------------------------------------------------
    def filter_step(
        self, k: int, knowledge, pairs_desired: dict, main_leader: bool, main_index: int = 0
    ):
        """Run the filter on the measurements of sample k-1.

        Every agent runs it (a hot standby, so that a new main leader takes over with a filter
        that has converged); only the main leader's estimate is broadcast and used, so the fleet
        navigates on one solution as in the paper. ``main_index`` is the main leader as this
        agent knows it at ``k``: a GPS fix of the main leader of its sample is an emersion of
        the fleet's main leader (:attr:`last_fix`). Returns the Estimate to broadcast, or None.
        """
        # the fixes are of k-1: an emersion if they are of the main leader of k-1
        main_then, self._main_before = self._main_before, main_index
        estimate = self._run_filter(k, knowledge, pairs_desired if main_leader else {}, main_then)
        if not main_leader:
            return None
        self.nav_base = (k, estimate.poses.copy())
        if estimate.drift is not None:  # a standby filter's drift must not replace the leader's
            self.nav_drift = np.array(estimate.drift)
        return estimate

    def _run_filter(self, k: int, knowledge, pairs_desired: dict, main_then: int) -> Estimate:
        """Run the filter on the measurements of sample k-1 and return the new estimate.

        Parameters
        ----------
        k : int
            The current sample.
        knowledge : FleetKnowledge
            What LANCOM delivered (measurements of k-1 and the plans).
        pairs_desired : dict
            (leader, follower) -> desired horizontal distance, for the divergence guard.
        main_then : int
            The main leader at k-1, whose GPS fix of k-1 is an emersion.
        """
        if self.filter is None:
            start = self.navigation(k - 1, knowledge) if k > 0 else self.nav_base[1]
            p0 = initial_variances(self.n, self.initial_sigma)
            self.filter = AdaptiveEkf(start.ravel(), p0, self.settings)
            self.filter_k = max(k - 1, 0)
        meas = [m for m in knowledge.measurements if m.k == k - 1]
        if any(m.gps is not None and m.sender == main_then for m in meas):
            self.last_fix = k - 1
        inputs = self._inputs(k, meas, knowledge)
        prior, step = filter_step(self.filter, self.drift, meas, inputs, GUESS_COV)
        if k > 0:
            self.last_step = step
            self.filter_k = k - 1
            self.gps_fixes += sum(1 for m in meas if m.gps is not None)
            self._carried, self._guessed = inputs.u_prior, set(inputs.guessed)
        self.inputs = inputs
        self.prior = (prior.x, prior.P)
        self._guard(meas, pairs_desired)
        q = prior.x.reshape(self.n, 3).copy()
        # Broadcast the prior for k as it is: each receiver carries it forward with the controls
        # the vehicles then broadcast (their applied ones), which beats predicting them here.
        drift = None if self.drift is None else tuple(float(c) for c in self.drift.per_sample)
        return Estimate(self.index, k, k, q, drift)

    def _inputs(self, k: int, meas: list[Measurement], knowledge) -> FilterInputs:
        """What the filter step of sample k takes from the LAN, as explicit values."""
        if k == 0:
            return FilterInputs(k, ())
        u_measured, measured_guessed = None, frozenset()
        if self.filter_k < k - 1:  # the prior for k-1, from the movements the vehicles measured
            # a vehicle whose dead reckoning did not arrive moves as the last broadcast prior had
            # it move (its applied control of k-2, else its plan), with the same uncertainty
            moved = {m.sender: m.moved for m in meas if m.moved is not None}
            carried = self._carried
            if carried is None:  # a filter started without a broadcast before: the plans
                carried = np.array(
                    [knowledge.predicted_controls(j, k - 2)[0] for j in range(1, self.n + 1)]
                )
            u_measured = np.array(
                [moved.get(j, carried[j - 1]) for j in range(1, self.n + 1)], float
            )
            measured_guessed = frozenset(self._guessed - set(moved))
        applied = {m.sender: m.applied for m in meas}
        u_prior = np.array(
            [
                applied.get(j, knowledge.predicted_controls(j, k - 1)[0])
                for j in range(1, self.n + 1)
            ],
            float,
        )
        # neither its measurement nor its plan of k-1 arrived: its movement is a guess
        guessed = frozenset(
            j
            for j in range(1, self.n + 1)
            if j not in applied and not knowledge.prediction_is_fresh(j, k, 1)
        )
        received = tuple(sorted(m.sender for m in meas))
        return FilterInputs(k, received, u_measured, measured_guessed, u_prior, guessed)

    def hand_over(self) -> None:
        """Stop the guard: the agent is no longer the main leader."""
        self.guard_gaps.clear()
        self.settled_for = 0

    def _guard(self, meas: list[Measurement], pairs_desired: dict) -> None:
        """Divergence guard: measured ranges far from desired while the estimate says settled."""
        q = self.filter.x.reshape(self.n, 3)
        est_gap = [
            abs(np.hypot(*(q[lead - 1, :2] - q[fol - 1, :2])) - dist)
            for (lead, fol), dist in pairs_desired.items()
        ]
        settled = bool(est_gap) and max(est_gap) < self.guard_threshold / 4
        self.settled_for = self.settled_for + 1 if settled else 0
        gaps = [
            abs(m.range - pairs_desired[(m.leader, m.sender)])
            for m in meas
            if (m.leader, m.sender) in pairs_desired and np.isfinite(m.range)
        ]
        if self.settled_for >= SETTLED_SAMPLES and gaps:
            self.guard_gaps.append(max(gaps))
        else:
            self.guard_gaps.clear()

    def divergence(self) -> bool:
        """Whether the guard says the filter has diverged (and resets it if so)."""
        full = len(self.guard_gaps) == self.guard_gaps.maxlen
        if full and np.mean(self.guard_gaps) > self.guard_threshold:
            self.guard_fired += 1
            self.guard_gaps.clear()
            # restart from the current estimate with a broad covariance; GPS fixes re-anchor it
            p0 = restart_variances(self.n, self.initial_sigma)
            self.filter = AdaptiveEkf(self.filter.x, p0, self.settings)
            if self.inputs is not None:
                self.inputs.restarted = True
            return True
        return False


def restart_variances(n: int, initial_sigma: float) -> np.ndarray:
    """The broad covariance the divergence guard restarts a filter with."""
    return initial_variances(n, initial_sigma * 3, np.radians(10.0))


@dataclass
class FilterInputs:
    """What one LOC filter step took from the LAN: with the filter's state, all it depends on.

    The run's log keeps these per agent and sample, so that the filter can be re-run offline
    exactly as it ran (:func:`uuvsim.estimation.replay.replay_exact`) whatever the LAN lost.
    Vehicles are 1-based; movements are (forward, lateral, turn) per sample, formation units.
    """

    k: int
    received: tuple[int, ...]  #: senders whose measurements of k-1 the step used
    #: movements k-2 -> k-1 the prior of k-1 was predicted with (None: no such prediction)
    u_measured: np.ndarray | None = None
    measured_guessed: frozenset[int] = frozenset()  #: of those, the guessed ones
    u_prior: np.ndarray | None = None  #: movements k-1 -> k of the broadcast prior
    guessed: frozenset[int] = frozenset()  #: of those, the guessed ones
    restarted: bool = False  #: the divergence guard restarted the filter after the step


def filter_step(
    ekf: AdaptiveEkf,
    drift: SurfaceDrift | None,
    meas: list[Measurement],
    inputs: FilterInputs,
    guess_cov: np.ndarray,
):
    """One LOC filter step on explicit inputs; ``ekf`` (and ``drift``) advance in place.

    The prior of k-1 is predicted with the measured movements (if the filter is not there
    yet), updated with the measurements of k-1, and carried to k with ``inputs.u_prior``.
    Returns the prior for k (a copy; ``ekf`` itself at k = 0) and the update's step record.
    LOC and the offline replay both call this, so they cannot drift apart.
    """
    if inputs.k == 0:
        return ekf, None  # at k = 0 the filter's state is the prior for k
    if inputs.u_measured is not None:
        ekf.predict(inputs.u_measured.ravel())
        _drift_along(ekf, drift)
        for j in inputs.measured_guessed:
            ekf.add_process_noise(j - 1, guess_cov)
    if drift is not None:
        n = len(inputs.u_prior)
        x_prior = ekf.x.reshape(n, 3)
        fixes = {m.sender: (x_prior[m.sender - 1, :2], m.gps) for m in meas if m.gps}
        drift.observe(inputs.k - 1, fixes)
    step = ekf.update(measurements_of(meas))  # posterior for k-1
    prior = copy.deepcopy(ekf)
    prior.predict(inputs.u_prior.ravel())  # prior for sample k, to broadcast
    _drift_along(prior, drift)
    for j in inputs.guessed:
        prior.add_process_noise(j - 1, guess_cov)
    return prior, step


def _drift_along(ekf: AdaptiveEkf, drift: SurfaceDrift | None) -> None:
    """Add the estimated current's drift of one sample to a prediction."""
    if drift is not None:
        ekf.translate(drift.per_sample)


def measurements_of(meas: list[Measurement]) -> Measurements:
    """The filter's measurement set from the Measurement messages of one sample."""
    pairs, ranges, head_ids, heads, gps_ids, gps = [], [], [], [], [], []
    for m in sorted(meas, key=lambda m: m.sender):
        if m.ranges is not None:  # to every vehicle heard (the leader among them)
            for j, r in m.ranges:
                pairs.append((j - 1, m.sender - 1))
                ranges.append(r)
        elif m.leader and np.isfinite(m.range):
            pairs.append((m.leader - 1, m.sender - 1))
            ranges.append(m.range)
        if np.isfinite(m.heading):
            head_ids.append(m.sender - 1)
            heads.append(m.heading)
        if m.gps is not None:
            gps_ids.append(m.sender - 1)
            gps.append(m.gps)
    return Measurements(
        range_pairs=pairs,
        ranges=ranges,
        heading_ids=head_ids,
        headings=heads,
        gps_ids=gps_ids,
        gps=np.array(gps).reshape(-1, 2),
    )


def aekf_settings(
    localization, sensors, length_m: float, adaptive: bool, *, sample_time_s: float
) -> AekfSettings:
    """The filter's settings from the scenario's ``[localization]`` and ``[sensors]``.

    ``length_m`` and ``sample_time_s`` are the formation unit and Ts, which turn the scenario's
    metres and metres per second into the filter's formation units per sample.
    """
    rng_sigma = localization.assumed_range_sigma_m or sensors.range_sigma_m
    head_sigma = localization.assumed_heading_sigma_deg or sensors.heading_sigma_deg
    gps_sigma = localization.assumed_gps_sigma_m or sensors.gps_sigma_m
    q = localization.process_sigma**2
    return AekfSettings(
        q_nominal=(q, q, np.radians(1.0) ** 2),
        sigma_eta0=1.0,
        sigma_v0=MeasurementSigmas(
            range=max(rng_sigma, 1e-6) / length_m,
            heading=np.radians(max(head_sigma, 1e-3)),
            gps=max(gps_sigma, 1e-6) / length_m,
        ),
        l_eta=localization.l_eta,
        l_v=localization.l_v,
        eta_floor=localization.variance_floor,
        v_floor=localization.variance_floor,
        adaptive=adaptive,
        common_drift=(localization.current_sigma_m_s * sample_time_s / length_m) ** 2,
    )
