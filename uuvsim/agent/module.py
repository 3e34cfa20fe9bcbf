"""The Agent module of one vehicle: its functions composed into one sample of work.

Each sample the agent (1) takes in what LANCOM delivered, (2) runs VFAULT and CFAULT, (3) runs FTC
on faults that have lasted p samples, (4) runs FORMCTRL, or broadcasts its fault, or executes
ESCAPE, and (5) hands its setpoint to LOWCTRL. It reads nothing but its own sensors and messages.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from controllers.ndmpc import NdmpcProblem, NdmpcSettings
from uuvsim.agent.cfault import CommFaultDetector
from uuvsim.agent.escape import EscapeManoeuvre
from uuvsim.agent.formctrl import FormationController
from uuvsim.agent.knowledge import FleetKnowledge
from uuvsim.agent.lowctrl import KinematicLowLevelController
from uuvsim.agent.vfault import VehicleFaultDetector
from uuvsim.formation import (
    VIRTUAL_LEADER,
    FormationTree,
    desired_displacement,
    effective_leader,
    slot_of,
)
from uuvsim.ftc import reassign
from uuvsim.kinematics import displacement
from uuvsim.messages import EscapeStatus, FaultFlag, Message, Prediction
from uuvsim.mission import VirtualLeader


class AgentStatus(IntEnum):
    """What an agent is doing, as logged (``fault_state``)."""

    NORMAL = 0
    COMMUNICATION_FAULT = 1
    VEHICLE_FAULT = 2
    ESCAPING = 3
    DROPPED = 4


@dataclass(frozen=True)
class FtcEvent:
    """A reconfiguration decided by FTC on one agent."""

    k: int
    vehicle: int  # the faulty vehicle that was replaced
    kind: str  # "vehicle" or "communication"
    assignment: tuple[tuple[int, int | None], ...]  # slot -> vehicle after the change


@dataclass(frozen=True)
class DropEvent:
    """An escaped vehicle dropped from the hierarchy graph."""

    k: int
    vehicle: int


@dataclass
class Sensed:
    """What the agent's own sensors give this sample (formation units)."""

    pose: np.ndarray  #: own (x, y, theta) from navigation
    relative: dict[int, np.ndarray]  #: vehicle -> d^{ji}, its configuration in the own frame


@dataclass
class AgentOutput:
    """The result of one sample of an agent."""

    setpoint: np.ndarray  #: FORMCTRL or ESCAPE setpoint (normalised)
    applied: np.ndarray  #: control LOWCTRL actually applied (normalised)
    command: np.ndarray  #: plant command (SI)
    messages: list[Message]
    events: list[FtcEvent | DropEvent]


class Agent:
    """The Agent module of vehicle ``index``.

    Parameters
    ----------
    index : int
        The vehicle's sequence number (1-based), also its priority for rule 2.
    n_vehicles : int
        Fleet size.
    tree : FormationTree
        The formation shape (from the Supervisor's TASK).
    assignment : dict
        Initial slot -> vehicle.
    virtual_leader : VirtualLeader
        V0's path (from the mission).
    settings : NdmpcSettings
        FORMCTRL's settings.
    lowctrl : KinematicLowLevelController
        The vehicle's LOWCTRL.
    escape : EscapeManoeuvre
        The vehicle's ESCAPE.
    lan_delay : int
        tau, for CFAULT.
    problems : (NdmpcProblem, NdmpcProblem or None), optional
        Already built ND-MPC problems without and with the stability constraint, shared by
        the agents (a problem holds no per-agent state).
    """

    def __init__(
        self,
        index: int,
        n_vehicles: int,
        tree: FormationTree,
        assignment: dict[int, int | None],
        virtual_leader: VirtualLeader,
        settings: NdmpcSettings,
        lowctrl: KinematicLowLevelController,
        escape: EscapeManoeuvre,
        lan_delay: int = 1,
        problems: tuple[NdmpcProblem, NdmpcProblem | None] | None = None,
    ):
        self.index = index
        self.n = n_vehicles
        self.tree = tree
        self.assignment = dict(assignment)
        self.v0 = virtual_leader
        self.p = settings.horizon
        self.formctrl = FormationController(settings, *(problems or ()))
        self.lowctrl = lowctrl
        self.escape = escape
        self.knowledge = FleetKnowledge(n_vehicles, settings.horizon)
        self.cfault = CommFaultDetector(index, settings.horizon, lan_delay)
        self.vfault = VehicleFaultDetector()
        self.status = AgentStatus.NORMAL
        self.dropped: set[int] = set()
        self.modem_ok = True  # own modem self-test, set by the modem

    # -- LANCOM -------------------------------------------------------------------------------
    def receive(self, messages: list[Message]) -> None:
        """Take in what LANCOM delivered this sample (own broadcasts included)."""
        self.knowledge.absorb(messages)

    # -- one sample ---------------------------------------------------------------------------
    def step(self, k: int, sensed: Sensed) -> AgentOutput:
        """Run the agent's functions for sample ``k``."""
        events: list[FtcEvent | DropEvent] = []
        for j in self.knowledge.escaped_clear:
            if j not in self.dropped:
                self.dropped.add(j)
                slot = slot_of(self.assignment, j)
                if slot is not None:
                    self.assignment[slot] = None
                events.append(DropEvent(k, j))
        healthy, recoverable = self.lowctrl.health()
        in_vehicle_fault = self.vfault.update(k, healthy, recoverable)
        events += self._ftc(k)

        messages: list[Message] = []
        emergency = False
        if self.index in self.dropped:
            self.status = AgentStatus.DROPPED
            setpoint = np.zeros(3)
        elif self._escaping():
            self.status = AgentStatus.ESCAPING
            emergency = True
            setpoint, clear = self.escape.step(self._neighbours(sensed), self.formctrl.u_last)
            messages.append(EscapeStatus(self.index, k, clear))
        elif in_vehicle_fault:
            self.status = AgentStatus.VEHICLE_FAULT
            self.formctrl.forget_plan()
            setpoint = np.zeros(3)
            pose = tuple(float(x) for x in sensed.pose)
            messages.append(FaultFlag(self.index, k, self.vfault.since, recoverable, pose))
        else:
            self.status = (
                AgentStatus.COMMUNICATION_FAULT if not self.modem_ok else AgentStatus.NORMAL
            )
            setpoint, plan = self._formctrl(k, sensed)
            messages.append(Prediction(self.index, k, plan))
        command, applied = self.lowctrl.command(setpoint, emergency=emergency)
        self.formctrl.note_applied(applied)
        return AgentOutput(setpoint, applied, command, messages, events)

    # -- FTC ----------------------------------------------------------------------------------
    def _in_fault(self) -> set[int]:
        return set(self.knowledge.vehicle_faults) | set(self.cfault.declared)

    def _ftc(self, k: int) -> list[FtcEvent]:
        """FTC: reassign every vehicle whose fault has lasted p samples, in vehicle order."""
        active = [v for v in range(1, self.n + 1) if v not in self.dropped]
        newly_silent = self.cfault.update(k, self.knowledge.last_heard, active, self.modem_ok)
        due: list[tuple[int, str]] = [(j, "communication") for j in newly_silent]
        for j, view in self.knowledge.vehicle_faults.items():
            if not view.handled and k >= view.since + self.p:
                view.handled = True
                due.append((j, "vehicle"))
        events = []
        for j, kind in sorted(due):
            new = reassign(self.tree, self.assignment, j, excluded=self._in_fault() - {j})
            if new != self.assignment:
                self.assignment = new
                events.append(FtcEvent(k, j, kind, tuple(sorted(new.items()))))
        return events

    def _escaping(self) -> bool:
        view = self.knowledge.vehicle_faults.get(self.index)
        return (
            view is not None
            and view.handled
            and not view.recoverable
            and self.vfault.since is not None
        )

    # -- FORMCTRL -----------------------------------------------------------------------------
    @staticmethod
    def _neighbours(sensed: Sensed) -> np.ndarray:
        if not sensed.relative:
            return np.zeros((0, 2))
        return np.array([d[:2] for d in sensed.relative.values()])

    def _formctrl(self, k: int, sensed: Sensed) -> tuple[np.ndarray, np.ndarray]:
        found = effective_leader(self.tree, self.assignment, self.index)
        if found is None:  # no slot: hold course at the slowest speed
            u = np.clip(
                self.formctrl.u_last, self.formctrl.settings.lower, self.formctrl.settings.upper
            )
            return u, np.tile(u, (self.p, 1))
        leader, offset = found
        if leader == VIRTUAL_LEADER:
            d = displacement(self.v0.pose(k), sensed.pose)
            leader_plan = self.v0.controls(k, self.p)
        else:
            d = sensed.relative[leader]
            leader_plan = self.knowledge.predicted_controls(leader, k)
        others = sorted(sensed.relative)
        neighbours = np.array([sensed.relative[j] for j in others]).reshape(-1, 3)
        plans = np.array([self.knowledge.predicted_controls(j, k) for j in others])
        return self.formctrl.step(
            leader,
            d,
            desired_displacement(offset),
            leader_plan,
            neighbours,
            plans.reshape(len(others), self.p, 3),
        )
