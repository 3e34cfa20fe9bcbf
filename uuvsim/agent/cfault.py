"""CFAULT: detection of communication faults (paper §4.3).

Sample time: one formation sample. Input: the delivery record of LANCOM (last sample heard from
each vehicle, this one included). Output: vehicles declared in communication fault.

A vehicle is declared in communication fault when more than p of its broadcasts are missing;
during up to p missing broadcasts its followers keep using its last prediction. "Missing" means
missing for the whole fleet: agents gossip the last sample they heard from everyone, and that news
takes one more sample to arrive, so the count waits one sample for it (``CONFIRM_SAMPLES``); over
a lossy channel a lost packet then does not pass for a silent vehicle. A vehicle whose own modem
fails applies the same rule to itself, on the same record (its own broadcasts reach it as they
reach the others), so it declares itself at the same sample as the others do.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

CONFIRM_SAMPLES = 1  # samples the gossip about who heard a vehicle takes to arrive


@dataclass
class CommFaultDetector:
    """CFAULT of one agent.

    Parameters
    ----------
    own : int
        This agent's vehicle index.
    horizon : int
        p: the number of missing broadcasts tolerated.
    delay : int
        tau: samples from a broadcast to its delivery.
    """

    own: int
    horizon: int
    delay: int
    declared: dict[int, int] = field(default_factory=dict)  # vehicle -> first silent sample

    def silence(self, k: int, last_heard: int | np.ndarray) -> int | np.ndarray:
        """Broadcasts missing at sample k from a vehicle last heard at ``last_heard`` (or each)."""
        return (k - self.delay) - last_heard

    def update(self, k: int, heard: np.ndarray, others) -> list[int]:
        """Declare new communication faults at sample ``k``; return the newly declared vehicles.

        Parameters
        ----------
        k : int
            The sample.
        heard : ndarray of int
            The sample last heard from each vehicle, indexed by vehicle (entry 0 unused), -1
            for never: :attr:`FleetKnowledge.heard <uuvsim.agent.knowledge.FleetKnowledge.heard>`.
        others : sequence of int
            The vehicles to watch, this one included: it is judged like the rest.
        """
        # the own vehicle too is judged on what the fleet heard from it (its own broadcasts
        # reach it as they reach the others), not on its modem's self-test: a modem that comes
        # back just as the others declare it silent must not leave it alone in disagreeing
        others = np.asarray(others, dtype=np.int64)
        last = heard[others]
        silent = self.silence(k, last) > self.horizon + CONFIRM_SAMPLES
        new = []
        for j, last_j in zip(others[silent].tolist(), last[silent].tolist(), strict=True):
            if j not in self.declared:
                self.declared[j] = last_j + 1
                new.append(j)
        if self.declared:
            for j in others[~silent].tolist():
                self.declared.pop(j, None)
        return new
