"""V0 paced by the formation (beyond the paper, ``mission.v0.pace = "formation"``).

The paper's V0 flies a fixed schedule. After a fault, a leader change or a GPS fix the fleet lags
its slots, and vehicles whose speed envelope is narrow (gliders) cannot catch a V0 that keeps
going: the new main leader races at its top speed and the followers behind it cannot out-run it.
Paced, V0 keeps its path but slows, down to a floor, while the fleet lags, and returns to its
nominal speed as the fleet closes up -- the virtual body with formation feedback of the Monterey
Bay glider fleets (Fiorelli et al. 2006) and the path-parameter synchronisation of coordinated
path following (Ghabcheloo et al. 2009).

Every agent broadcasts its lag behind its slot with its prediction. The main leader sets V0's
rate from the largest lag it has heard and broadcasts V0's state; the others adopt it, so a vehicle
that becomes main leader carries on the same V0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: a lag heard longer ago than this many samples is no longer counted
FRESH_SAMPLES = 3


def along_track_lag(d: np.ndarray, d_ref: np.ndarray) -> float:
    """How far a vehicle is behind its slot, along its heading (negative: ahead).

    ``d`` is the leader seen from the vehicle and ``d_ref`` where it should be seen: a vehicle
    behind its slot sees its leader farther ahead than it should.
    """
    return float(d[0] - d_ref[0])


@dataclass(frozen=True)
class FormationPace:
    """The pace law: V0's rate (fraction of its nominal speed) from the fleet's largest lag.

    Parameters
    ----------
    tolerance : float
        Lag (formation units) up to which V0 keeps its nominal speed: the formation tolerance.
    wait_lag : float
        Lag at which V0 flies its slowest; the rate falls linearly in between.
    slowest : float
        The slowest rate (0: V0 may wait).
    """

    tolerance: float
    wait_lag: float
    slowest: float = 0.0

    def rate(self, lags) -> float:
        """V0's rate given the lags of the healthy vehicles heard lately.

        The largest lag slows V0; the largest lead (a vehicle ahead of its slot, negative lag)
        offsets it, since a V0 slowed further would leave that vehicle -- a glider at its
        slowest -- ever further ahead.

        Examples
        --------
        >>> FormationPace(0.1, 1.1).rate([0.05, 0.6])
        0.5
        >>> FormationPace(0.1, 1.1).rate([0.6, -0.35])
        0.75
        >>> FormationPace(0.1, 1.1, slowest=0.4).rate([2.0])
        0.4
        """
        lags = np.asarray([0.0, *lags], float)
        behind = max(float(lags.max()) - self.tolerance, 0.0)
        ahead = max(float(-lags.min()) - self.tolerance, 0.0)
        fraction = (behind - ahead) / max(self.wait_lag - self.tolerance, 1e-9)
        return float(np.clip(1.0 - fraction, self.slowest, 1.0))

    @classmethod
    def for_fleet(
        cls,
        tolerance: float,
        wait_lag: float,
        slowest: float,
        v_min: float,
        v_max: float,
        v0: float,
    ) -> FormationPace:
        """The law for a fleet of speed envelope [v_min, v_max] flying a V0 of nominal speed v0.

        V0 flies no slower than ``slowest`` of its nominal speed: a unicycle cannot reach a slot
        beside a leader that has stopped without a loop, so a V0 that waits stalls the fleet.
        With a speed floor (gliders) V0 also keeps a tenth of the envelope above it, so that the
        main leader never has to fly at its own slowest to stay with it.
        """
        floor = 0.0 if v_min <= 0.0 else (v_min + 0.1 * (v_max - v_min)) / v0
        return cls(tolerance, wait_lag, float(min(1.0, max(slowest, floor))))
