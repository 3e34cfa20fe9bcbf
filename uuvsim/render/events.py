"""The story of a run as captions: faults, rearrangements, escapes, drops, and the re-forming.

One :class:`EventTracker` serves both a finished run (fed sample by sample from the record) and a
live one (fed from the simulation as it goes), so a video shows the same captions either way.
It only compares consecutive samples of what the fleet agreed on (slots, agent states) and the
scenario's fault list; it reads nothing the agents do not publish.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uuvsim.agent.module import AgentStatus
from uuvsim.output.measures import SETTLED_FOR

#: Caption kind -> the agent state whose colour it is drawn in.
KIND_STATE = {
    "communication": AgentStatus.COMMUNICATION_FAULT,
    "vehicle": AgentStatus.VEHICLE_FAULT,
    "rearranged": AgentStatus.NORMAL,
    "recovered": AgentStatus.NORMAL,
    "escaping": AgentStatus.ESCAPING,
    "dropped": AgentStatus.DROPPED,
    "formed": AgentStatus.NORMAL,
}


def worst_error(error, status, leader) -> float:
    """The largest formation error of the followers flying formation (as settling counts it)."""
    error, status, leader = (np.asarray(a) for a in (error, status, leader))
    flying = (status == AgentStatus.NORMAL) & (leader > 0) & np.isfinite(error)
    return float(error[flying].max()) if flying.any() else 0.0


@dataclass(frozen=True)
class Event:
    """A caption: what happened at sample ``k``.

    Attributes
    ----------
    k : int
        Formation sample.
    kind : str
        ``communication``, ``vehicle`` (fault onsets), ``recovered``, ``rearranged``,
        ``escaping``, ``dropped`` or ``formed`` (the formation reached, or re-formed after a
        rearrangement: every follower within the tolerance for three samples, as the metrics
        count settling).
    text : str
        The caption, e.g. ``"f2: vehicle fault of V1 (25 samples)"``.
    vehicle : int
        1-based vehicle concerned (0 if none).
    """

    k: int
    kind: str
    text: str
    vehicle: int = 0


class EventTracker:
    """Turns per-sample fleet states into :class:`Event` captions.

    Parameters
    ----------
    names : list of str
        Vehicle names, in sequence order.
    faults : sequence
        The scenario's fault specs (attributes ``name``, ``kind``, ``vehicle`` 1-based,
        ``start``, ``duration`` or None for a permanent fault).
    tolerance : float, optional
        The formation's tolerance; with it (and the errors fed to :meth:`update`) the tracker
        tells when the fleet has formed and re-formed.
    """

    def __init__(self, names: list[str], faults, tolerance: float | None = None):
        self.names = list(names)
        self.faults = list(faults)
        self.tolerance = tolerance
        self.events: list[Event] = []
        self._slots: np.ndarray | None = None
        self._status: np.ndarray | None = None
        self._forming: tuple[int, str] | None = (0, "formed")  # since when, and what to say
        self._settled_since: int | None = None

    def update(self, k: int, slots, status, worst: float | None = None) -> list[Event]:
        """Feed sample ``k``; return the events it brought (also kept in :attr:`events`).

        Parameters
        ----------
        k : int
            Formation sample, increasing by one per call.
        slots : array of int, shape (n,)
            Slot held by each vehicle (0: none) under the agreed assignment.
        status : array of int, shape (n,)
            :class:`~uuvsim.agent.module.AgentStatus` of each agent.
        worst : float, optional
            :func:`worst_error` at ``k``, to tell when the fleet has formed.
        """
        slots = np.asarray(slots, int)
        status = np.asarray(status, int)
        new: list[Event] = []
        for f in self.faults:
            who = self.names[f.vehicle - 1]
            if f.start == k:
                span = f"{f.duration} samples" if f.duration is not None else "permanent"
                new.append(
                    Event(k, f.kind, f"{f.name}: {f.kind} fault of {who} ({span})", f.vehicle)
                )
            if f.duration is not None and f.start + f.duration == k:
                new.append(Event(k, "recovered", f"{f.name} over: {who} works again", f.vehicle))
        if self._slots is not None and np.any(slots != self._slots):
            moved = set(np.flatnonzero(slots != self._slots))
            dropped = set(np.flatnonzero((status == AgentStatus.DROPPED) & (slots == 0)))
            # A drop only empties the dropped vehicle's slot: that is told as "dropped".
            if moved - dropped:
                new.append(Event(k, "rearranged", self._rearranged(k, slots)))
        if self._status is not None:
            for i, (was, now) in enumerate(zip(self._status, status, strict=True)):
                if was != now and now == AgentStatus.ESCAPING:
                    new.append(Event(k, "escaping", f"{self.names[i]} escapes", i + 1))
                elif was != now and now == AgentStatus.DROPPED:
                    new.append(
                        Event(k, "dropped", f"{self.names[i]} dropped from the graph", i + 1)
                    )
        if any(e.kind == "rearranged" for e in new):
            self._forming, self._settled_since = (k, "re-formed"), None
        if worst is not None and self.tolerance is not None:
            new.extend(self._formed(k, worst))
        self._slots, self._status = slots, status
        self.events.extend(new)
        return new

    def _formed(self, k: int, worst: float) -> list[Event]:
        """``re-formed after N samples`` once the error has held within tolerance long enough."""
        if self._forming is None:
            return []
        if worst > self.tolerance:
            self._settled_since = None
            return []
        if self._settled_since is None:
            self._settled_since = k
        if k - self._settled_since + 1 < SETTLED_FOR:
            return []
        since, verb = self._forming
        self._forming = None
        return [Event(k, "formed", f"{verb} after {self._settled_since - since} samples")]

    def _rearranged(self, k: int, slots: np.ndarray) -> str:
        """``rearranged after f2: V2 leads; slots 1 V2, 2 V4, ...``."""
        started = [f for f in self.faults if f.start <= k]
        cause = f" after {max(started, key=lambda f: f.start).name}" if started else ""
        order = sorted((s, self.names[i]) for i, s in enumerate(slots) if s > 0)
        leader = next((name for s, name in order if s == 1), None)
        leads = f": {leader} leads" if leader else ""
        listing = ", ".join(f"{s} {name}" for s, name in order)
        return f"rearranged{cause}{leads}; slots {listing}"


def events_of_record(record, faults, tolerance: float | None = None) -> list[Event]:
    """All captions of a finished run, from its record and fault specs."""
    tracker = EventTracker(record.names, faults, tolerance)
    for k in range(record.samples):
        worst = worst_error(record.error[k], record.fault_state[k], record.leader[k])
        tracker.update(k, record.slot[k], record.fault_state[k], worst)
    return tracker.events
