"""``make``: a scenario as a dm_control environment (:mod:`uuvsim.envs`)."""

from __future__ import annotations

from pathlib import Path

from dm_control.rl import control as rl_control

from uuvsim.envs.mission import LEVELS, SteppedMission
from uuvsim.envs.physics import FleetPhysics, KinematicFleetPhysics
from uuvsim.envs.task import FleetTask
from uuvsim.errors import UserError
from uuvsim.scenario import Scenario, load_scenario, scenario_path


def make(
    scenario: str | Path | Scenario,
    control: str = "formctrl",
    vehicles: list[str] | None = None,
    observe: str = "agent",
    seed: int | None = None,
    overrides: list[str] = (),
) -> FleetEnvironment:
    """The scenario's fleet as a :class:`dm_env.Environment`.

    Parameters
    ----------
    scenario : str, Path or Scenario
        A scenario name (``"paper_sect5_mujoco"``), a TOML file, or a loaded scenario.
    control : {"formctrl", "lowctrl"}
        The level the actions replace: FORMCTRL's surge and yaw rate (one step per formation
        sample, either plant) or LOWCTRL's actuator commands (one step per LOWCTRL tick, the
        MuJoCo plant).
    vehicles : list of str, optional
        The controlled vehicles by name; default all.
    observe : {"agent", "truth"}
        What the formation-level observations are: what each vehicle's agent knows, or the truth.
    seed : int, optional
        Replaces the scenario's seed. Every reset starts the same episode from it.
    overrides : list of str
        ``--set``-style changes (``"mission.samples=20"``) to a scenario given by name or file.

    Returns
    -------
    FleetEnvironment
        A ``dm_control.rl.control.Environment``; its ``physics`` is a
        :class:`~uuvsim.envs.physics.FleetPhysics` (``physics.mission`` the stepped mission),
        its ``task`` the :class:`~uuvsim.envs.task.FleetTask`.

    Raises
    ------
    uuvsim.errors.UserError
        An unknown vehicle, control level or observation, or ``"lowctrl"`` on the kinematic
        plant.
    """
    scenario = resolve_scenario(scenario, overrides)
    if seed is not None:
        scenario = scenario.model_copy(update={"seed": int(seed)})
    if control not in LEVELS:
        raise UserError(f"control: expected one of {', '.join(LEVELS)}, got {control!r}")
    if observe not in ("agent", "truth"):
        raise UserError(f"observe: expected 'agent' or 'truth', got {observe!r}")
    mujoco = scenario.plant.kind == "mujoco"
    if control == "lowctrl" and not mujoco:
        raise UserError(
            f"{scenario.source}: plant.kind: control='lowctrl' needs \"mujoco\" (the kinematic "
            'plant has no actuators), got "kinematic"'
        )
    names = scenario.vehicle_names
    chosen = list(names) if vehicles is None else list(vehicles)
    unknown = [v for v in chosen if v not in names]
    if unknown or not chosen or len(set(chosen)) != len(chosen):
        raise UserError(
            f"{scenario.source}: vehicles: expected distinct names among {', '.join(names)}, "
            f"got {chosen}"
        )
    mission = SteppedMission(scenario, control)
    physics = FleetPhysics.of(mission) if mujoco else KinematicFleetPhysics(mission)
    task = FleetTask(mission, [names.index(v) for v in chosen], observe)
    return FleetEnvironment(physics, task)


def resolve_scenario(scenario: str | Path | Scenario, overrides: list[str] = ()) -> Scenario:
    """A scenario by name, file or as loaded, with ``--set``-style overrides (name or file only)."""
    if isinstance(scenario, Scenario):
        if overrides:
            raise UserError(
                "overrides apply to a scenario given by name or file, not to a loaded one"
            )
        return scenario
    return load_scenario(scenario_path(scenario), list(overrides))


class FleetEnvironment(rl_control.Environment):
    """dm_control's environment over the fleet's physics and task, one mission step per step."""

    def __init__(self, physics, task):
        super().__init__(physics, task, n_sub_steps=1)

    def control_timestep(self) -> float:
        """Simulated seconds per step: a formation sample, or a LOWCTRL tick."""
        return self.physics.mission.step_s

    def close(self) -> None:
        """End the environment; its ND-MPC problems go to the next one made."""
        self.physics.mission.close()
