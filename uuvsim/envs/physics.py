"""dm_control ``Physics`` over a stepped mission: the fleet's MuJoCo model, or the kinematic plant.

``physics.step()`` advances the whole mission by one decision point of its control level (a
formation sample or a LOWCTRL tick: :class:`uuvsim.envs.mission.SteppedMission`), not by one
MuJoCo step: buoyancy, hydrodynamics and currents are applied by the plant between its physics
steps, and the agents, LANCOM and FTC run between the samples, so stepping MuJoCo alone would fly
a glider with none of them. ``physics.reset()`` starts the mission again from the scenario.

On the MuJoCo plant, :class:`FleetPhysics` is a :class:`dm_control.mujoco.Physics` over the
plant's own ``MjData``: ``physics.named.data.qpos["V1/..."]``, ``physics.named.data.sensordata``,
``physics.render()`` and dm_control's viewer see the fleet as it flies. Each vehicle's joints,
bodies and sensors carry its name as prefix (``V1/imu_gyro``).
"""

from __future__ import annotations

from dm_control import mujoco as dm_mujoco
from dm_control.mujoco import wrapper
from dm_control.rl import control

from uuvsim.envs.mission import SteppedMission


class _MissionStepping:
    """What both physics share: the mission, and the choices waiting for the next step."""

    mission: SteppedMission
    _replaced: dict = {}  #: the choices for the next step (set by :meth:`replace`)

    def replace(self, replaced: dict[int, object]) -> None:
        """Hold the outside controller's choices (0-based vehicle -> value) for the next step."""
        self._replaced = dict(replaced)

    def step(self, n_sub_steps: int = 1) -> None:
        """Advance the mission by ``n_sub_steps`` decision points (held choices on the first)."""
        for _ in range(n_sub_steps):
            self.mission.step(self._replaced)
            self._replaced = {}


class FleetPhysics(_MissionStepping, dm_mujoco.Physics):
    """The MuJoCo fleet as dm_control sees it, stepped as a mission (module docstring)."""

    @classmethod
    def of(cls, mission: SteppedMission) -> FleetPhysics:
        """The physics of ``mission``'s MuJoCo plant."""
        physics = cls(wrapper.MjData(mission.sim.plant.data))
        physics.mission = mission
        return physics

    def reset(self, keyframe_id=None) -> None:
        """Start the mission again; the physics now wraps the new plant's data."""
        self.mission.reset()
        # dm_control's own way to re-point a Physics at new data (as its from_* constructors do)
        self._reload_from_data(wrapper.MjData(self.mission.sim.plant.data))

    def after_reset(self) -> None:
        """Nothing to do: the plant's data are up to date (``mj_forward`` would touch them)."""


class KinematicFleetPhysics(_MissionStepping, control.Physics):
    """The kinematic plant (eq. (2), no MuJoCo model) stepped as a mission."""

    def __init__(self, mission: SteppedMission):
        self.mission = mission

    def time(self) -> float:
        """Simulated time [s]."""
        return float(self.mission.sim.plant.time)

    def timestep(self) -> float:
        """One formation sample [s]: the kinematic plant moves in whole samples."""
        return self.mission.step_s

    def reset(self) -> None:
        """Start the mission again from the scenario."""
        self.mission.reset()

    def after_reset(self) -> None:
        """Nothing to do after a reset."""
