"""SURFACE / EMERGE: when a vehicle climbs to the surface (paper §3.2, §3.3).

Sample time: one formation sample. Inputs: the samples since the last emersion, an emergence
order (from the divergence guard), the measured depth. Output: the depth wanted from LOWCTRL.

The main leader surfaces every ``emerge_interval`` samples (EMERGE) for a GPS fix and the WAN,
stays ``surface_samples`` at the surface and dives back to the cruise depth; an emergence order
brings any vehicle up the same way. Where LOC runs, the interval counts from the main leader's
last emersion (its last GPS fix, which every agent's filter takes in), not from the vehicle's own:
the fleet navigates on one estimate, so a vehicle that has just taken the lead need not surface
for a fix the fleet had a few samples ago (the paper: "the time elapsed from the last emersion").
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class SurfaceFunction:
    """SURFACE of one agent."""

    cruise_depth: float  # m
    emerge_interval: int | None  # samples; None: never on its own
    surface_samples: int
    at_surface_depth: float  # m: shallower than this counts as surfaced
    last_emersion: int = 0
    climbing: bool = False
    surfaced_for: int = 0
    emersions: int = 0

    def order(self) -> None:
        """Climb now (an emergence order)."""
        self.climbing = True

    def depth_target(
        self, k: int, depth: float, main_leader: bool, last_fix: int | None = None
    ) -> float:
        """Depth to hold at sample ``k``.

        Parameters
        ----------
        k : int
            The present sample.
        depth : float
            The measured depth [m].
        main_leader : bool
            Whether the vehicle leads the fleet (only the main leader EMERGEs on its own).
        last_fix : int, optional
            The sample of the main leader's last GPS fix, from LOC; EMERGE is due
            ``emerge_interval`` samples after it or after the own last emersion, whichever is
            later.
        """
        since = self.last_emersion if last_fix is None else max(self.last_emersion, last_fix)
        due = main_leader and self.emerge_interval is not None and k - since >= self.emerge_interval
        if due and not self.climbing:
            self.climbing = True
        if not self.climbing:
            return self.cruise_depth
        if depth <= self.at_surface_depth:
            if self.surfaced_for == 0:
                self.emersions += 1
            self.surfaced_for += 1
            if self.surfaced_for > self.surface_samples:
                self.climbing, self.surfaced_for, self.last_emersion = False, 0, k
                return self.cruise_depth
        return 0.0
