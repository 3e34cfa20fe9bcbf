"""What an agent has learnt from LANCOM: the others' predictions, fault flags and escapes.

Every agent also hears its own broadcasts (it knows what it sent), so all agents hold the same
record of what was broadcast; that is what lets FTC decide identically on every vehicle.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from uuvsim.network.messages import (
    EmergeOrder,
    EscapeStatus,
    Estimate,
    FaultFlag,
    Measurement,
    Message,
    MissionUpdate,
    Prediction,
)


@dataclass
class VehicleFaultView:
    """A vehicle fault as broadcast by the faulty vehicle."""

    since: int
    recoverable: bool
    handled: bool = False  # FTC has already reassigned the vehicle
    move: tuple[float, float, float] | None = None  # the movement it last said it makes
    k: int = -1  # the sample of its last flag


@dataclass
class FleetKnowledge:
    """One agent's view of the fleet, built from delivered messages only."""

    n_vehicles: int
    horizon: int
    plans: dict[int, Prediction] = field(default_factory=dict)
    vehicle_faults: dict[int, VehicleFaultView] = field(default_factory=dict)
    recovered: list[int] = field(default_factory=list)  # vehicles whose flag stopped, this sample
    escaped_clear: list[int] = field(default_factory=list)  # vehicles clear of the fleet
    measurements: list[Measurement] = field(default_factory=list)  # delivered this sample
    estimate: Estimate | None = None  # the newest estimate from a main leader
    mission_updates: dict[int, MissionUpdate] = field(default_factory=dict)  # by task id
    emerge_orders: list[EmergeOrder] = field(default_factory=list)  # delivered this sample
    escaping: dict[int, EscapeStatus] = field(default_factory=dict)  # newest status by vehicle

    def __post_init__(self):
        # sample of the last message from each vehicle (index 1..n; -1: never), as an array so
        # that merging the gossip of a large fleet costs one vector operation per message
        self._heard = np.full(self.n_vehicles + 1, -1, dtype=np.int64)

    @property
    def heard(self) -> np.ndarray:
        """Sample of the last message heard from each vehicle, directly or by gossip.

        Indexed by vehicle (entry 0 unused), -1 for never: the record itself, not to be written.
        """
        return self._heard

    @property
    def last_heard(self) -> dict[int, int]:
        """Vehicle -> sample of the last message heard from it, directly or by gossip."""
        return {j: int(k) for j, k in enumerate(self._heard) if j and k >= 0}

    def absorb(self, messages: list[Message]) -> None:
        """Take in the messages delivered this sample."""
        self.recovered, self.escaped_clear, self.measurements = [], [], []
        self.emerge_orders = []
        gossip = []
        ordered = sorted(messages, key=lambda m: (m.sender, m.k, type(m).__name__))
        for msg in ordered:
            if isinstance(msg, Prediction):  # the most frequent first: one from every vehicle
                gossip.append(msg.heard)
                if msg.sender in self.plans and self.plans[msg.sender].k > msg.k:
                    continue
                self.plans[msg.sender] = msg
                if msg.sender in self.vehicle_faults:
                    del self.vehicle_faults[msg.sender]
                    self.recovered.append(msg.sender)
            elif isinstance(msg, Measurement):
                self.measurements.append(msg)
            elif isinstance(msg, Estimate):
                if self.estimate is None or msg.for_k >= self.estimate.for_k:
                    self.estimate = msg
            elif isinstance(msg, EmergeOrder):
                self.emerge_orders.append(msg)
            elif isinstance(msg, MissionUpdate):
                self.mission_updates.setdefault(msg.task_id, msg)
            elif isinstance(msg, FaultFlag):
                view = self.vehicle_faults.get(msg.sender)
                if view is None or view.since != msg.since:
                    view = VehicleFaultView(msg.since, msg.recoverable)
                    self.vehicle_faults[msg.sender] = view
                if msg.k >= view.k:
                    view.move, view.k = msg.move, msg.k
            elif isinstance(msg, EscapeStatus):
                self.escaping[msg.sender] = msg
                if msg.clear:
                    self.escaped_clear.append(msg.sender)
        if ordered:  # the senders heard, in one operation
            np.maximum.at(self._heard, [m.sender for m in ordered], [m.k for m in ordered])
        self._merge_heard(gossip)

    def _merge_heard(self, gossip: list[np.ndarray]) -> None:
        """Take in what the senders say they last heard from each vehicle, in one operation.

        What a sender says of itself is at most the sample of its message, already counted.
        Vectors of another length (none sent) are ignored.
        """
        full = [g for g in gossip if g.size == self.n_vehicles]
        if full:
            view = self._heard[1:]
            np.maximum(view, np.array(full).max(axis=0), out=view)

    def heard_vector(self) -> np.ndarray:
        """Last sample heard from each vehicle 1..n (-1: never), for the gossip (read-only)."""
        heard = self._heard[1:].copy()
        heard.flags.writeable = False
        return heard

    def prediction_is_fresh(self, vehicle: int, k: int, delay: int = 1) -> bool:
        """Whether ``vehicle``'s motion over the horizon is known.

        It is when its plan is from k - delay or later, or when a vehicle fault stops it.
        """
        if vehicle in self.vehicle_faults:
            return True
        escape = self.escaping.get(vehicle)
        if escape is not None and escape.move is not None and k - escape.k <= delay:
            return True
        msg = self.plans.get(vehicle)
        return msg is not None and k - msg.k <= delay

    def last_control(self, vehicle: int, k: int) -> tuple[np.ndarray | None, int]:
        """The last control ``vehicle`` is known to have applied, and how many samples ago.

        From its escape status or its fault flag, whichever is newer (an escaping vehicle is
        in vehicle fault too, and its last flag, from before the escape, says it stood still),
        with age 0: a vehicle in fault goes on making the movement it reports, as it has no
        control left, and one executing ESCAPE flies its emergency manoeuvre, not a plan, so
        that its neighbours plan round that movement rather than round all it could do (which
        holds them still); or from its broadcast plan (whose first control is the one it
        applied). None if nothing was heard.
        """
        fault = self.vehicle_faults.get(vehicle)
        escape = self.escaping.get(vehicle)
        flagged = fault is not None and fault.move is not None
        if escape is not None and escape.move is not None and (not flagged or escape.k >= fault.k):
            return np.array(escape.move, dtype=float), 0
        if flagged:
            return np.array(fault.move, dtype=float), 0
        msg = self.plans.get(vehicle)
        if msg is None or fault is not None:
            return None, 0
        return np.asarray(msg.plan[0], dtype=float), k - msg.k

    def predicted_controls(self, vehicle: int, k: int) -> np.ndarray:
        """The controls ``vehicle`` is predicted to apply at k ... k+p-1.

        From its last broadcast prediction, shifted to sample k (the paper: during a short
        silence the last prediction is used); beyond its end the vehicle is assumed to hold its
        last speed on a straight course. A vehicle executing ESCAPE moves as it last broadcast;
        another in vehicle fault as its fault flag says (stopped, or gliding on); nothing heard
        yet means no motion is assumed.
        """
        p = self.horizon
        escape = self.escaping.get(vehicle)
        if escape is not None and escape.move is not None and k - escape.k <= p:
            # leaving the fleet (it is also in vehicle fault): the movement it broadcast, then
            # its speed on a straight course
            out = np.tile(np.array(escape.move, dtype=float) * [1.0, 1.0, 0.0], (p, 1))
            if k == escape.k:
                out[0] = escape.move
            return out
        fault = self.vehicle_faults.get(vehicle)
        if fault is not None:
            if fault.move is None:
                return np.zeros((p, 3))
            return np.tile(np.array(fault.move, dtype=float), (p, 1))
        if vehicle not in self.plans:
            return np.zeros((p, 3))
        msg = self.plans[vehicle]
        shift = max(k - msg.k, 0)
        plan = msg.plan
        out = np.empty((p, 3))
        rest = np.asarray(plan[shift:p], dtype=float)
        out[: len(rest)] = rest
        out[len(rest) :, :2] = plan[-1][:2]
        out[len(rest) :, 2] = 0.0
        return out
