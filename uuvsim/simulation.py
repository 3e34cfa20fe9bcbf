"""The mission loop: one clock, every function at its sample time, deterministic.

Per formation sample k (length Ts): the fault injector sets the vehicles' faults; LANCOM delivers
what has arrived; every agent runs its functions on its own sensors and messages and hands a
setpoint to its LOWCTRL; then LOWCTRL runs at its own, smaller sample time (Ts / ticks) against
the plant, which may step its physics faster still. The simulator (not the agents) records truth
for the log.
"""

from __future__ import annotations

import contextlib
import copy
import logging
import signal
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from uuvsim.agent.formctrl import ndmpc_problems
from uuvsim.agent.loc import Localization, aekf_settings
from uuvsim.agent.lowctrl import KinematicLowctrl
from uuvsim.agent.module import (
    Agent,
    AgentConfig,
    AgentStatus,
    Decision,
    DropEvent,
    FtcEvent,
    Sensed,
)
from uuvsim.agent.pace import FormationPace
from uuvsim.agent.surface import SurfaceFunction
from uuvsim.errors import SimulationError
from uuvsim.estimation import relative_nees
from uuvsim.estimation.drift import SurfaceDrift
from uuvsim.faults import FaultInjector
from uuvsim.formation import VIRTUAL_LEADER, desired_displacement, effective_leader, slot_of
from uuvsim.kinematics import displacement
from uuvsim.network.acoustic import AcousticChannel, AcousticModem, IdealChannel
from uuvsim.network.lan import Lan
from uuvsim.network.wan import Wan
from uuvsim.output.record import FleetSample, FunctionCounters, RunRecord
from uuvsim.plant.currents import CurrentField
from uuvsim.plant.kinematic import KinematicPlant
from uuvsim.sensors import PerfectSensors, VehicleSensors
from uuvsim.supervisor.mission import VirtualLeader
from uuvsim.supervisor.task import MissionPlan, Supervisor, apply_mission_update
from uuvsim.units import FormationUnits

log = logging.getLogger(__name__)


@dataclass
class Reconfiguration:
    """A reconfiguration as the fleet agreed on it."""

    k: int
    vehicle: int
    kind: str
    assignment: dict[int, int | None]
    agreed: bool


@dataclass
class SampleDecisions:
    """Sample ``k`` half done (:meth:`Simulation.decide`): the truth, what was sensed, decided."""

    k: int
    q: np.ndarray  #: true poses (formation units)
    depths: np.ndarray  #: true depths [m]
    readings: list
    decisions: list[Decision]  #: one per agent, in vehicle order


@dataclass
class RunResult:
    """Everything a run produced, for metrics, logs and plots."""

    scenario: object
    plan: MissionPlan
    record: RunRecord
    reconfigurations: list[Reconfiguration]
    drops: list[DropEvent]
    injector: FaultInjector
    agents: list[Agent]
    lan: Lan
    units: FormationUnits
    wall_s: float
    interrupted: str | None = None
    wan: Wan | None = None
    events: list[dict] = field(default_factory=list)


def build_plant(scenario, units: FormationUnits):
    """The scenario's plant and one LOWCTRL per vehicle, with LOWCTRL's sample time [s]."""
    sc = scenario
    initial = np.array([v.initial for v in sc.vehicles], float)
    if sc.plant.kind == "mujoco":
        from uuvsim.plant.mujoco_fleet import build_mujoco

        return build_mujoco(sc, units)
    current = None
    if sc.current is not None:
        origin = (sc.mission.origin.lat, sc.mission.origin.lon)
        current = CurrentField.from_config(
            sc.current, sc.source, origin=origin, epoch=sc.mission.epoch()
        )
    plant = KinematicPlant(sc.vehicle_names, units.pose_to_si(initial), cruise_depths(sc), current)
    lowctrl = [
        KinematicLowctrl(units, plant, i, sc.plant.vertical_speed_m_s)
        for i in range(len(sc.vehicles))
    ]
    return plant, lowctrl, units.sample_s


def cruise_depths(scenario) -> np.ndarray:
    """Each vehicle's cruise depth [m]: its own, or the plant's."""
    default = scenario.plant.cruise_depth_m
    return np.array([default if v.depth_m is None else v.depth_m for v in scenario.vehicles])


def build_lan(scenario, units: FormationUnits) -> Lan:
    """LANCOM over the scenario's channel (ideal or acoustic)."""
    c = scenario.lan
    n = len(scenario.vehicles)
    if c.kind == "acoustic":
        modem = AcousticModem(
            c.bit_rate_bps,
            c.packet_overhead_s,
            c.sound_speed_m_s,
            c.loss_probability,
            c.loss_range_m,
            c.loss_exponent,
        )
        channel = AcousticChannel(modem, n, units.sample_s, scenario.seed + c.seed_offset)
    else:
        channel = IdealChannel(c.delay_samples)
    return Lan(n, channel, c.bytes_per_float)


class _InterruptFlag:
    """Ctrl-C ends the run at the end of the current sample, with a valid partial log.

    CasADi polls for pending signals inside its calls and would swallow a KeyboardInterrupt as a
    failed solve; a handler that only sets a flag lets the sample finish and the run stop cleanly.
    A second Ctrl-C interrupts at once.
    """

    def __init__(self):
        self.requested = False
        self._previous = None
        if threading.current_thread() is threading.main_thread():
            with contextlib.suppress(ValueError):
                self._previous = signal.signal(signal.SIGINT, self._handle)

    def _handle(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def restore(self) -> None:
        """Put the previous SIGINT handler back."""
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
            self._previous = None


class Simulation:
    """A scenario set up to run: Supervisor, agents, LAN, WAN, plant, sensors, fault injector.

    Parameters
    ----------
    scenario : uuvsim.scenario.Scenario
        The validated scenario.
    problems : tuple, optional
        The ND-MPC problems of an earlier Simulation of the same ``mpc`` settings
        (:attr:`problems`), to save building them again; each is cleared of what its earlier
        solves left (qpOASES' hot start), so the run is the one new problems would give.
    """

    def __init__(self, scenario, problems: tuple | None = None):
        self.scenario = sc = scenario
        self.units = units = FormationUnits(sc.mission.length_unit, sc.mission.sample_time)
        self.plan = Supervisor(sc).task()
        n = len(sc.vehicles)
        self.names = sc.vehicle_names
        self.plant, lowctrls, lowctrl_dt = build_plant(sc, units)
        self.fleet_lowctrl = None  # every glider's LOWCTRL sample in one call (the hot loop)
        self.ticks = max(1, int(round(units.sample_s / lowctrl_dt)))
        self.lowctrl_dt = units.sample_s / self.ticks
        self.lan = build_lan(sc, units)
        self.wan = Wan(list(sc.tasks))
        self.perfect = PerfectSensors() if sc.localization.filter == "truth" else None
        self.sensors = [
            VehicleSensors(sc.sensors, units.length_m, [sc.seed, 7, i], sc.mission.sample_time)
            for i in range(n)
        ]
        self.injector = FaultInjector.from_scenario(sc)
        mpc = self.plan.mpc
        for problem in problems or ():
            if problem is not None:
                problem.clear_memory()  # a reused problem solves as a new one would
        config = AgentConfig(
            mpc=mpc,
            lan_delay=sc.lan.delay_samples if sc.lan.kind == "ideal" else 1,
            problems=problems or ndmpc_problems(mpc),  # built once, shared by the agents
            escape_clear_distance=sc.escape.clear_distance,
            escape_speed=sc.escape.speed,
            wan=self.wan,
            at_surface_depth=sc.sensors.gps_depth_m,
            tolerance=sc.formation.tolerance,
            pace=self._pace(mpc),
        )
        self.problems = config.problems
        briefing = self._launch_fixes()
        self.agents = [
            Agent(
                index=i + 1,
                n_vehicles=n,
                mission=self.plan,
                config=config,
                lowctrl=lowctrls[i],
                surface=SurfaceFunction(
                    float(cruise_depths(sc)[i]),
                    sc.surface.emerge_interval,
                    sc.surface.surface_samples,
                    sc.sensors.gps_depth_m,
                ),
                localization=self._localization(i + 1, briefing),
                modem=self.lan.modem(i + 1),
            )
            for i in range(n)
        ]
        # the fleet's agreed view, for logs and truth-side errors
        self.assignment = dict(self.plan.assignment)
        self.tree = self.plan.tree
        self.v0 = copy.deepcopy(self.plan.virtual_leader)
        self._v0_keeper = self.plan.assignment.get(self.tree.root) or 1
        self._lowctrl_fleet()  # built now, so compiled in set-up

    def _pace(self, mpc) -> FormationPace | None:
        """V0's pace law, when the mission asks for V0 paced by the formation."""
        v0 = self.scenario.mission.v0
        if v0.pace == "fixed":
            return None
        tolerance = self.scenario.formation.tolerance
        return FormationPace.for_fleet(
            tolerance, v0.wait_lag, v0.slowest, mpc.v_min, mpc.v_max, v0.speed
        )

    @property
    def flown_v0(self) -> VirtualLeader:
        """V0 as the fleet flies it: the main leader's copy when V0 is paced, else the plan's."""
        if self.agents[0].config.pace is None:
            return self.v0
        main = self.assignment.get(self.tree.root)
        if main is not None:
            self._v0_keeper = main
        return self.agents[self._v0_keeper - 1].v0

    def _launch_fixes(self) -> np.ndarray:
        """The GPS fixes of the whole fleet at the surface before the dive (COM's briefing)."""
        sc = self.scenario
        rng = np.random.default_rng([sc.seed, 11])
        q = np.array([v.initial for v in sc.vehicles], float)
        sigma = sc.localization.initial_sigma_m / self.units.length_m
        q[:, :2] += sigma * rng.standard_normal((len(q), 2))
        return q

    def _localization(self, index: int, briefing: np.ndarray) -> Localization | None:
        sc = self.scenario
        mode = sc.localization.filter
        if mode == "truth":
            return None
        settings = aekf_settings(
            sc.localization,
            sc.sensors,
            self.units.length_m,
            adaptive=mode == "aekf",
            sample_time_s=sc.mission.sample_time,
        )
        return Localization(
            index,
            len(sc.vehicles),
            settings,
            briefing,
            sc.localization.initial_sigma_m / self.units.length_m,
            guard_threshold=sc.localization.guard_threshold,
            guard_samples=sc.localization.guard_samples,
            drift=SurfaceDrift() if sc.localization.current_from_fixes else None,
        )

    def formation_errors(self, k: int, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """True formation error and leader of every vehicle under the agreed assignment."""
        n = len(self.names)
        err, lead = np.full(n, np.nan), np.full(n, -1)
        for i in range(n):
            found = effective_leader(self.tree, self.assignment, i + 1)
            if found is None:
                continue
            leader, offset = found
            ql = self.flown_v0.pose(k) if leader == VIRTUAL_LEADER else q[leader - 1]
            d = displacement(ql, q[i])
            err[i] = np.linalg.norm(d[:2] - desired_displacement(offset)[:2])
            lead[i] = leader
        return err, lead

    def run(self, progress=None, on_tick=None) -> RunResult:
        """Run the mission to its end (or until interrupted), returning what it produced.

        Parameters
        ----------
        progress : callable, optional
            Called with k after each formation sample.
        on_tick : callable, optional
            Called as ``on_tick(sim, k, t)`` after each LOWCTRL tick (for live rendering).
        """
        self.start()
        interrupted = None
        stop = _InterruptFlag()
        try:
            for k in range(self.scenario.mission.samples):
                self.conclude(self.decide(k))
                self.fly_sample(k, on_tick)
                self.end_sample(k)
                if progress is not None:
                    progress(k)
                if stop.requested:
                    raise KeyboardInterrupt
        except KeyboardInterrupt:
            interrupted = "interrupted by the user"
        except SimulationError as err:
            interrupted = str(err)
            raise
        finally:
            stop.restore()
            self.finish(interrupted)
        return self._result

    # -- the mission one step at a time (run() above; uuvsim.envs steps it from outside) ------
    def start(self) -> None:
        """Open the run's record: sample 0 is next."""
        self.record = RunRecord(self.names, self.scenario.mission.samples)  # hooks read it
        self._reconfigs: list[Reconfiguration] = []
        self._drops: list[DropEvent] = []
        self._touching = np.zeros(len(self.names), bool)  # vehicles on the seabed
        self._lowctrl_fleet()
        self._t0 = time.perf_counter()

    def decide(self, k: int) -> SampleDecisions:
        """The first half of sample ``k``: faults, LANCOM, the sensors, and every agent's decision.

        Each agent has run its functions up to the setpoint it will hand LOWCTRL
        (:meth:`uuvsim.agent.module.Agent.decide`); :meth:`conclude` carries them out.
        """
        n = len(self.names)
        self.injector.apply(k, [a.lowctrl for a in self.agents], self.lan, self.plant)
        q = self._truth(k)
        depths = self.plant.depths()
        self.lan.positions = self.units.pose_to_si(q)[:, :2]
        for agent in self.agents:
            agent.receive(self.lan.deliver(k, agent.index))
        # everyone is sensed, dropped vehicles too: waiting to be collected, they are still
        # there to be avoided
        present = list(range(n))
        track = self.plant.water_track()  # the movement of k-1 -> k, NaN at k = 0
        self.plant.reset_water_track()
        heard = self.lan.transmitting()
        readings, decisions = [], []
        for agent in self.agents:
            i = agent.index - 1
            readings.append(
                self.sensors[i].read(i, q, depths, agent.range_target(), track[i], heard=heard)
            )
            sensed = Sensed(readings[-1])
            if self.perfect is not None:
                sensed.pose = q[i].copy()
                sensed.relative = self.perfect.relative(i, q, present)
            decisions.append(agent.decide(k, sensed))
        return SampleDecisions(k, q, depths, readings, decisions)

    def conclude(self, sample: SampleDecisions) -> None:
        """The second half of sample ``k``: the agents act, LANCOM sends, FTC agrees, log."""
        sc, k, q, n = self.scenario, sample.k, sample.q, len(self.names)
        outputs = []
        for agent, decision in zip(self.agents, sample.decisions, strict=True):
            out = agent.act(decision)
            if not np.all(np.isfinite(out.applied)):
                raise SimulationError(
                    f"{sc.source}: sample {k}: {self.names[agent.index - 1]} computed a non-finite "
                    f"control {out.applied}; run stopped"
                )
            outputs.append(out)
            self.lan.send(k, agent.index, out.messages)
        self._agree(k, outputs, self._reconfigs, self._drops)
        self._mirror_mission_updates(k)
        err, lead = self.formation_errors(k, q)
        estimate, nees, nees_dim = self._localization_record(q, lead)
        fleet = FleetSample(
            q=q,
            u=[o.applied for o in outputs],
            setpoint=[o.setpoint for o in outputs],
            slot=[slot_of(self.assignment, i + 1) or 0 for i in range(n)],
            leader=lead,
            error=err,
            fault_state=[int(a.status) for a in self.agents],
            injected=self._injected(k),
            depth=sample.depths,
            estimate=estimate,
            nees=nees,
            nees_dim=nees_dim,
        )
        self.record.add(k, fleet)
        self.record.add_readings(k, sample.readings)
        if getattr(self.plant, "ocean", None) is not None:
            water = [self.plant.water_at(i) for i in range(n)]
            self.record.add_water(k, [w[0] for w in water], [w[1] for w in water])
        self._journal(k)
        v0 = self.flown_v0
        self.record.v0[k], self.record.v0_delay[k] = v0.pose(k), v0.delay(k)

    def lowctrl_commands(self) -> np.ndarray:
        """Every vehicle's LOWCTRL command for the coming tick, shape (n, plant commands)."""
        fleet = self.fleet_lowctrl  # checked against the agents' LOWCTRLs once, in start()
        if fleet is not None:
            return fleet.tick(self.lowctrl_dt)
        return np.array([a.lowctrl.tick(self.lowctrl_dt) for a in self.agents], float)

    def advance_tick(self, commands: np.ndarray) -> None:
        """Hold ``commands`` (one row per vehicle) and advance the plant by one LOWCTRL tick."""
        if self.fleet_lowctrl is not None:
            self.plant.set_commands(commands)
        else:
            for i, command in enumerate(commands):
                self.plant.set_command(i, command)
        self.plant.advance(self.lowctrl_dt)

    def end_sample(self, k: int) -> None:
        """Close sample ``k`` once its ticks have flown (LANCOM's end of sample).

        A vehicle found touching the seabed now, and not at the sample before, struck it.
        """
        self.lan.end_sample(k)
        on_the_bottom = getattr(self.plant, "on_the_bottom", None)
        if on_the_bottom is not None:
            touching = on_the_bottom()
            for i in np.flatnonzero(touching & ~self._touching):
                self.record.bottom_strikes.append((k, int(i)))
            self._touching = touching

    def finish(self, interrupted: str | None = None) -> RunResult:
        """What the run produced so far (:attr:`partial_result`), with why it stopped early."""
        self.record.counters = self._counters()
        self._result = RunResult(
            self.scenario,
            self.plan,
            self.record,
            self._reconfigs,
            self._drops,
            self.injector,
            self.agents,
            self.lan,
            self.units,
            time.perf_counter() - self._t0,
            interrupted,
            self.wan,
        )
        return self._result

    def fly_sample(self, k: int, on_tick=None) -> None:
        """The LOWCTRL ticks of sample ``k`` and the plant's physics between them."""
        fleet_lowctrl = self.fleet_lowctrl
        try:
            # in one compiled call where the plant can fly them so (the same flight); a live
            # view needs every tick in Python
            flown = (
                on_tick is None
                and fleet_lowctrl is not None
                and fleet_lowctrl.fly(self.ticks, self.lowctrl_dt)
            )
            for _ in range(0 if flown else self.ticks):
                self.advance_tick(self.lowctrl_commands())
                if on_tick is not None:
                    on_tick(self, k, self.plant.time)
        except ValueError as err:  # the plant refused a LOWCTRL command that is not finite
            raise SimulationError(
                f"{self.scenario.source}: sample {k}: LOWCTRL {err}; run stopped"
            ) from None

    def _lowctrl_fleet(self):
        """The fleet tick of the agents' LOWCTRLs, or None to tick them one by one.

        Rebuilt if an agent's LOWCTRL has been replaced since set-up; None unless every one is
        a glider's on this plant.
        """
        if self.scenario.plant.kind != "mujoco":
            return None
        lowctrls = [a.lowctrl for a in self.agents]
        if self.fleet_lowctrl is not None and self.fleet_lowctrl.drives(lowctrls):
            return self.fleet_lowctrl
        from controllers.lowctrl import FleetLowctrl, GliderLowctrl

        gliders = all(isinstance(c, GliderLowctrl) and c.plant is self.plant for c in lowctrls)
        self.fleet_lowctrl = FleetLowctrl(lowctrls) if gliders and lowctrls else None
        return self.fleet_lowctrl

    def _truth(self, k: int) -> np.ndarray:
        q = self.units.pose_from_si(self.plant.poses())
        if not np.all(np.isfinite(q)):
            bad = self.names[int(np.where(~np.isfinite(q).all(axis=1))[0][0])]
            raise SimulationError(
                f"{self.scenario.source}: sample {k}: the pose of {bad} is not finite "
                "(the plant diverged); run stopped, partial log written"
            )
        return q

    def _injected(self, k: int) -> list[int]:
        code = {"communication": 1, "vehicle": 2}
        return [code.get(self.injector.truth_state(i + 1, k), 0) for i in range(len(self.names))]

    def _flown_estimate(self) -> int | None:
        """The (0-based) agent whose LOC estimate the fleet navigates on: the main leader's."""
        for i, agent in enumerate(self.agents):
            if agent.loc is not None and agent.loc.prior is not None and agent.is_main_leader:
                return i
        return None

    def _localization_record(self, q: np.ndarray, lead: np.ndarray):
        """The main leader's estimate q_{k|k-1} and the NEES of its leader-follower offsets."""
        main = self._flown_estimate()
        if main is None:
            return None, np.nan, 0
        x, cov = self.agents[main].loc.prior
        pairs = [(int(lead[i]) - 1, i) for i in range(len(lead)) if lead[i] > 0]
        score = relative_nees(x, q.ravel(), cov, pairs) if pairs else np.nan
        return x.reshape(len(self.names), 3).copy(), score, 3 * len(pairs)

    def _journal(self, k: int) -> None:
        """Log what every LOC filter took from the LAN at k (for the exact offline replay)."""
        located = [(i, a.loc) for i, a in enumerate(self.agents) if a.loc is not None]
        if not located:
            return
        steps = {i: loc.inputs for i, loc in located if loc.inputs and loc.inputs.k == k}
        self.record.add_filter_inputs(k, steps, self._flown_estimate())

    def _mirror_mission_updates(self, k: int) -> None:
        """Follow the TASK changes the agents applied, for the truth-side formation error."""
        applied = {u.task_id: u for a in self.agents for u in a.applied_updates}
        for upd in applied.values():
            if upd.effective_k == k:
                self.tree = apply_mission_update(upd, k, self.v0, self.tree)

    def _counters(self) -> FunctionCounters:
        """A copy of what each function counted, for the record (metrics read it there)."""
        locs = [a.loc for a in self.agents]
        return FunctionCounters(
            formctrl=[copy.deepcopy(a.formctrl.stats) for a in self.agents],
            emersions=[a.surface.emersions for a in self.agents],
            gps_fixes=[None if loc is None else loc.gps_fixes for loc in locs],
            guard_fired=[None if loc is None else loc.guard_fired for loc in locs],
            lan=copy.deepcopy(self.lan.stats),
            lan_capacity=self.lan.channel.capacity_bytes_per_sample(),
            wan_contacts=len(self.wan.position_reports) if self.wan else 0,
            tasks_delivered=dict(self.wan.delivered) if self.wan else {},
        )

    @property
    def partial_result(self) -> RunResult | None:
        """What the last run produced, even if it stopped with an error."""
        return getattr(self, "_result", None)

    def _agree(self, k, outputs, reconfigs, drops) -> None:
        """Collect FTC decisions; every agent must have reached the same one."""
        by_agent = [
            [e for e in o.events if isinstance(e, FtcEvent)]
            for o, a in zip(outputs, self.agents, strict=True)
            if a.status != AgentStatus.DROPPED
        ]
        reference = max(by_agent, key=len) if by_agent else []
        agreed = all(events == reference for events in by_agent)
        for ev in reference:
            self.assignment = dict(ev.assignment)
            reconfigs.append(
                Reconfiguration(ev.k, ev.vehicle, ev.kind, dict(ev.assignment), agreed)
            )
            log.info("k=%d: FTC reassigned V%d (%s fault)", k, ev.vehicle, ev.kind)
        for o in outputs:
            for ev in o.events:
                if isinstance(ev, DropEvent) and all(d.vehicle != ev.vehicle for d in drops):
                    drops.append(ev)
                    slot = slot_of(self.assignment, ev.vehicle)
                    if slot is not None:
                        self.assignment[slot] = None
