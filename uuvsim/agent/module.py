"""The Agent module of one vehicle: its functions composed into one sample of work.

Each sample the agent (1) takes in what LANCOM delivered, (2) runs VFAULT and CFAULT, (3) runs FTC
on faults that have lasted p samples, (4) runs LOC (the A-EKF if it is the main leader) and
SURFACE, and WANCOM when it is the main leader at the surface, (5) runs FORMCTRL, or broadcasts its
fault, or executes ESCAPE, and (6) hands its setpoint and depth to LOWCTRL. It reads nothing but
its own sensors and its messages.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from controllers.ndmpc import NdmpcProblem, NdmpcSettings, nearest
from uuvsim.agent.cfault import CommFaultDetector
from uuvsim.agent.escape import EscapeManoeuvre
from uuvsim.agent.formctrl import FormationController
from uuvsim.agent.knowledge import FleetKnowledge
from uuvsim.agent.loc import Localization
from uuvsim.agent.surface import SurfaceFunction
from uuvsim.agent.vfault import VehicleFaultDetector
from uuvsim.formation import (
    VIRTUAL_LEADER,
    FormationTree,
    desired_displacement,
    effective_leader,
    slot_of,
)
from uuvsim.ftc import reassign
from uuvsim.kinematics import displacement, unicycle_step
from uuvsim.messages import (
    EmergeOrder,
    EscapeStatus,
    FaultFlag,
    Message,
    MissionUpdate,
    Prediction,
)
from uuvsim.mission import VirtualLeader
from uuvsim.sensors import Readings

TASK_LEAD_SAMPLES = 3  # a TASK change relayed at k takes effect at k + this, on every vehicle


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
    """What the agent's own sensors give this sample (formation units).

    ``pose`` and ``relative`` are the truth-level navigation the paper assumes; they are None
    when LOC estimates them (``localization.filter`` is ``"aekf"`` or ``"ekf"``).
    """

    readings: Readings
    pose: np.ndarray | None = None
    relative: dict[int, np.ndarray] | None = None


@dataclass
class AgentOutput:
    """The result of one sample of an agent."""

    setpoint: np.ndarray  #: FORMCTRL or ESCAPE setpoint (normalised)
    applied: np.ndarray  #: control LOWCTRL takes on (normalised; zeros when failed)
    depth_target: float  #: SURFACE's depth for LOWCTRL [m]
    messages: list[Message]
    events: list[FtcEvent | DropEvent]
    navigation: np.ndarray | None = None  #: the fleet's poses as this agent sees them


def broadcast_plan(plan: np.ndarray, applied: np.ndarray, depth_target: float) -> np.ndarray:
    """The predicted controls an agent broadcasts: its plan, unless it floats at the surface.

    A glider floating at the surface for its fix (SURFACE asks for depth 0 and LOWCTRL applies
    no movement) does not move this sample, whatever FORMCTRL planned; the others plan round it
    with its broadcast (the collision constraints, ESCAPE), so its first control is the
    applied one.
    """
    floating = depth_target <= 0.0 and not np.any(applied[:2]) and np.any(plan[0, :2])
    return np.vstack([applied, plan[1:]]) if floating else plan


@dataclass
class AgentConfig:
    """Settings shared by every agent of a scenario."""

    mpc: NdmpcSettings
    lan_delay: int = 1
    #: the ND-MPC problems, built once for the fleet (:func:`uuvsim.agent.formctrl.ndmpc_problems`)
    problems: tuple[NdmpcProblem, NdmpcProblem | None, NdmpcProblem | None] | None = None
    escape_clear_distance: float = 3.0
    escape_speed: float | None = None
    wan: object | None = None  # the surface radio link (WANCOM), if any
    at_surface_depth: float = 0.5  # m
    extra: dict = field(default_factory=dict)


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
        V0's path (from the mission); the agent keeps its own copy.
    config : AgentConfig
        FORMCTRL's settings, the LAN delay, ESCAPE, the WAN.
    lowctrl : object
        The vehicle's LOWCTRL (``set_setpoint``, ``tick``, ``health``, ``fault``).
    localization : Localization, optional
        LOC; None when the agent navigates on truth-level sensors.
    surface : SurfaceFunction
        SURFACE / EMERGE.
    """

    def __init__(
        self,
        index: int,
        n_vehicles: int,
        tree: FormationTree,
        assignment: dict[int, int | None],
        virtual_leader: VirtualLeader,
        config: AgentConfig,
        lowctrl,
        surface: SurfaceFunction,
        localization: Localization | None = None,
    ):
        self.index = index
        self.n = n_vehicles
        self.tree = tree
        self.assignment = dict(assignment)
        self.v0 = copy.deepcopy(virtual_leader)
        self.config = config
        self.p = config.mpc.horizon
        self.formctrl = FormationController(config.mpc, config.problems)
        self.lowctrl = lowctrl
        self.escape = EscapeManoeuvre(config.mpc, config.escape_clear_distance, config.escape_speed)
        self.loc = localization
        self.surface = surface
        self.knowledge = FleetKnowledge(n_vehicles, config.mpc.horizon)
        self.cfault = CommFaultDetector(index, config.mpc.horizon, config.lan_delay)
        self.vfault = VehicleFaultDetector()
        self.status = AgentStatus.NORMAL
        self.dropped: set[int] = set()
        self.modem_ok = True  # own modem self-test, set by the modem
        self.applied_updates: list[MissionUpdate] = []
        self._was_main_leader = False

    # -- LANCOM -------------------------------------------------------------------------------
    def receive(self, messages: list[Message]) -> None:
        """Take in what LANCOM delivered this sample (own broadcasts included)."""
        self.knowledge.absorb(messages)

    def range_target(self) -> int:
        """The vehicle this agent ranges to acoustically: its leader (0 for none or V0)."""
        found = effective_leader(self.tree, self.assignment, self.index)
        return found[0] if found else 0

    @property
    def is_main_leader(self) -> bool:
        """Whether this agent holds the root slot (it tracks V0 and runs the A-EKF)."""
        return self.assignment.get(self.tree.root) == self.index

    # -- one sample ---------------------------------------------------------------------------
    def step(self, k: int, sensed: Sensed) -> AgentOutput:
        """Run the agent's functions for sample ``k``."""
        events: list[FtcEvent | DropEvent] = self._drops(k)
        healthy, recoverable = self.lowctrl.health()
        in_vehicle_fault = self.vfault.update(k, healthy, recoverable)
        events += self._ftc(k)
        self._apply_mission_updates(k)
        messages: list[Message] = []
        nav = self._localize(k, sensed, messages)
        depth_target = self._surface(k, sensed.readings, messages)

        emergency = False
        if self.index in self.dropped:
            self.status = AgentStatus.DROPPED
            setpoint = np.zeros(3)
            depth_target = 0.0  # it waits at the surface to be collected
        elif self._escaping():
            self.status = AgentStatus.ESCAPING
            emergency = True
            setpoint, escape_clear = self.escape.step(
                self._neighbours_xy(nav), self.formctrl.u_last, self._neighbours_ahead(k, nav)
            )
        elif in_vehicle_fault:
            self.status = AgentStatus.VEHICLE_FAULT
            self.formctrl.forget_plan()
            setpoint = np.zeros(3)
            pose = tuple(float(x) for x in nav[0])
            messages.append(FaultFlag(self.index, k, self.vfault.since, recoverable, pose))
        else:
            self.status = (
                AgentStatus.COMMUNICATION_FAULT if not self.modem_ok else AgentStatus.NORMAL
            )
            setpoint, plan = self._formctrl(k, nav)
        applied = self.lowctrl.set_setpoint(setpoint, depth_target, emergency)
        self.formctrl.note_applied(applied)
        if self.status in (AgentStatus.NORMAL, AgentStatus.COMMUNICATION_FAULT):
            plan = broadcast_plan(plan, applied, depth_target)
            messages.append(Prediction(self.index, k, plan, self.knowledge.heard_vector()))
        if self.status == AgentStatus.ESCAPING:
            # the move it really makes (a glider's emergency ascent does not steer), sent after
            # LOWCTRL has said what that is
            move = tuple(float(x) for x in applied)
            messages.append(EscapeStatus(self.index, k, escape_clear, move))
        if self.loc is not None:
            messages.append(self.loc.measurement(k, self.index, sensed.readings, applied))
        fleet = nav[2] if nav[2] is not None else None
        return AgentOutput(setpoint, applied, depth_target, messages, events, fleet)

    # -- LOC, SURFACE, WANCOM -----------------------------------------------------------------
    def _localize(self, k: int, sensed: Sensed, messages: list[Message]):
        """(own pose, relative configurations, fleet poses or None) for FORMCTRL."""
        if self.loc is None:
            return sensed.pose, sensed.relative, None
        main = self.is_main_leader
        if self._was_main_leader and not main:
            self.loc.hand_over()
        self._was_main_leader = main
        self.loc.take_estimate(self.knowledge.estimate)
        main_index = self.assignment.get(self.tree.root, 0)
        estimate = self.loc.filter_step(
            k, self.knowledge, self._desired_distances(), main, main_index
        )
        if estimate is not None:
            messages.append(estimate)
            if self.loc.divergence():
                messages.append(EmergeOrder(self.index, k))
        q = self.loc.navigation(k, self.knowledge)
        own = q[self.index - 1]
        present = [j for j in range(1, self.n + 1) if j != self.index]
        rel = dict(zip(present, displacement(q[np.array(present, int) - 1], own), strict=True))
        return own, rel, q

    def _desired_distances(self) -> dict[tuple[int, int], float]:
        """(leader, follower) -> desired horizontal distance, for the divergence guard."""
        out = {}
        for v in range(1, self.n + 1):
            found = effective_leader(self.tree, self.assignment, v)
            if found and found[0] != VIRTUAL_LEADER and v not in self.knowledge.vehicle_faults:
                out[(found[0], v)] = float(np.hypot(*found[1][:2]))
        return out

    def _surface(self, k: int, readings: Readings, messages: list[Message]) -> float:
        if self.knowledge.emerge_orders:
            self.surface.order()
        last_fix = None if self.loc is None else self.loc.last_fix
        target = self.surface.depth_target(k, readings.depth_m, self.is_main_leader, last_fix)
        wan = self.config.wan
        at_surface = readings.depth_m <= self.config.at_surface_depth
        if wan is not None and self.is_main_leader and at_surface and readings.gps is not None:
            for task_id, task in wan.exchange(k, self.index, readings.gps):
                messages.append(
                    MissionUpdate(
                        self.index,
                        k,
                        k + TASK_LEAD_SAMPLES,
                        task_id,
                        task.v0_speed,
                        task.formation_scale,
                    )
                )
        return target

    def _apply_mission_updates(self, k: int) -> None:
        """TASK changes relayed by the main leader take effect at their sample on every agent."""
        for task_id in sorted(self.knowledge.mission_updates):
            upd = self.knowledge.mission_updates[task_id]
            if upd.effective_k == k and upd not in self.applied_updates:
                if upd.v0_speed is not None:
                    self.v0.change_speed(k, upd.v0_speed)
                if upd.formation_scale is not None:
                    self.tree = self.tree.scaled(upd.formation_scale)
                self.applied_updates.append(upd)

    # -- FTC ----------------------------------------------------------------------------------
    def _drops(self, k: int) -> list[DropEvent]:
        events = []
        for j in self.knowledge.escaped_clear:
            if j not in self.dropped:
                self.dropped.add(j)
                slot = slot_of(self.assignment, j)
                if slot is not None:
                    self.assignment[slot] = None
                events.append(DropEvent(k, j))
        return events

    def _in_fault(self) -> set[int]:
        return set(self.knowledge.vehicle_faults) | set(self.cfault.declared)

    def _ftc(self, k: int) -> list[FtcEvent]:
        """FTC: reassign every vehicle whose fault has lasted p samples, in vehicle order."""
        active = [v for v in range(1, self.n + 1) if v not in self.dropped]
        newly_silent = self.cfault.update(k, self.knowledge.heard, active)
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
    def _neighbours_xy(nav) -> np.ndarray:
        relative = nav[1]
        if not relative:
            return np.zeros((0, 2))
        return np.array([d[:2] for d in relative.values()])

    def _neighbours_ahead(self, k: int, nav) -> np.ndarray:
        """Where the others' plans put them after sample k, (x, y) in this vehicle's frame."""
        relative = nav[1]
        if not relative:
            return np.zeros((0, 2))
        # eq. (2) for each, from its configuration in this vehicle's frame, without its turn
        return np.array(
            [
                unicycle_step(d, self.knowledge.predicted_controls(j, k)[0])[:2]
                for j, d in relative.items()
            ]
        )

    def _formctrl(self, k: int, nav) -> tuple[np.ndarray, np.ndarray]:
        pose, relative = nav[0], nav[1]
        found = effective_leader(self.tree, self.assignment, self.index)
        if found is None:  # no slot: hold course at the slowest speed
            s = self.formctrl.settings
            u = np.clip(self.formctrl.u_last, s.lower, s.upper)
            return u, np.tile(u, (self.p, 1))
        leader, offset = found
        if leader == VIRTUAL_LEADER:
            d = displacement(self.v0.pose(k), pose)
            leader_plan = self.v0.controls(k, self.p)
        else:
            d = relative[leader]
            leader_plan = self.knowledge.predicted_controls(leader, k)
        others = sorted(relative)
        neighbours = np.array([relative[j] for j in others]).reshape(-1, 3)
        # only the nearest enter the collision constraint: fetching the plans of those alone
        # keeps a large fleet's cost per agent flat
        kept = nearest(neighbours, self.formctrl.settings.neighbours)
        others = [others[i] for i in kept]
        neighbours = neighbours[kept]
        plans = np.array([self.knowledge.predicted_controls(j, k) for j in others])
        delay = self.config.lan_delay
        trust = np.array([self.knowledge.prediction_is_fresh(j, k, delay) for j in others], float)
        return self.formctrl.step(
            leader,
            d,
            desired_displacement(offset),
            leader_plan,
            neighbours,
            plans.reshape(len(others), self.p, 3),
            trust,
        )
