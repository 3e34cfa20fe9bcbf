"""The mission stepped from outside: the simulation paused where a controller decides.

:class:`SteppedMission` runs :class:`uuvsim.simulation.Simulation` with the same calls as
``Simulation.run`` does, in the same order, but stops at each decision point of the chosen
control level and lets an outside controller replace what the paper's functions decided there:

- ``"formctrl"``: once per formation sample, after every agent has decided (faults, LANCOM,
  sensors, VFAULT, CFAULT, FTC, LOC, SURFACE and FORMCTRL), before LOWCTRL takes the setpoints
  on. The controlled vehicles' FORMCTRL setpoints are replaced; the rest of the sample and its
  LOWCTRL ticks run as usual.
- ``"lowctrl"``: once per LOWCTRL tick, after every LOWCTRL has computed its actuator command,
  before the plant holds them. The controlled vehicles' commands are replaced; the agents run at
  every formation sample as usual, the controlled ones included (their setpoints are what the
  outside controller is asked to track).

A step with no replacement is the run itself, to the bit.
"""

from __future__ import annotations

from controllers.ndmpc import NdmpcSettings
from uuvsim.simulation import SampleDecisions, Simulation

LEVELS = ("formctrl", "lowctrl")
#: The ND-MPC problems of closed missions, by settings, for the next mission to take: building
#: them costs seconds, and a problem is cleared for each new run. A live mission holds its own.
_IDLE_PROBLEMS: dict[NdmpcSettings, list[tuple]] = {}


class SteppedMission:
    """A scenario's mission, advanced one decision point at a time.

    Parameters
    ----------
    scenario : uuvsim.scenario.Scenario
        The validated scenario.
    level : {"formctrl", "lowctrl"}
        Where the outside controller acts (module docstring).
    """

    def __init__(self, scenario, level: str):
        if level not in LEVELS:
            raise ValueError(f"control must be one of {', '.join(LEVELS)}, got {level!r}")
        self.scenario = scenario
        self.level = level
        self._settings = NdmpcSettings.from_scenario(scenario.mpc)
        idle = _IDLE_PROBLEMS.get(self._settings)
        self._problems = idle.pop() if idle else None  # kept across resets
        self.closed = False
        self._fresh = False
        self.reset()
        self._fresh = True  # the first reset (dm_control's, before any step) need not rebuild

    def reset(self) -> None:
        """Start the mission again from the scenario's initial state (a new Simulation)."""
        if self.closed:
            raise RuntimeError("the environment is closed")
        if self._fresh:
            self._fresh = False
            return
        self.sim = Simulation(self.scenario, problems=self._problems)
        self._problems = self.sim.problems
        self.sim.start()
        self.k = 0  #: the formation sample under way
        self.tick = 0  #: the LOWCTRL tick of sample k that is next (lowctrl level)
        self.finished = False
        self.pending: SampleDecisions | None = None  #: the decisions of sample k
        self.advice = None  #: LOWCTRL's commands for the next tick (lowctrl level), (n, 3)
        self._open_sample()

    def close(self) -> None:
        """End the mission; its ND-MPC problems go to the next mission of the same settings.

        A closed mission can be neither stepped nor reset: its problems may be in use by then.
        """
        if self._problems is not None:
            _IDLE_PROBLEMS.setdefault(self._settings, []).append(self._problems)
            self._problems = None
        self.closed = self.finished = True

    @property
    def samples(self) -> int:
        """Formation samples of the mission."""
        return self.scenario.mission.samples

    @property
    def step_s(self) -> float:
        """Simulated seconds per step at this level."""
        return self.sim.units.sample_s if self.level == "formctrl" else self.sim.lowctrl_dt

    @property
    def steps(self) -> int:
        """Steps in the whole mission at this level."""
        return self.samples * (1 if self.level == "formctrl" else self.sim.ticks)

    def step(self, replaced: dict[int, object]) -> None:
        """Carry out one decision point, with the outside controller's choices.

        Parameters
        ----------
        replaced : dict
            0-based vehicle -> at ``"formctrl"`` a normalised setpoint (3,) for
            :meth:`uuvsim.agent.module.Decision.steer` (ignored for a vehicle that is not under
            formation control: in fault, escaping or dropped); at ``"lowctrl"`` an actuator
            command in the plant's units. Vehicles left out keep the paper's decision.
        """
        if self.closed:
            raise RuntimeError("the environment is closed")
        if self.finished:
            raise RuntimeError("the mission has ended; reset it")
        self._fresh = False
        sim = self.sim
        if self.level == "formctrl":
            for i, setpoint in replaced.items():
                decision = self.pending.decisions[i]
                if decision.under_formation_control:
                    decision.steer(setpoint)
            sim.conclude(self.pending)
            sim.fly_sample(self.k)
            self._close_sample()
            return
        commands = self.advice.copy()
        for i, command in replaced.items():
            commands[i] = command
        sim.advance_tick(commands)
        self.tick += 1
        if self.tick == sim.ticks:
            self._close_sample()
        else:
            self.advice = sim.lowctrl_commands()

    def _open_sample(self) -> None:
        self.pending = self.sim.decide(self.k)
        if self.level == "lowctrl":
            self.sim.conclude(self.pending)
            self.advice = self.sim.lowctrl_commands()

    def _close_sample(self) -> None:
        self.sim.end_sample(self.k)
        self.k += 1
        self.tick = 0
        if self.k < self.samples:
            self._open_sample()
        else:
            self.finished = True
            self.sim.finish()
            # what the agents see at the mission's end, for the last observation (nothing of
            # it is logged or carried out)
            self.pending = self.sim.decide(self.k)
            if self.level == "lowctrl":
                self.advice = self.sim.lowctrl_commands()
