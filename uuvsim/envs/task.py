"""The dm_control ``Task``: actions in, observations, reward and termination out.

Reward, per step and controlled vehicle (weights from the scenario's ``[reward]``):
``-(formation_error * e + collision * c + effort * s)``, with ``e`` the vehicle's true distance
from its slot (formation units, under the fleet's agreed assignment; 0 without a slot), ``c`` 1
while another vehicle is inside the collision distance in 3-D, ``s`` the squared change of its
action since the last step, each entry over its range. The environment's reward is the sum over
the controlled vehicles; :meth:`FleetTask.rewards` gives each one's.

An episode ends (discount 0) when a controlled vehicle is inside the collision distance of
another, and is truncated (discount 1) at the end of the mission.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
from dm_control.rl import control

from uuvsim.envs.actions import FormctrlActions, LowctrlActions, checked
from uuvsim.envs.observations import (
    formctrl_observation,
    lowctrl_observation,
    observation_spec,
    vehicle_sensors,
)


class FleetTask(control.Task):
    """The controlled vehicles' task in a stepped mission.

    Parameters
    ----------
    mission : uuvsim.envs.mission.SteppedMission
        The mission (its level decides the actions).
    vehicles : list of int
        The controlled vehicles, 0-based.
    observe : {"agent", "truth"}
        What the formation-level entries are: the agent's knowledge or the truth.
    """

    def __init__(self, mission, vehicles: list[int], observe: str = "agent"):
        if observe not in ("agent", "truth"):
            raise ValueError(f"observe must be 'agent' or 'truth', got {observe!r}")
        self.mission = mission
        self.vehicles = list(vehicles)
        self.observe = observe
        sim = mission.sim
        self.names = [sim.names[i] for i in self.vehicles]
        mpc = sim.plan.mpc
        self._formctrl = FormctrlActions(self.names, mpc, sim.units.length_m, sim.units.sample_s)
        if mission.level == "formctrl":
            self.actions = self._formctrl
        else:
            limits = [sim.plant.actuator_limits(i)[:2] for i in self.vehicles]
            self.actions = LowctrlActions(self.names, limits, sim.plant.command_names)
            self._sensors = {i: vehicle_sensors(sim.plant, i) for i in self.vehicles}
        self._span = np.maximum(self.actions.high - self.actions.low, 1e-12)
        self._collision = mpc.collision_distance
        self._last: dict[str, np.ndarray] = {}
        self._change: dict[str, float] = {}
        self._judge()

    # -- dm_control's Task ---------------------------------------------------------------------
    def initialize_episode(self, physics) -> None:
        """The mission has just been reset with the physics: no action taken yet."""
        self._last, self._change = {}, {}
        self._judge()

    def action_spec(self, physics):
        """A bounded array per controlled vehicle, by name (:mod:`uuvsim.envs.actions`)."""
        return self.actions.spec()

    def observation_spec(self, physics):
        """Named, typed specs of every entry (:data:`uuvsim.envs.observations.FIELDS`)."""
        return observation_spec(self.get_observation(physics))

    def before_step(self, action, physics) -> None:
        """Check the actions, then hold them for the physics' next step."""
        taken = checked(action, self.actions, self._advice())
        replaced = {}
        for row, (i, name) in enumerate(zip(self.vehicles, self.names, strict=True)):
            a = taken[name]
            self._change[name] = 0.0
            if self._taken(i):  # effort is charged for an action carried out
                previous = self._last.get(name, a)
                self._change[name] = float(np.sum(((a - previous) / self._span[row]) ** 2))
                self._last[name] = a
            replaced[i] = self._replacement(i, name, a)
        physics.replace(replaced)

    def _taken(self, vehicle: int) -> bool:
        """Whether ``vehicle``'s action is carried out this step (not so in fault at formctrl)."""
        if self.mission.level == "lowctrl":
            return True
        return self.mission.pending.decisions[vehicle].under_formation_control

    def get_observation(self, physics) -> OrderedDict:
        """Every controlled vehicle's entries, keyed ``<vehicle>/<field>``."""
        out = OrderedDict()
        truth = self.observe == "truth"
        for i, name in zip(self.vehicles, self.names, strict=True):
            fields = formctrl_observation(self.mission, i, truth, self._formctrl)
            if self.mission.level == "lowctrl":
                fields.update(lowctrl_observation(self.mission, i, self._sensors[i]))
            for field, value in fields.items():
                out[f"{name}/{field}"] = value
        return out

    def after_step(self, physics) -> None:
        """Judge the step once, from the truth after it: errors and collisions (both read them)."""
        self._judge()

    def get_reward(self, physics) -> float:
        """The sum of the controlled vehicles' rewards (module docstring)."""
        return float(sum(self.rewards().values()))

    def get_termination(self, physics):
        """0 on a collision of a controlled vehicle, 1 at the mission's end, else None."""
        if np.any(self._inside):
            return 0.0
        return 1.0 if self.mission.finished else None

    # -- the parts ---------------------------------------------------------------------------
    def rewards(self) -> dict[str, float]:
        """Each controlled vehicle's reward for the last step, by name."""
        weights = self.mission.scenario.reward
        return {
            name: -(
                weights.formation_error * self._errors[i]
                + weights.collision * float(self._inside[row])
                + weights.effort * self._change.get(name, 0.0)
            )
            for row, (i, name) in enumerate(zip(self.vehicles, self.names, strict=True))
        }

    def _judge(self) -> None:
        """Formation errors and collisions from one reading of the truth.

        Every vehicle's true formation error, and per controlled vehicle whether another is
        inside the collision distance in 3-D.
        """
        sim = self.mission.sim
        q = sim.units.pose_from_si(sim.plant.poses())
        err, _ = sim.formation_errors(self.mission.k, q)  # V0's path runs past the end
        self._errors = np.nan_to_num(err)
        z = sim.plant.depths() / sim.units.length_m
        points = np.column_stack([q[:, :2], z])
        gaps = np.linalg.norm(points[self.vehicles, None, :] - points[None, :, :], axis=2)
        gaps[np.arange(len(self.vehicles)), self.vehicles] = np.inf
        self._inside = gaps.min(axis=1) < self._collision

    def _advice(self) -> dict[str, np.ndarray]:
        """The paper's own action of each controlled vehicle now, in the action's units."""
        mission = self.mission
        if mission.level == "lowctrl":
            return {n: mission.advice[i] for i, n in zip(self.vehicles, self.names, strict=True)}
        return {
            name: self._formctrl.advice(mission.pending.decisions[i])
            for i, name in zip(self.vehicles, self.names, strict=True)
        }

    def _replacement(self, i: int, name: str, action: np.ndarray):
        """What the mission takes for an action: FORMCTRL's own control where it is the advice."""
        if self.mission.level == "lowctrl":
            return action
        decision = self.mission.pending.decisions[i]
        if decision.under_formation_control and np.array_equal(
            action, self._formctrl.to_si(decision.advice)
        ):
            return decision.advice
        return self._formctrl.to_setpoint(action)
