"""The depth-averaged current from GPS fixes, as a glider estimates it at each surfacing.

Under water a glider dead-reckons through the water; the current carries it away from that
reckoning unseen. When it surfaces, the GPS fix against the dead-reckoned position gives the
drift over the dive: the depth-averaged current. LOC keeps that estimate and adds its drift to
every vehicle's predicted movement, so that between fixes the fleet's estimate drifts with the
water as the fleet does (the current is common to the fleet, and the fleet's absolute
translation is what the ranges cannot see).

Examples
--------
>>> drift = SurfaceDrift(min_samples=5)
>>> drift.fixed_at(0, [1, 2])
>>> drift.observe(40, {1: ([10.0, 5.0], [12.0, 5.0]), 2: ([3.0, 1.0], [5.0, 1.0])})
>>> drift.per_sample
array([0.05, 0.  ])
"""

from __future__ import annotations

import numpy as np


class SurfaceDrift:
    """Drift per sample of the water, from fixes against dead-reckoned positions.

    Parameters
    ----------
    min_samples : int
        Fewest samples between two fixes of one vehicle for their difference to count: over a
        short interval the GPS noise swamps the drift.
    """

    def __init__(self, min_samples: int = 5):
        self.min_samples = min_samples
        self.per_sample = np.zeros(2)  #: formation units per sample, world x and y
        self._last_fix: dict[int, int] = {}

    def fixed_at(self, k: int, vehicles) -> None:
        """Note that ``vehicles`` had fixes at ``k`` (the GPS fixes before the dive)."""
        for vehicle in vehicles:
            self._last_fix[vehicle] = k

    def observe(self, k: int, fixes: dict) -> None:
        """Take the GPS fixes of sample ``k`` and where the filter predicted those vehicles.

        Parameters
        ----------
        k : int
            The sample of the fixes.
        fixes : dict
            ``vehicle -> (predicted_xy, fix_xy)``, formation units.

        Notes
        -----
        The predictions already include the drift estimated so far, so each miss, spread over
        the samples since that vehicle's last fix, is a correction of it. The current is one
        for the fleet: the corrections of one sample are averaged, not added.
        """
        corrections = []
        for vehicle, (predicted_xy, fix_xy) in sorted(fixes.items()):
            last = self._last_fix.get(vehicle)
            if last is not None and k - last >= self.min_samples:
                miss = np.asarray(fix_xy, float) - np.asarray(predicted_xy, float)
                corrections.append(miss / (k - last))
            self._last_fix[vehicle] = k
        if corrections:
            self.per_sample = self.per_sample + np.mean(corrections, axis=0)
