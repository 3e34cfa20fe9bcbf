"""LOC: localisation (paper §3.2, §4.1).

Sample time: one formation sample. Every agent broadcasts its measurements (heading, depth,
range to its leader, GPS at the surface) and its applied control. The main leader runs the A-EKF
on them and broadcasts its estimate of every pose, predicted for the sample at which it arrives;
every agent takes its navigation solution from the newest estimate it has, carried forward with
the vehicles' broadcast plans. FORMCTRL computes its displacements from that solution.

The divergence guard (§4.1) runs on the main leader: once the *estimated* formation is settled,
FORMCTRL keeps the estimated displacements at their desired values, so a measured leader-follower
range that stays far from its desired distance means the estimate has drifted from the truth;
the guard then orders the fleet to emerge for GPS fixes and restarts the filter.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from uuvsim.estimation import AdaptiveEkf, AekfSettings, Measurements, MeasurementSigmas
from uuvsim.estimation.models import predict_poses
from uuvsim.messages import Estimate, Measurement

SETTLED_SAMPLES = 3  # samples the estimated formation must be settled before the guard arms


class Localization:
    """LOC of one agent.

    Parameters
    ----------
    index, n_vehicles : int
        This vehicle (1-based) and the fleet size.
    adaptive : bool
        A-EKF (True) or the plain EKF with fixed Q and R (False).
    settings : AekfSettings
        The filter's settings.
    initial : ndarray (n, 3)
        The fleet's poses from the GPS fixes before the dive (the Supervisor's briefing).
    initial_sigma : float
        Their standard deviation, formation units.
    delay : int
        Samples from a broadcast to its use.
    guard_threshold : float
        Divergence guard threshold, formation units.
    guard_samples : int
        Samples the gap must last.
    """

    def __init__(
        self,
        index: int,
        n_vehicles: int,
        adaptive: bool,
        settings: AekfSettings,
        initial: np.ndarray,
        initial_sigma: float,
        delay: int = 1,
        guard_threshold: float = 0.5,
        guard_samples: int = 5,
    ):
        self.index = index
        self.n = n_vehicles
        self.settings = settings
        self.adaptive = adaptive
        self.delay = delay
        self.initial_sigma = initial_sigma
        self.filter: AdaptiveEkf | None = None
        self.nav_base = (0, np.array(initial, float))  # (sample, poses) of the newest estimate
        self.guard_threshold = guard_threshold
        self.guard_gaps: deque[float] = deque(maxlen=guard_samples)
        self.settled_for = 0
        self.guard_fired = 0
        self.gps_fixes = 0
        self.last_step = None
        # covariance of a guessed movement: half the largest move and turn per sample, squared
        self.guess_cov = np.diag([0.25**2, 0.25**2, 0.5**2])

    # -- every agent --------------------------------------------------------------------------
    def take_estimate(self, estimate: Estimate | None) -> None:
        """Use a main leader's newer estimate as the navigation solution."""
        if estimate is not None and estimate.for_k >= self.nav_base[0]:
            self.nav_base = (estimate.for_k, np.array(estimate.poses, float))

    def navigation(self, k: int, knowledge) -> np.ndarray:
        """Poses of the fleet at ``k``: the newest estimate carried forward with the plans."""
        k0, poses = self.nav_base
        q = poses.copy()
        for t in range(k0, k):
            u = np.array([knowledge.predicted_controls(j, t)[0] for j in range(1, self.n + 1)])
            q = predict_poses(q.ravel(), u.ravel()).reshape(self.n, 3)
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
        )

    # -- the main leader ----------------------------------------------------------------------
    def filter_step(self, k: int, knowledge, pairs_desired: dict, main_leader: bool):
        """Run the filter on the measurements of sample k-1.

        Every agent runs it (a hot standby, so that a new main leader takes over with a filter
        that has converged); only the main leader's estimate is broadcast and used, so the fleet
        navigates on one solution as in the paper. Returns the Estimate to broadcast, or None.
        """
        estimate = self._run_filter(k, knowledge, pairs_desired if main_leader else {})
        if not main_leader:
            return None
        self.nav_base = (k, estimate.poses.copy())
        return estimate

    def _run_filter(self, k: int, knowledge, pairs_desired: dict) -> Estimate:
        """Run the filter on the measurements of sample k-1 and return the new estimate.

        Parameters
        ----------
        k : int
            The current sample.
        knowledge : FleetKnowledge
            What LANCOM delivered (measurements of k-1 and the plans).
        pairs_desired : dict
            (leader, follower) -> desired horizontal distance, for the divergence guard.
        """
        if self.filter is None:
            start = self.navigation(k - 1, knowledge) if k > 0 else self.nav_base[1]
            sigma = self.initial_sigma
            p0 = np.tile([sigma**2, sigma**2, np.radians(5.0) ** 2], self.n)
            self.filter = AdaptiveEkf(start.ravel(), p0, self.settings)
        meas = [m for m in knowledge.measurements if m.k == k - 1]
        if k > 0:
            self.last_step = self.filter.update(self._measurements(meas))
            self.gps_fixes += sum(1 for m in meas if m.gps is not None)
            applied = {m.sender: m.applied for m in meas}
            u = np.array(
                [
                    applied.get(j, knowledge.predicted_controls(j, k - 1)[0])
                    for j in range(1, self.n + 1)
                ]
            )
            self.filter.predict(u.ravel())  # prior for sample k
            for j in range(1, self.n + 1):
                # neither its measurement nor its plan of k-1 arrived: its movement is a guess
                if j not in applied and not knowledge.prediction_is_fresh(j, k, 1):
                    self.filter.add_process_noise(j - 1, self.guess_cov)
        self._guard(meas, pairs_desired)
        q = self.filter.x.reshape(self.n, 3).copy()
        # Broadcast the prior for k as it is: each receiver carries it forward with the controls
        # the vehicles then broadcast (their applied ones), which beats predicting them here.
        return Estimate(self.index, k, k, q)

    def hand_over(self) -> None:
        """Stop the guard: the agent is no longer the main leader."""
        self.guard_gaps.clear()
        self.settled_for = 0

    def _measurements(self, meas: list[Measurement]) -> Measurements:
        pairs, ranges, head_ids, heads, gps_ids, gps = [], [], [], [], [], []
        for m in sorted(meas, key=lambda m: m.sender):
            if m.leader and np.isfinite(m.range):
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
            sigma = self.initial_sigma * 3
            p0 = np.tile([sigma**2, sigma**2, np.radians(10.0) ** 2], self.n)
            self.filter = AdaptiveEkf(self.filter.x, p0, self.settings)
            return True
        return False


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
