"""What an agent has learnt from LANCOM: the others' predictions, fault flags and escapes.

Every agent also hears its own broadcasts (it knows what it sent), so all agents hold the same
record of what was broadcast; that is what lets FTC decide identically on every vehicle.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from uuvsim.messages import EscapeStatus, FaultFlag, Message, Prediction


@dataclass
class VehicleFaultView:
    """A vehicle fault as broadcast by the faulty vehicle."""

    since: int
    recoverable: bool
    handled: bool = False  # FTC has already reassigned the vehicle


@dataclass
class FleetKnowledge:
    """One agent's view of the fleet, built from delivered messages only."""

    n_vehicles: int
    horizon: int
    last_heard: dict[int, int] = field(default_factory=dict)  # vehicle -> sample of last message
    plans: dict[int, Prediction] = field(default_factory=dict)
    vehicle_faults: dict[int, VehicleFaultView] = field(default_factory=dict)
    recovered: list[int] = field(default_factory=list)  # vehicles whose flag stopped, this sample
    escaped_clear: list[int] = field(default_factory=list)  # vehicles clear of the fleet

    def absorb(self, messages: list[Message]) -> None:
        """Take in the messages delivered this sample."""
        self.recovered, self.escaped_clear = [], []
        for msg in sorted(messages, key=lambda m: (m.sender, m.k)):
            self.last_heard[msg.sender] = max(self.last_heard.get(msg.sender, -1), msg.k)
            if isinstance(msg, Prediction):
                self.plans[msg.sender] = msg
                if msg.sender in self.vehicle_faults:
                    del self.vehicle_faults[msg.sender]
                    self.recovered.append(msg.sender)
            elif isinstance(msg, FaultFlag):
                view = self.vehicle_faults.get(msg.sender)
                if view is None or view.since != msg.since:
                    self.vehicle_faults[msg.sender] = VehicleFaultView(msg.since, msg.recoverable)
            elif isinstance(msg, EscapeStatus) and msg.clear:
                self.escaped_clear.append(msg.sender)

    def predicted_controls(self, vehicle: int, k: int) -> np.ndarray:
        """The controls ``vehicle`` is predicted to apply at k ... k+p-1.

        From its last broadcast prediction, shifted to sample k and padded by repeating its last
        entry (the paper: during a short silence the last prediction is used). A vehicle in
        vehicle fault is stopped; nothing heard yet means no motion is assumed.
        """
        p = self.horizon
        if vehicle in self.vehicle_faults or vehicle not in self.plans:
            return np.zeros((p, 3))
        msg = self.plans[vehicle]
        shift = k - msg.k
        plan = msg.plan
        if shift >= len(plan):
            return np.tile(plan[-1], (p, 1))
        rest = plan[shift:]
        return np.vstack([rest, np.tile(plan[-1], (p - len(rest), 1))])
