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
from typing import NamedTuple

import numpy as np

from controllers.ndmpc import NdmpcProblem, NdmpcSettings, nearest
from uuvsim.agent.cfault import CommFaultDetector
from uuvsim.agent.escape import EscapeManoeuvre
from uuvsim.agent.formctrl import FormationController
from uuvsim.agent.ftc import DropEvent, FtcEvent, drop_escaped, faults_due, reconfigure
from uuvsim.agent.giveway import STILL, GiveWay, room_reference
from uuvsim.agent.knowledge import FleetKnowledge
from uuvsim.agent.loc import Localization
from uuvsim.agent.pace import FRESH_SAMPLES, FormationPace, along_track_lag
from uuvsim.agent.surface import SurfaceFunction
from uuvsim.agent.vfault import VehicleFaultDetector
from uuvsim.agent.wancom import Wancom
from uuvsim.formation import (
    VIRTUAL_LEADER,
    desired_displacement,
    effective_leader,
    slot_of,
)
from uuvsim.kinematics import displacement, unicycle_step
from uuvsim.network.lan import Modem
from uuvsim.network.messages import (
    EmergeOrder,
    EscapeStatus,
    FaultFlag,
    Message,
    MissionUpdate,
    Prediction,
)
from uuvsim.sensors import Readings
from uuvsim.supervisor.task import MissionPlan, apply_mission_update

#: Weight of the clearance from a neighbour's path when its plan is stale, relative to a fresh
#: one's (the "reachable" collision constraint)
STALE_WEIGHT = 0.3
STOPPED = 0.02  #: a neighbour whose last move was below this fraction of the top speed stands


class AgentStatus(IntEnum):
    """What an agent is doing, as logged (``fault_state``)."""

    NORMAL = 0
    COMMUNICATION_FAULT = 1
    VEHICLE_FAULT = 2
    ESCAPING = 3
    DROPPED = 4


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


class Navigation(NamedTuple):
    """What an agent navigates on in a sample (formation units).

    ``own`` is its pose (x, y, theta); ``relative`` maps each other vehicle to its configuration
    seen from this one (eq. 3); ``fleet`` is the (n, 3) poses of LOC's estimate, None on truth.
    """

    own: np.ndarray
    relative: dict
    fleet: np.ndarray | None


@dataclass
class Decision:
    """What an agent decided in sample ``k`` before LOWCTRL takes it on (:meth:`Agent.decide`).

    ``setpoint`` is FORMCTRL's or ESCAPE's control (normalised; zeros for a vehicle in fault or
    dropped) and ``plan`` the predicted controls it broadcasts; ``advice`` keeps FORMCTRL's own
    control when the setpoint has been replaced from outside.
    """

    k: int
    sensed: Sensed
    nav: Navigation
    events: list
    messages: list[Message]
    depth_target: float
    recoverable: bool
    setpoint: np.ndarray = field(default_factory=lambda: np.zeros(3))
    plan: np.ndarray | None = None
    advice: np.ndarray | None = None
    emergency: bool = False
    escape_clear: bool = False

    @property
    def under_formation_control(self) -> bool:
        """Whether FORMCTRL decided the setpoint (the vehicle is neither in fault nor escaping)."""
        return self.advice is not None

    def steer(self, setpoint: np.ndarray) -> None:
        """Replace FORMCTRL's setpoint by ``setpoint`` (normalised), held over the horizon.

        The broadcast plan becomes ``setpoint`` held for p samples, what the neighbours can
        expect of a controller whose plan is unknown; a setpoint equal to FORMCTRL's own keeps
        FORMCTRL's plan, so that FORMCTRL as the outside controller is the agent itself.
        """
        if not self.under_formation_control:
            raise ValueError("only a vehicle under formation control can be steered")
        setpoint = np.asarray(setpoint, float)
        if np.array_equal(setpoint, self.advice):
            return
        self.setpoint = setpoint.copy()
        self.plan = np.tile(self.setpoint, (len(self.plan), 1))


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
    tolerance: float = 0.1  #: the formation tolerance, formation units
    pace: FormationPace | None = None  #: V0 paced by the formation; None: its fixed schedule


class Agent:
    """The Agent module of vehicle ``index``.

    Parameters
    ----------
    index : int
        The vehicle's sequence number (1-based), also its priority for rule 2.
    n_vehicles : int
        Fleet size.
    mission : MissionPlan
        The Supervisor's briefing (TASK, sent by COM): the formation shape, the initial slot ->
        vehicle assignment and V0's path, of which the agent keeps its own copies.
    config : AgentConfig
        FORMCTRL's settings, the LAN delay, ESCAPE, the WAN.
    lowctrl : object
        The vehicle's LOWCTRL (``set_current``, ``set_setpoint``, ``tick``, ``health``,
        ``fault``).
    localization : Localization, optional
        LOC; None when the agent navigates on truth-level sensors.
    modem : Modem, optional
        The vehicle's acoustic modem, whose self-test tells a communication fault; None: a
        modem that never fails.
    surface : SurfaceFunction
        SURFACE / EMERGE.
    """

    def __init__(
        self,
        index: int,
        n_vehicles: int,
        mission: MissionPlan,
        config: AgentConfig,
        lowctrl,
        surface: SurfaceFunction,
        localization: Localization | None = None,
        modem: Modem | None = None,
    ):
        self.index = index
        self.n = n_vehicles
        self.tree = mission.tree
        self.assignment = dict(mission.assignment)
        self.v0 = copy.deepcopy(mission.virtual_leader)
        self.config = config
        self.p = config.mpc.horizon
        self.formctrl = FormationController(config.mpc, config.problems)
        mpc = config.mpc
        self.giveway = (
            GiveWay(config.tolerance, mpc.plan_clearances[-1][0], mpc.max_speed)
            if mpc.collision == "reachable"
            else None
        )
        self._error = 0.0  # the last formation error FORMCTRL saw, for GiveWay
        self._lag: float | None = None  # the last lag behind its slot, for V0's pace
        self._crowded = False
        self.lowctrl = lowctrl
        self.escape = EscapeManoeuvre(config.mpc, config.escape_clear_distance, config.escape_speed)
        self.loc = localization
        self.surface = surface
        self.wancom = Wancom(config.wan, config.at_surface_depth)
        self.knowledge = FleetKnowledge(n_vehicles, config.mpc.horizon)
        self.cfault = CommFaultDetector(index, config.mpc.horizon, config.lan_delay)
        self.vfault = VehicleFaultDetector()
        self.status = AgentStatus.NORMAL
        self.dropped: set[int] = set()
        self.modem = modem
        self.applied_updates: list[MissionUpdate] = []
        self._was_main_leader = False

    # -- LANCOM -------------------------------------------------------------------------------
    def receive(self, messages: list[Message]) -> None:
        """Take in what LANCOM delivered this sample (own broadcasts included)."""
        self.knowledge.absorb(messages)

    @property
    def _modem_ok(self) -> bool:
        return self.modem is None or self.modem.ok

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
        """Run the agent's functions for sample ``k``: :meth:`decide`, then :meth:`act`."""
        return self.act(self.decide(k, sensed))

    def decide(self, k: int, sensed: Sensed) -> Decision:
        """Steps (1)-(5) of sample ``k``: everything up to the setpoint LOWCTRL is to take on.

        An outside controller (:mod:`uuvsim.envs`) may replace the setpoint of a vehicle under
        formation control (:meth:`Decision.steer`) before :meth:`act` carries it out.
        """
        events: list[FtcEvent | DropEvent] = self._drops(k)
        healthy, recoverable = self.lowctrl.health()
        in_vehicle_fault = self.vfault.update(k, healthy, recoverable)
        events += self._ftc(k)
        self._apply_mission_updates(k)
        self._pace_v0(k)
        messages: list[Message] = []
        nav = self._localize(k, sensed, messages)
        depth_target = self._surface(k, sensed.readings, messages)
        decision = Decision(k, sensed, nav, events, messages, depth_target, recoverable)
        if self.index in self.dropped:
            self.status = AgentStatus.DROPPED
            decision.depth_target = 0.0  # it waits at the surface to be collected
        elif self._escaping():
            self.status = AgentStatus.ESCAPING
            decision.emergency = True
            decision.setpoint, decision.escape_clear = self.escape.step(
                self._neighbours_xy(nav), self.formctrl.u_last, self._neighbours_ahead(k, nav)
            )
        elif in_vehicle_fault:
            self.status = AgentStatus.VEHICLE_FAULT
            self.formctrl.forget_plan()
        else:
            self.status = (
                AgentStatus.COMMUNICATION_FAULT if not self._modem_ok else AgentStatus.NORMAL
            )
            decision.setpoint, decision.plan = self._formctrl(k, nav)
            decision.advice = decision.setpoint
        return decision

    def act(self, decision: Decision) -> AgentOutput:
        """Step (6): hand the decided setpoint and depth to LOWCTRL and say what was done."""
        k, nav, messages = decision.k, decision.nav, decision.messages
        setpoint, plan = decision.setpoint, decision.plan
        if self.loc is not None:
            # the drift LOC estimated from the fleet's GPS fixes, for course tracking
            self.lowctrl.set_current(self.loc.nav_drift)
        applied = self.lowctrl.set_setpoint(setpoint, decision.depth_target, decision.emergency)
        self.formctrl.note_applied(applied)
        if self.giveway is not None:
            flying = self.status in (AgentStatus.NORMAL, AgentStatus.COMMUNICATION_FAULT)
            self.giveway.note(applied, self._error if flying else 0.0, self._crowded)
        if self.status == AgentStatus.VEHICLE_FAULT:
            # where it is and the movement it makes (stopped, or a glider gliding on)
            pose, move = tuple(float(x) for x in nav.own), tuple(float(x) for x in applied)
            recoverable = decision.recoverable
            messages.append(FaultFlag(self.index, k, self.vfault.since, recoverable, pose, move))
        if self.status in (AgentStatus.NORMAL, AgentStatus.COMMUNICATION_FAULT):
            plan = broadcast_plan(plan, applied, decision.depth_target)
            messages.append(self._prediction(k, plan))
        if self.status == AgentStatus.ESCAPING:
            # the move it really makes (a glider's emergency ascent does not steer), sent after
            # LOWCTRL has said what that is
            move = tuple(float(x) for x in applied)
            messages.append(EscapeStatus(self.index, k, decision.escape_clear, move))
        if self.loc is not None:
            messages.append(self.loc.measurement(k, self.index, decision.sensed.readings, applied))
        fleet = nav.fleet
        depth = decision.depth_target
        return AgentOutput(setpoint, applied, depth, messages, decision.events, fleet)

    def _prediction(self, k: int, plan: np.ndarray) -> Prediction:
        heard = self.knowledge.heard_vector()
        if self.config.pace is None:
            return Prediction(self.index, k, plan, heard)
        v0 = self.v0.state(k) if self.is_main_leader else None
        return Prediction(self.index, k, plan, heard, lag=self._lag, v0=v0)

    # -- V0's pace ----------------------------------------------------------------------------
    def _pace_v0(self, k: int) -> None:
        """Paced V0: the main leader sets its rate from the lags heard, the others adopt its V0."""
        pace = self.config.pace
        if pace is None:
            return
        if self.is_main_leader:
            fresh = [
                msg.lag
                for j, msg in self.knowledge.plans.items()
                if msg.lag is not None
                and k - msg.k <= FRESH_SAMPLES
                and j not in self.knowledge.vehicle_faults
                and slot_of(self.assignment, j) is not None
            ]
            self.v0.pace(k, pace.rate(fresh))
            return
        main = self.assignment.get(self.tree.root)
        msg = self.knowledge.plans.get(main) if main is not None else None
        if msg is not None and msg.v0 is not None and msg.k < k:
            self.v0.adopt(msg.k, msg.v0, k)

    # -- LOC, SURFACE, WANCOM -----------------------------------------------------------------
    def _localize(self, k: int, sensed: Sensed, messages: list[Message]) -> Navigation:
        """What the agent navigates on this sample, for FORMCTRL."""
        if self.loc is None:
            return Navigation(sensed.pose, sensed.relative, None)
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
        return Navigation(own, rel, q)

    def _desired_distances(self) -> dict[tuple[int, int], float]:
        """(leader, follower) -> desired horizontal distance, for the divergence guard."""
        out = {}
        for v in range(1, self.n + 1):
            found = effective_leader(self.tree, self.assignment, v)
            if found and found[0] != VIRTUAL_LEADER and v not in self.knowledge.vehicle_faults:
                out[(found[0], v)] = float(np.hypot(*found[1][:2]))
        return out

    def _surface(self, k: int, readings: Readings, messages: list[Message]) -> float:
        """SURFACE's depth target for this sample; WANCOM's exchange when at the surface."""
        if self.knowledge.emerge_orders:
            self.surface.order()
        last_fix = None if self.loc is None else self.loc.last_fix
        target = self.surface.depth_target(k, readings.depth_m, self.is_main_leader, last_fix)
        if self.is_main_leader:
            messages.extend(self.wancom.exchange(k, self.index, readings))
        return target

    def _apply_mission_updates(self, k: int) -> None:
        """TASK changes relayed by the main leader take effect at their sample on every agent."""
        for task_id in sorted(self.knowledge.mission_updates):
            upd = self.knowledge.mission_updates[task_id]
            if upd.effective_k == k and upd not in self.applied_updates:
                self.tree = apply_mission_update(upd, k, self.v0, self.tree)
                self.applied_updates.append(upd)

    # -- FTC ----------------------------------------------------------------------------------
    def _drops(self, k: int) -> list[DropEvent]:
        """Drop from the graph the escaped vehicles now clear of everyone."""
        self.assignment, events = drop_escaped(
            k, self.assignment, self.knowledge.escaped_clear, self.dropped
        )
        return events

    def _in_fault(self) -> set[int]:
        return set(self.knowledge.vehicle_faults) | set(self.cfault.declared)

    def _ftc(self, k: int) -> list[FtcEvent]:
        """FTC: reassign every vehicle whose fault has lasted p samples, in vehicle order."""
        active = [v for v in range(1, self.n + 1) if v not in self.dropped]
        newly_silent = self.cfault.update(k, self.knowledge.heard, active)
        due = faults_due(k, newly_silent, self.knowledge.vehicle_faults, self.p)
        self.assignment, events = reconfigure(k, self.tree, self.assignment, due, self._in_fault())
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
        relative = nav.relative
        if not relative:
            return np.zeros((0, 2))
        return np.array([d[:2] for d in relative.values()])

    def _neighbours_ahead(self, k: int, nav) -> np.ndarray:
        """Where the others' plans put them after sample k, (x, y) in this vehicle's frame."""
        relative = nav.relative
        if not relative:
            return np.zeros((0, 2))
        # eq. (2) for each, from its configuration in this vehicle's frame, without its turn
        return np.array(
            [
                unicycle_step(d, self.knowledge.predicted_controls(j, k)[0])[:2]
                for j, d in relative.items()
            ]
        )

    def _give_way(self, k, d, d_ref, others, neighbours) -> np.ndarray:
        """The desired displacement for FORMCTRL: the slot's, or a point to make room at."""
        gw = self.giveway
        dist = np.hypot(neighbours[:, 0], neighbours[:, 1]) if len(neighbours) else np.zeros(0)
        near = np.flatnonzero(dist < gw.comfort)
        self._crowded = bool(len(near))
        own = self._rank(self.index)

        def held(j: int) -> bool:
            last, _ = self.knowledge.last_control(j, k)
            rank = self._rank(j)
            if last is None or rank is None or own is None or j in self.knowledge.vehicle_faults:
                return False
            return rank > own and np.hypot(last[0], last[1]) < STILL * gw.top_speed

        lower_held = any(held(others[i]) for i in near)
        target = gw.room(neighbours[near, :2], lower_held, d[:2] - d_ref[:2])
        self.formctrl.stats.deadlock_breaks = gw.breaks
        return d_ref if target is None else room_reference(d, target)

    def _predicted_path(self, vehicle: int, k: int) -> np.ndarray:
        """A neighbour's predicted controls over the horizon, for the collision constraints.

        Its broadcast plan; with the "reachable" constraint, a vehicle that stood still last
        sample is taken to stay still (a plan that says it will move may be one it cannot
        carry out: a vehicle that is itself held up).
        """
        plan = self.knowledge.predicted_controls(vehicle, k)
        settings = self.formctrl.settings
        if settings.collision == "reachable":
            last, _ = self.knowledge.last_control(vehicle, k)
            if last is not None and abs(last[0]) + abs(last[1]) <= STOPPED * settings.max_speed:
                return np.zeros_like(plan)
        return plan

    def _neighbour_terms(self, k: int, others: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """Per neighbour: the weight of its predicted path beyond the first move, and its moves.

        With (22) as printed, 1 for a fresh plan and 0 for a stale one, and every move the
        bounds allow. With the "reachable" constraint, the ranges of their next moves (none for
        a neighbour that gives way to this vehicle: it keeps clear of all this one does), and
        a neighbour that gives way is not planned round: it plans round this one (prioritised
        planning: of two vehicles the lower-ranked keeps clear of the other's path, the other
        only of where it is). A stale plan is planned round, lightly: its path is a guess, but
        ignoring it lets a plan run into a silent vehicle faster than it can brake.
        """
        settings = self.formctrl.settings
        fresh = np.array(
            [self.knowledge.prediction_is_fresh(j, k, self.config.lan_delay) for j in others],
            float,
        )
        if settings.collision != "reachable":
            return fresh, np.tile(np.stack(settings.next_move_range(None, 1)), (len(others), 1, 1))
        trust = np.where(fresh > 0, 1.0, STALE_WEIGHT)
        moves = []
        for i, j in enumerate(others):
            if fresh[i] and self._gives_way(j):
                trust[i] = 0.0
                moves.append(np.zeros((2, 3)))
            else:
                moves.append(np.stack(settings.next_move_range(*self.knowledge.last_control(j, k))))
        return trust, np.array(moves).reshape(len(others), 2, 3)

    def _rank(self, vehicle: int) -> tuple[int, int] | None:
        """Who gives way to whom: the vehicle nearer the root, then the smaller number, has way."""
        slot = slot_of(self.assignment, vehicle)
        return None if slot is None else (self.tree.level(slot), vehicle)

    def _gives_way(self, vehicle: int) -> bool:
        """Whether ``vehicle`` gives way to this one: it keeps clear of all this one can do.

        A healthy vehicle flying formation, with a fresh plan, of lower rank; every agent ranks
        the fleet alike (the same tree and assignment), so of two vehicles exactly one gives
        way. This one then need only keep clear of where that vehicle is (as (22) does), not of
        all it could do, which would hold both still when they are close.
        """
        if vehicle in self.knowledge.vehicle_faults or vehicle in self.knowledge.escaping:
            return False

        own, other = self._rank(self.index), self._rank(vehicle)
        return own is not None and other is not None and other > own

    def _formctrl(self, k: int, nav) -> tuple[np.ndarray, np.ndarray]:
        pose, relative = nav.own, nav.relative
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
        d_ref = desired_displacement(offset)
        self._error = float(np.hypot(*(d[:2] - d_ref[:2])))
        self._lag = along_track_lag(d, d_ref)
        if self.giveway is not None:
            d_ref = self._give_way(k, d, d_ref, others, neighbours)
        # only the nearest enter the collision constraint: fetching the plans of those alone
        # keeps a large fleet's cost per agent flat
        kept = nearest(neighbours, self.formctrl.settings.neighbours)
        others = [others[i] for i in kept]
        neighbours = neighbours[kept]
        plans = np.array([self._predicted_path(j, k) for j in others])
        trust, moves = self._neighbour_terms(k, others)
        return self.formctrl.step(
            leader,
            d,
            d_ref,
            leader_plan,
            neighbours,
            plans.reshape(len(others), self.p, 3),
            trust,
            moves.reshape(len(others), 2, 3),
        )
