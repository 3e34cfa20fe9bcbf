"""Give way: FORMCTRL's way out of a deadlock (beyond the paper).

Sample time: one formation sample. Inputs: the vehicle's own movement and formation error, and
its close neighbours (position, rank, whether they are held too). Output: a point to make room
at, for FORMCTRL to steer to instead of its slot, or none.

The collision constraints keep every first move clear of what the neighbours can do; two
vehicles closer than they would like can then hold each other still, each waiting for the other
to move (the ND-MPC's horizon is too short to see that going round pays). A vehicle is *held*
when it has moved less than :data:`STILL` of its top speed for :data:`HELD_SAMPLES` samples while
off its slot by more than the formation tolerance with a neighbour within the plans' comfort
distance. The held vehicle of lowest rank among its close neighbours (or any held vehicle once
it has waited twice as long) then gives way: for :data:`GIVE_WAY_SAMPLES` samples, or until no
neighbour is that close, it steers to a point away from them (against the sum of their
directions weighted by nearness, but never astern; aside if they are all ahead), and the fleet
goes on. Every agent ranks the fleet alike (the hierarchy), so of two held vehicles one moves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

STILL = 0.02  #: fraction of the top speed below which a vehicle is not moving
HELD_SAMPLES = 2  #: samples held still before a vehicle gives way
GIVE_WAY_SAMPLES = 4  #: samples a vehicle gives way for
ROOM = 1.5  #: it steers to a point this times the comfort distance away from its neighbours


@dataclass
class GiveWay:
    """Deadlock breaking of one agent's FORMCTRL.

    Parameters
    ----------
    tolerance : float
        The formation tolerance (formation units): a vehicle within it of its slot is not held.
    comfort : float
        The distance the plans keep from neighbours beyond the first move, lightly; nearer
        neighbours can hold a vehicle.
    top_speed : float
        The vehicle's top speed (normalised), for what counts as not moving.
    """

    tolerance: float
    comfort: float
    top_speed: float
    held: int = 0  #: consecutive samples held
    left: int = 0  #: samples of giving way left
    breaks: int = 0  #: times it gave way

    def note(self, applied: np.ndarray, error: float, crowded: bool) -> None:
        """Count the samples the vehicle stood still off its slot with a neighbour close."""
        still = math.hypot(applied[0], applied[1]) < STILL * self.top_speed
        self.held = self.held + 1 if still and error > self.tolerance and crowded else 0

    def is_held(self) -> bool:
        """Whether the vehicle is held (it has stood still long enough)."""
        return self.held >= HELD_SAMPLES

    def room(
        self, close: np.ndarray, lower_held: bool, slot: np.ndarray | None = None
    ) -> np.ndarray | None:
        """The point (own frame) to steer to this sample, or None to go on to the slot.

        Parameters
        ----------
        close : ndarray (q, 2)
            The neighbours within the comfort distance, (x, y) in the vehicle's frame.
        lower_held : bool
            Whether one of them ranks lower and is held too: that one gives way first.
        slot : ndarray (2,), optional
            Where its slot is (own frame): with the neighbours ahead it gives way to that side.
        """
        if self.left == 0:
            patient = self.held >= 2 * HELD_SAMPLES
            if not self.is_held() or not len(close) or (lower_held and not patient):
                return None
            self.left, self.breaks = GIVE_WAY_SAMPLES, self.breaks + 1
        if not len(close):
            self.left = 0
            return None
        self.left -= 1
        dist = np.maximum(np.hypot(close[:, 0], close[:, 1]), 1e-9)
        push = -(close / dist[:, None] ** 2).sum(axis=0)
        # never astern: a vehicle that turns round to make room has to come all the way back
        push[0] = max(push[0], 0.0)
        if np.hypot(*push) < 1e-6 * np.max(1.0 / dist):
            side = 1.0 if slot is not None and slot[1] > 0.0 else -1.0
            push = np.array([0.0, side])  # hemmed in ahead: aside, to the slot's side (or right)
        return ROOM * self.comfort * push / np.hypot(*push)


def room_reference(d: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The desired displacement that puts the vehicle at ``target``, facing it.

    ``d`` is the leader seen from the vehicle now; seen from ``target`` with the heading
    pointing there, the leader is at the returned displacement.
    """
    psi = math.atan2(target[1], target[0])
    c, s = math.cos(psi), math.sin(psi)
    dx, dy = d[0] - target[0], d[1] - target[1]
    return np.array([c * dx + s * dy, -s * dx + c * dy, d[2] - psi])
