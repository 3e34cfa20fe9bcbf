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

    def silence(self, k: int, last_heard: int) -> int:
        """Broadcasts missing at sample k from a vehicle last heard at ``last_heard``."""
        return (k - self.delay) - last_heard

    def update(self, k: int, last_heard: dict[int, int], others: list[int]) -> list[int]:
        """Declare new communication faults at sample ``k``; return the newly declared vehicles.

        ``others`` are the vehicles to watch, this one included: it is judged like the rest.
        """
        new = []
        for j in others:
            # the own vehicle too is judged on what the fleet heard from it (its own broadcasts
            # reach it as they reach the others), not on its modem's self-test: a modem that comes
            # back just as the others declare it silent must not leave it alone in disagreeing
            heard = last_heard.get(j, -1)
            if self.silence(k, heard) > self.horizon + CONFIRM_SAMPLES:
                if j not in self.declared:
                    self.declared[j] = heard + 1
                    new.append(j)
            else:
                self.declared.pop(j, None)
        return new
