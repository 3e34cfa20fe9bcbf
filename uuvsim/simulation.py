"""The mission loop: one clock, every function at its sample time, deterministic.

Per formation sample k: the fault injector sets the vehicles' faults; LANCOM delivers what was
sent at k - tau; every agent runs its functions on its own sensors and messages; LOWCTRL commands
the plant; the plant advances Ts. The simulator (not the agents) records truth for the log.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass, field

import numpy as np

from uuvsim.agent.escape import EscapeManoeuvre
from uuvsim.agent.lowctrl import KinematicLowLevelController
from uuvsim.agent.module import Agent, AgentStatus, DropEvent, FtcEvent
from uuvsim.errors import SimulationError
from uuvsim.faults import FaultInjector
from uuvsim.formation import VIRTUAL_LEADER, desired_displacement, effective_leader, slot_of
from uuvsim.kinematics import displacement
from uuvsim.lan import Lan
from uuvsim.plant.kinematic import KinematicPlant
from uuvsim.record import RunRecord
from uuvsim.sensors import PerfectSensors
from uuvsim.supervisor import MissionPlan, Supervisor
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
    events: list[dict] = field(default_factory=list)


class Simulation:
    """A scenario set up to run: Supervisor, agents, LAN, plant, sensors and fault injector.

    Parameters
    ----------
    scenario : uuvsim.scenario.Scenario
        The validated scenario.
    """

    def __init__(self, scenario):
        self.scenario = sc = scenario
        self.units = FormationUnits(sc.mission.length_unit, sc.mission.sample_time)
        self.plan = Supervisor(sc).task()
        n = len(sc.vehicles)
        self.names = sc.vehicle_names
        initial = np.array([v.initial for v in sc.vehicles], float)
        self.plant = KinematicPlant(self.names, self.units.pose_to_si(initial))
        self.lan = Lan(n, sc.lan.delay_samples, sc.lan.bytes_per_float)
        self.sensors = PerfectSensors()
        self.injector = FaultInjector.from_scenario(sc)
        from controllers.ndmpc import NdmpcProblem

        # built once and shared: a problem holds no agent state
        mpc = self.plan.mpc
        problems = (
            NdmpcProblem(dataclasses.replace(mpc, stability="off")),
            NdmpcProblem(mpc) if mpc.stability != "off" else None,
        )
        self.agents = [
            Agent(
                index=i + 1,
                n_vehicles=n,
                tree=self.plan.tree,
                assignment=self.plan.assignment,
                virtual_leader=self.plan.virtual_leader,
                settings=self.plan.mpc,
                lowctrl=KinematicLowLevelController(self.units),
                escape=EscapeManoeuvre(self.plan.mpc, sc.escape.clear_distance, sc.escape.speed),
                lan_delay=sc.lan.delay_samples,
                problems=problems,
            )
            for i in range(n)
        ]
        self.assignment = dict(self.plan.assignment)  # the fleet's agreed assignment, for logs

    def formation_errors(self, k: int, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """True formation error and leader of every vehicle under the agreed assignment."""
        n = len(self.names)
        err, lead = np.full(n, np.nan), np.full(n, -1)
        for i in range(n):
            found = effective_leader(self.plan.tree, self.assignment, i + 1)
            if found is None:
                continue
            leader, offset = found
            ql = self.plan.virtual_leader.pose(k) if leader == VIRTUAL_LEADER else q[leader - 1]
            d = displacement(ql, q[i])
            err[i] = np.linalg.norm(d[:2] - desired_displacement(offset)[:2])
            lead[i] = leader
        return err, lead

    def run(self, progress=None) -> RunResult:
        """Run the mission to its end (or until interrupted), returning what it produced."""
        sc = self.scenario
        samples = sc.mission.samples
        record = RunRecord(self.names, samples)
        reconfigs: list[Reconfiguration] = []
        drops: list[DropEvent] = []
        n = len(self.names)
        t0 = time.perf_counter()
        interrupted = None
        present = list(range(n))
        try:
            for k in range(samples):
                self.injector.apply(k, self.agents, self.lan)
                q = self.units.pose_from_si(self.plant.poses())
                if not np.all(np.isfinite(q)):
                    bad = self.names[int(np.where(~np.isfinite(q).all(axis=1))[0][0])]
                    raise SimulationError(
                        f"{sc.source}: sample {k}: the pose of {bad} is not finite; run stopped"
                    )
                outputs = []
                for agent in self.agents:
                    agent.receive(self.lan.deliver(k, agent.index))
                for agent in self.agents:
                    sensed = self.sensors.read(agent.index - 1, q, present)
                    out = agent.step(k, sensed)
                    if not np.all(np.isfinite(out.command)):
                        raise SimulationError(
                            f"{sc.source}: sample {k}: {self.names[agent.index - 1]} computed a "
                            f"non-finite command {out.command}; run stopped"
                        )
                    outputs.append(out)
                    for msg in out.messages:
                        self.lan.send(k, msg)
                    self.plant.set_command(agent.index - 1, out.command)
                self._agree(k, outputs, reconfigs, drops)
                err, lead = self.formation_errors(k, q)
                injected = [
                    {"communication": 1, "vehicle": 2}.get(self.injector.truth_state(i + 1, k), 0)
                    for i in range(n)
                ]
                record.add(
                    k,
                    q,
                    [o.applied for o in outputs],
                    [o.setpoint for o in outputs],
                    [slot_of(self.assignment, i + 1) or 0 for i in range(n)],
                    lead,
                    err,
                    [int(a.status) for a in self.agents],
                    injected,
                )
                self.plant.advance(self.units.sample_s)
                self.lan.end_sample(k)
                if progress is not None:
                    progress(k)
        except KeyboardInterrupt:
            interrupted = "interrupted by the user"
        except SimulationError as err:
            interrupted = str(err)
            raise
        finally:
            self._result = RunResult(
                sc,
                self.plan,
                record,
                reconfigs,
                drops,
                self.injector,
                self.agents,
                self.lan,
                self.units,
                time.perf_counter() - t0,
                interrupted,
            )
        return self._result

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
        reference = by_agent[0] if by_agent else []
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
