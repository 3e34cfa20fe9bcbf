"""The MuJoCo plant: a fleet of rigid-body gliders with buoyancy engine, moving mass and rudder.

Each vehicle is one copy of its model's MJCF (``models/<model>/<model>.xml``) attached to the
ocean of ``models/slocum/scene.xml`` under the prefix ``<name>/``. MuJoCo integrates the
multibody dynamics (``implicitfast``); buoyancy and hydrodynamics come from
:mod:`uuvsim.plant.hydrodynamics`, computed from each vehicle's velocity relative to the current and
applied as generalised forces before every physics step, in compiled code
(:mod:`uuvsim.plant.mujoco_kernels`). The current at each vehicle is read once per stretch of
``CURRENT_HOLD_S``, where the vehicle will be half-way through it, so a run depends (very
slightly: 0.2 mm over a minute) on how :meth:`MujocoPlant.advance` is called; what the plant
reports (flight data, the velocity through the water, the water track) is relative to that held
current, the water the hydrodynamics saw.

A simulation advances the plant tick by tick, LOWCTRL commanding between the ticks, or, when
the current is steady and varies with depth only, a whole formation sample at once with
:meth:`MujocoPlant.fly` (the same flight, to the bit, without Python between the ticks).

Command vector of one vehicle (see :attr:`MujocoPlant.command_names`): rudder angle [rad]
(positive turns to port, i.e. heading increases), battery (moving-mass) position [m] (positive
forward, nose down), buoyancy-engine volume change [cc] (positive more buoyant: climb). The plant
moves each actuator toward its command at the model's rate limit, within its travel.

Examples
--------
>>> plant = MujocoPlant([("g0", "slocum", 0.0, 0.0, 0.0, 10.0)])
>>> plant.set_command(0, [0.0, -0.01, 230.0])
>>> plant.advance(1.0)
>>> round(plant.time, 6)
1.0
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from controllers.flight_data import FLIGHT_FIELDS
from uuvsim.errors import SimulationError, UserError
from uuvsim.plant import mujoco_flight, mujoco_kernels
from uuvsim.plant.base import Plant
from uuvsim.plant.bathymetry import Bathymetry
from uuvsim.plant.currents import CurrentField
from uuvsim.plant.hydrodynamics import RHO_SEAWATER, SLOCUM, GliderHydro, packed_parameters
from uuvsim.plant.ocean import HullElasticity, Water, neutral_volume
from uuvsim.resources import data_dir

OCEAN_SCENE = ("slocum", "scene.xml")  # models/ folder and file whose world is the arena
ACTUATORS = ("rudder", "battery", "pump")  # order of the command vector
# The current at each vehicle is read once per stretch of physics steps this long (where the
# vehicle will be half-way through it) and held: a glider moves ~0.15 m in it.
CURRENT_HOLD_S = 0.5  # s
# MuJoCo's warnings that mean the integration blew up (MuJoCo resets the state and goes on).
UNSTABLE = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQPOS,
)
# Emergency drop weight: lead released on ESCAPE, worth this much buoyancy [cc]. It exceeds the
# pump limit, so even a glider frozen at full dive ballast gains net positive buoyancy and rises.
DROP_WEIGHT_CC = 750.0  # cc (0.77 kg of lead in sea water)


@dataclass(frozen=True)
class VehicleModel:
    """A vehicle model: its MJCF, hydrodynamics and actuator rate limits."""

    mjcf: str  # file under models/<name>/
    hydro: GliderHydro
    rudder_rate: float  # rad/s
    battery_rate: float  # m/s
    pump_rate: float  # cc/s
    pump_limit: float  # cc, symmetric about neutral


#: Vehicle models by the name a scenario gives.
MODELS = {
    "slocum": VehicleModel(
        mjcf="slocum.xml",
        hydro=SLOCUM,
        rudder_rate=0.2,
        battery_rate=0.005,
        pump_rate=20.0,
        pump_limit=500.0,
    )
}


@dataclass(frozen=True)
class Altimeter:
    """The gliders' altimeters (MuJoCo rangefinders).

    Attributes
    ----------
    range_m : float
        The farthest bottom it sees [m]; a farther one, as none, reads -1.
    sigma_m : float
        Gaussian noise of a reading [m] (0: exact).
    seed : int
        Seeds the noise: the same seed, the same readings.
    """

    range_m: float = 100.0
    sigma_m: float = 0.0
    seed: int = 0


@dataclass(frozen=True)
class VehicleSpec:
    """Initial placement of one vehicle (SI, heading from x counter-clockwise, depth down)."""

    name: str
    model: str = "slocum"
    x: float = 0.0
    y: float = 0.0
    heading: float = 0.0
    depth: float = 0.0


@dataclass(frozen=True)
class VehicleState:
    """True state of one vehicle, as a low-level controller or a sensor model needs it.

    Vectors are 3-vectors in the world frame (x east, y north, z up) unless marked body frame
    (x forward, y port, z up). Angles in rad; pitch positive nose up, roll positive starboard
    down, heading from x counter-clockwise.
    """

    time: float  # s
    position: np.ndarray  # m, centre of buoyancy
    depth: float  # m, positive down
    altitude: float  # m, above the seabed
    roll: float  # rad
    pitch: float  # rad
    heading: float  # rad, in (-pi, pi]
    yaw_rate: float  # rad/s, d(heading)/dt
    angular_velocity: np.ndarray  # rad/s, body frame (p, q, r)
    velocity_ground: np.ndarray  # m/s, over ground
    velocity_water: np.ndarray  # m/s, through the water
    velocity_body: np.ndarray  # m/s, through the water, body frame (u, v, w)
    current: np.ndarray  # m/s, (u, v) at the vehicle
    speed_through_water: float  # m/s
    aoa: float  # rad, angle of attack, pitch minus flight-path angle
    sideslip: float  # rad
    rudder: float  # rad, actual
    battery: float  # m, actual
    pump_cc: float  # cc, actual
    command: np.ndarray  # the held command (rudder rad, battery m, pump cc)
    frozen: tuple[bool, bool, bool]  # per actuator, in command order


def _vehicle_spec(model_name: str) -> mujoco.MjSpec:
    if model_name not in MODELS:
        known = ", ".join(sorted(MODELS))
        raise UserError(f"unknown vehicle model '{model_name}'; known models: {known}")
    spec = mujoco.MjSpec.from_file(str(data_dir("models") / model_name / MODELS[model_name].mjcf))
    for key in list(spec.keys):
        spec.delete(key)  # the plant sets each vehicle's initial state itself
    spec.body("glider").pos = [0.0, 0.0, 0.0]
    return spec


def build_fleet_spec(
    vehicles: Sequence[VehicleSpec],
    timestep: float,
    seabed_depth: float,
    seabed_slope: tuple[float, float] = (0.0, 0.0),
    bathymetry: Bathymetry | None = None,
) -> mujoco.MjSpec:
    """Assemble the ocean and one prefixed copy of each vehicle's MJCF into one spec.

    The seabed is a plane at ``seabed_depth`` under the origin whose depth changes by
    ``seabed_slope`` (east, north) metres per metre: negative rises that way; over a
    ``bathymetry`` grid, the grid's height field.
    """
    folder, scene = OCEAN_SCENE
    arena = mujoco.MjSpec.from_file(str(data_dir("models") / folder / scene))
    arena.delete(arena.body("glider"))  # keep the ocean, drop the scene's own vehicle
    for key in list(arena.keys):
        arena.delete(key)
    arena.geom("seabed").pos = [0.0, 0.0, -seabed_depth]
    gx, gy = (float(g) for g in seabed_slope)
    if gx or gy:  # the plane z = -D - gx x - gy y: its normal is (gx, gy, 1)
        normal = np.array([gx, gy, 1.0]) / np.sqrt(gx * gx + gy * gy + 1.0)
        angle = np.arccos(normal[2])
        axis = np.array([-normal[1], normal[0], 0.0]) / np.hypot(normal[0], normal[1])
        arena.geom("seabed").quat = [np.cos(angle / 2), *(np.sin(angle / 2) * axis)]
    if bathymetry is not None:
        bathymetry.add_to(arena)
    for v in vehicles:
        half = 0.5 * v.heading
        frame = arena.worldbody.add_frame(
            pos=[v.x, v.y, -v.depth], quat=[np.cos(half), 0.0, 0.0, np.sin(half)]
        )
        arena.attach(_vehicle_spec(v.model), frame=frame, prefix=f"{v.name}/")
    # Options are set after attaching so that they never conflict with the vehicles' own.
    arena.option.timestep = timestep
    arena.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    arena.option.density = 0.0  # built-in fluid forces off: uuvsim.plant.hydrodynamics applies them
    arena.option.viscosity = 0.0
    return arena


class MujocoPlant(Plant):
    """A fleet of MuJoCo gliders in an ocean with currents.

    Parameters
    ----------
    vehicles : sequence of VehicleSpec or of tuples (name, model, x, y, heading, depth)
        Initial placement [m, rad]; each vehicle starts level, neutrally buoyant and at rest
        relative to the water.
    current : CurrentField, optional
        The ocean current; still water if None.
    timestep : float
        Physics time step [s].
    seabed_depth : float
        Depth of the seabed under the origin [m].
    seabed_slope : (float, float)
        Its change of depth per metre east and north (negative: rising); flat by default.
    water : Water, optional
        Stratified water and compressible hulls (:class:`uuvsim.plant.ocean.Water`): each
        vehicle's buoyancy and hydrodynamics take the local density, its hull the local
        pressure and temperature. None: the constant-density, incompressible tank.
    bathymetry : Bathymetry, optional
        A seabed grid (:mod:`uuvsim.plant.bathymetry`) over the plane of ``seabed_depth``.
    altimeter : Altimeter
        The altimeters' range, noise and noise seed.

    Notes
    -----
    Sensor data (``sensor``) are those MuJoCo computed at the start of the last physics step.
    The current the plant reports (flight data, velocity through the water, water track) is the
    one held for the last stretch of steps: read again at each stretch, when a new field is
    assigned and on :meth:`restore` (from the snapshot), not after a direct write to ``data``.
    """

    command_names = ("rudder_angle [rad]", "battery_position [m]", "pump_volume [cc]")

    def __init__(
        self,
        vehicles: Sequence[VehicleSpec | tuple],
        current: CurrentField | None = None,
        timestep: float = 0.02,
        seabed_depth: float = 200.0,
        seabed_slope: tuple[float, float] = (0.0, 0.0),
        water: Water | None = None,
        bathymetry: Bathymetry | None = None,
        altimeter: Altimeter = Altimeter(),
    ):
        self.altimeter = altimeter
        self._noise_key = np.uint64(int(altimeter.seed) % 2**64)
        specs = [v if isinstance(v, VehicleSpec) else VehicleSpec(*v) for v in vehicles]
        names = [v.name for v in specs]
        if len(set(names)) != len(names) or not all(names):
            raise UserError(f"vehicle names must be unique and non-empty, got {names}")
        super().__init__(names)
        self.current = current or CurrentField()
        self.rho = RHO_SEAWATER  # without an ocean; and what each hull is neutral in at zero pump
        self.ocean = None if water is None else water.ocean
        self.hull = HullElasticity() if water is None else water.hull
        self._ballast_depth = None if water is None else water.ballast_depth
        self.seabed_depth = seabed_depth
        self.model_names = [v.model for v in specs]
        self.seabed_slope = tuple(float(g) for g in seabed_slope)
        self.bathymetry = bathymetry
        self.spec = build_fleet_spec(specs, timestep, seabed_depth, self.seabed_slope, bathymetry)
        self.model = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        self._index(specs)
        # Each vehicle starts at rest relative to the water, drifting with the local current.
        pos, _ = self._pose()
        cu, cv = self.current.velocity(pos[:, 0], pos[:, 1], -pos[:, 2], 0.0)
        self.data.qvel[self._dadr] = cu
        self.data.qvel[self._dadr + 1] = cv
        mujoco.mj_forward(self.model, self.data)
        self._warnings = self.data.warning.number  # a view: MuJoCo's counters, live
        self._t_target = 0.0
        self._steps(0)  # holds the current, and loads (or compiles) the kernels now

    # -- construction ------------------------------------------------------------------------

    def _index(self, specs):
        m = self.model
        n = len(specs)

        def jid(i, joint):
            return m.joint(f"{self.names[i]}/{joint}").id

        self._body = np.array([m.body(f"{v.name}/glider").id for v in specs])
        root = [jid(i, "root") for i in range(n)]
        self._qadr = m.jnt_qposadr[root]
        self._pos_index = self._qadr[:, None] + np.arange(3)  # qpos entries of the positions
        self._dadr = m.jnt_dofadr[root]
        self._vel_index = self._dadr[:, None] + np.arange(3)  # qvel entries of the velocities
        self._rudder_q = m.jnt_qposadr[[jid(i, "rudder") for i in range(n)]]
        self._altimeter = np.array([m.sensor(f"{v.name}/altimeter").adr[0] for v in specs])
        self._altimeter_ok = np.ones(n, bool)
        self._altimeter_noise = np.full(n, float(self.altimeter.sigma_m))
        for adr in (m.sensor(f"{v.name}/altimeter").id for v in specs):
            m.sensor_cutoff[adr] = self.altimeter.range_m
        self._seabed_geoms = [m.geom("seabed").id]
        if self.bathymetry is not None:
            self._seabed_geoms.append(m.geom("bathymetry").id)
        self._geom_vehicle = np.full(m.ngeom, -1)  # which vehicle each geom belongs to
        for i, v in enumerate(specs):
            root = m.body(f"{v.name}/glider").id
            for g in range(m.ngeom):
                if m.body_rootid[m.geom_bodyid[g]] == root:
                    self._geom_vehicle[g] = i
        self._battery_q = m.jnt_qposadr[[jid(i, "battery") for i in range(n)]]
        self._act = np.array(
            [[m.actuator(f"{v.name}/{a}").id for a in ACTUATORS[:2]] for v in specs]
        )
        models = [MODELS[v.model] for v in specs]
        self._rate = np.array([[x.rudder_rate, x.battery_rate, x.pump_rate] for x in models])
        pump = np.array([x.pump_limit for x in models])
        self._lo = np.column_stack([m.actuator_ctrlrange[self._act, 0], -pump])
        self._hi = np.column_stack([m.actuator_ctrlrange[self._act, 1], pump])
        self._command = np.zeros((n, 3))
        self._setpoint = np.zeros((n, 3))  # rate-limited set-points; pump column is the state
        self._frozen = np.zeros((n, 3), bool)
        self._dropped = np.zeros(n)  # cc of buoyancy gained by releasing the drop weight
        # m^3, displaced at zero pump: neutral in water of density rho (at the surface, at the
        # hull's reference temperature); _volume and _rho are those of the water each vehicle
        # is in, held over a stretch of steps as the current is
        self._volume0 = m.body_subtreemass[self._body] / self.rho
        if self.ocean is not None and self._ballast_depth is not None:
            mass, start = m.body_subtreemass[self._body], self.data.qpos[self._pos_index]
            self._volume0 = np.array([
                neutral_volume(self.ocean.column(x, y), self.hull, float(w), self._ballast_depth)
                for w, (x, y, _) in zip(mass, start, strict=True)
            ])  # fmt: skip
        self._volume = self._volume0.copy()
        self._rho = np.full(n, float(self.rho))
        self._params = np.array([packed_parameters(x.hydro) for x in models])
        self._radius = np.array([x.hydro.hull_radius for x in models])
        # m/s, the current at each vehicle as the physics holds it over a stretch of steps;
        # the read-outs (flight data, water track) take this one too
        self._current = np.zeros((n, 2))
        self._unstable = np.array([int(kind) for kind in UNSTABLE])
        for i, x in enumerate(models):
            d = self._dadr[i]
            m.dof_armature[d : d + 3] = x.hydro.added_mass[0]  # isotropic part, world frame
            m.dof_armature[d + 3 : d + 6] = x.hydro.added_inertia  # body frame
            m.dof_damping[d + 3 : d + 6] = x.hydro.rotational_damping

    # -- Plant interface ---------------------------------------------------------------------

    def poses(self) -> np.ndarray:
        """Return the true horizontal poses, shape (n, 3): x [m], y [m], heading [rad]."""
        pos, rot = self._pose()
        return np.column_stack([pos[:, 0], pos[:, 1], np.arctan2(rot[:, 1, 0], rot[:, 0, 0])])

    def depths(self) -> np.ndarray:
        """Return the true depths of the centres of buoyancy, shape (n,) [m, positive down]."""
        return -self.data.qpos[self._qadr + 2].copy()

    def set_command(self, i: int, command) -> None:
        """Hold ``command`` (rudder rad, battery m, pump cc) on vehicle ``i``, clipped to limits."""
        c = np.asarray(command, float)
        if c.shape != (3,) or not np.isfinite(c.sum()):
            raise ValueError(f"command of {self.names[i]} must be 3 finite numbers, got {command}")
        np.minimum(np.maximum(c, self._lo[i]), self._hi[i], out=self._command[i])

    def set_commands(self, commands) -> None:
        """Hold ``commands`` (n, 3) on every vehicle, as :meth:`set_command` does for one."""
        c = np.asarray(commands, float)
        if c.shape != self._command.shape:
            raise ValueError(f"commands must have shape {self._command.shape}, got {c.shape}")
        if not np.isfinite(c.sum()):
            i = int(np.flatnonzero(~np.isfinite(c).all(axis=1))[0])
            raise ValueError(f"command of {self.names[i]} must be 3 finite numbers, got {c[i]}")
        np.minimum(np.maximum(c, self._lo), self._hi, out=self._command)

    def advance(self, dt: float) -> None:
        """Advance by ``dt`` seconds in physics steps; the clock never drifts from the sum."""
        self._t_target += dt
        timestep = self.model.opt.timestep
        steps = int(round((self._t_target - self.data.time) / timestep))
        hold = self._hold_steps()
        while steps > 0:
            stretch = min(steps, hold)
            self._steps(stretch)
            steps -= stretch
        d = self.data
        # a NaN or inf anywhere shows in the sum (so would finite values near 1e308: none occur)
        if not np.isfinite(d.qpos.sum() + d.qvel.sum()):
            self._not_finite()
        self.time = self.data.time
        self._integrate_water_track(dt)

    def fly(self, ticks: int, dt: float, controller: tuple, commands: np.ndarray) -> bool:
        """Fly ``ticks`` samples of the fleet's LOWCTRL, ``dt`` seconds each, in one call.

        What ``set_commands`` then ``advance(dt)``, ``ticks`` times over, does, to the bit, when
        the current is steady and varies with depth only (compiled code reads it as a table);
        otherwise nothing is done and False returned, and the caller goes tick by tick.

        Parameters
        ----------
        ticks : int
            Controller samples.
        dt : float
            Controller sample time [s].
        controller : tuple
            The arrays of :class:`controllers.lowctrl.FleetLowctrl` (states, gains, flight
            data, commands), as :func:`uuvsim.plant.mujoco_flight.fly` takes them.
        commands : ndarray (n, 3)
            Which of them the kernel writes the commands to (for the error message).

        Returns
        -------
        bool
            Whether the flight was done here.

        Raises
        ------
        ValueError
            A command was not finite (as ``set_commands`` raises); the vehicle is named.
        SimulationError
            MuJoCo reported an instability, or the state is not finite.
        """
        profile, water = self.current.depth_profile(), self.water_tables()
        if profile is None or water is None or not mujoco_kernels.MJ_STEP_ADDRESS:
            return False
        d = self.data
        tracking = self._track_xy is not None
        track_xy = self._track_xy if tracking else np.empty((0, 2))
        track_velocity = self._track_velocity if tracking else np.empty((0, 2))
        clock = (self._t_target, d.time, self._hold_steps())
        flight = (
            self._lo, self._hi, self._battery_q, *(np.asarray(a, float) for a in profile),
            track_xy, track_velocity, d.sensordata, self._altimeter_arguments(),
        )  # fmt: skip
        done, status, vehicle, self._t_target = mujoco_flight.fly(
            int(ticks), float(dt), clock, controller, flight, water,
            self._engine(), self.physics_arguments(),
        )  # fmt: skip
        self.time = d.time
        if status == mujoco_kernels.BAD_COMMAND:
            name, got = self.names[vehicle], commands[vehicle]
            raise ValueError(f"command of {name} must be 3 finite numbers, got {got}")
        if status == mujoco_kernels.UNSTABLE_STEP:
            self._check_warnings()
        if status == mujoco_kernels.NOT_FINITE:
            self._not_finite()
        return True

    def _not_finite(self):
        raise SimulationError(f"MuJoCo plant state is not finite at t = {self.data.time} s")

    def velocity_through_water(self) -> np.ndarray:
        """Horizontal velocity of each hull through the water, world frame (n, 2) [m/s]."""
        vel = self.data.qvel[self._vel_index[:, :2]]
        return vel - self._current

    # -- extra read-outs and fault hooks -----------------------------------------------------

    def set_actuator_freeze(self, i: int, frozen: bool = True, actuators=ACTUATORS) -> None:
        """Freeze (or release) actuators of vehicle ``i`` where they are, ignoring commands.

        Parameters
        ----------
        i : int
            Vehicle index.
        frozen : bool
            True to freeze, False to release.
        actuators : iterable of str
            Any of ``"rudder"``, ``"battery"``, ``"pump"``; all by default.
        """
        for a in actuators:
            if a not in ACTUATORS:
                raise ValueError(f"unknown actuator '{a}'; expected one of {ACTUATORS}")
            self._frozen[i, ACTUATORS.index(a)] = frozen

    def drop_weight(self, i: int) -> None:
        """Release vehicle ``i``'s emergency drop weight (ESCAPE); it cannot be undone.

        The weight is released by its own burn wire, so it works with frozen actuators: the
        vehicle gains :data:`DROP_WEIGHT_CC` of buoyancy at the nose and rises to the surface.
        """
        self._dropped[i] = DROP_WEIGHT_CC

    def weight_dropped(self, i: int) -> bool:
        """True once vehicle ``i`` has released its drop weight."""
        return bool(self._dropped[i] > 0)

    def actuator_limits(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Travel and rate of vehicle ``i``'s actuators, in command order.

        Returns
        -------
        low, high : ndarray, shape (3,)
            Travel limits (rudder rad, battery m, pump cc).
        rate : ndarray, shape (3,)
            Rate limits (rad/s, m/s, cc/s).
        """
        return self._lo[i].copy(), self._hi[i].copy(), self._rate[i].copy()

    def snapshot(self) -> dict:
        """Return the complete simulation state, for :meth:`restore` (linearisation, what-ifs)."""
        size = mujoco.mj_stateSize(self.model, mujoco.mjtState.mjSTATE_INTEGRATION)
        state = np.empty(size)
        mujoco.mj_getState(self.model, self.data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        return {
            "mujoco": state,
            "command": self._command.copy(),
            "setpoint": self._setpoint.copy(),
            "frozen": self._frozen.copy(),
            "dropped": self._dropped.copy(),
            "t_target": self._t_target,
            "current": self._current.copy(),
            "water": (self._rho.copy(), self._volume.copy()),
        }

    def restore(self, snap: dict) -> None:
        """Return to a state taken by :meth:`snapshot`."""
        mujoco.mj_setState(
            self.model, self.data, snap["mujoco"], mujoco.mjtState.mjSTATE_INTEGRATION
        )
        self._command[:] = snap["command"]
        self._setpoint[:] = snap["setpoint"]
        self._frozen[:] = snap["frozen"]
        self._dropped[:] = snap["dropped"]
        self._t_target = snap["t_target"]
        mujoco.mj_forward(self.model, self.data)
        if "current" in snap:
            self._current[:] = snap["current"]
        else:
            self._hold_current(0.0)
        if "water" in snap:
            self._rho[:], self._volume[:] = snap["water"]
        else:
            self._hold_water(0.0)
        self.time = self.data.time

    def vehicle_state(self, i: int) -> VehicleState:
        """Return the true state of vehicle ``i`` (see :class:`VehicleState`)."""
        pos, rot = self._pose()
        pos, rot = pos[i], rot[i]
        d = self._dadr[i]
        vg = self.data.qvel[d : d + 3].copy()
        omega = self.data.qvel[d + 3 : d + 6].copy()
        current = self._current[i].copy()
        vw = vg - np.array([current[0], current[1], 0.0])
        vb = rot.T @ vw
        speed = float(np.linalg.norm(vw))
        w_world = rot @ omega
        return VehicleState(
            time=self.data.time,
            position=pos.copy(),
            depth=-pos[2],
            altitude=pos[2] + self.seabed_depth_at(pos[0], pos[1]),
            roll=float(np.arctan2(rot[2, 1], rot[2, 2])),
            pitch=float(np.arcsin(np.clip(rot[2, 0], -1, 1))),
            heading=float(np.arctan2(rot[1, 0], rot[0, 0])),
            yaw_rate=float(w_world[2]),
            angular_velocity=omega,
            velocity_ground=vg,
            velocity_water=vw,
            velocity_body=vb,
            current=current,
            speed_through_water=speed,
            aoa=float(np.arctan2(-vb[2], vb[0])),
            sideslip=float(np.arcsin(np.clip(vb[1] / max(speed, 1e-9), -1, 1))),
            rudder=float(self.data.qpos[self._rudder_q[i]]),
            battery=float(self.data.qpos[self._battery_q[i]]),
            pump_cc=float(self._setpoint[i, 2]),
            command=self._command[i].copy(),
            frozen=tuple(bool(f) for f in self._frozen[i]),
        )

    def actuator_positions(self, i: int) -> np.ndarray:
        """Where vehicle ``i``'s actuators are now: rudder [rad], battery [m], pump [cc]."""
        return np.array(
            [
                self.data.qpos[self._rudder_q[i]],
                self.data.qpos[self._battery_q[i]],
                self._setpoint[i, 2],
            ]
        )

    def flight_data(self, i: int, out: np.ndarray | None = None) -> np.ndarray:
        """What LOWCTRL flies on, of vehicle ``i``, as one array (fast; called every tick).

        Parameters
        ----------
        i : int
            Vehicle index.
        out : ndarray, shape (len(FLIGHT_FIELDS),), optional
            Written in place if given.

        Returns
        -------
        ndarray
            The entries of :data:`~controllers.flight_data.FLIGHT_FIELDS`, as in
            :meth:`vehicle_state`.
        """
        if out is None:
            out = np.empty(len(FLIGHT_FIELDS))
        d = self.data
        altitude = mujoco_kernels.altimeter_reading(
            d.sensordata[self._altimeter[i]], self._altimeter_ok[i], self._altimeter_noise[i],
            self._noise_key, i, d.time, float(self.altimeter.range_m),
        )  # fmt: skip
        mujoco_kernels.flight_data(
            d.qpos, d.qvel, self._qadr[i], self._dadr[i], self._rudder_q[i], self._battery_q[i],
            self._current[i], self._setpoint[i, 2], altitude, out,
        )  # fmt: skip
        return out

    def flight_data_fleet(self, out: np.ndarray) -> np.ndarray:
        """:meth:`flight_data` of every vehicle, row ``i`` of ``out`` (n, len(FLIGHT_FIELDS))."""
        d = self.data
        mujoco_kernels.flight_data_fleet(
            (d.qpos, d.qvel, d.sensordata, d.time), self._qadr, self._dadr, self._rudder_q,
            self._battery_q, self._altimeter_arguments(), self._current,
            self._setpoint, out,
        )  # fmt: skip
        return out

    def sensor(self, i: int, name: str) -> np.ndarray:
        """Return the reading of MJCF sensor ``name`` (e.g. ``"imu_gyro"``) of vehicle ``i``."""
        return self.data.sensor(f"{self.names[i]}/{name}").data.copy()

    def body_id(self, i: int) -> int:
        """MuJoCo id of vehicle ``i``'s hull body (for cameras and rendering)."""
        return int(self._body[i])

    # -- physics -----------------------------------------------------------------------------

    def _pose(self):
        return mujoco_kernels.rotations(self.data.qpos, self._qadr)

    @property
    def current(self) -> CurrentField:
        """The ocean current; a new field is held at once where the vehicles are."""
        return self._field

    @current.setter
    def current(self, field: CurrentField) -> None:
        self._field = field
        if hasattr(self, "_current"):  # not during construction
            self._hold_current(0.0)

    def _hold_steps(self) -> int:
        """Physics steps per stretch of held current."""
        return max(int(round(CURRENT_HOLD_S / self.model.opt.timestep)), 1)

    def _hold_current(self, ahead: float) -> None:
        """Read the current where each vehicle will be ``ahead`` seconds on, and hold it."""
        d = self.data
        pos = d.qpos[self._pos_index] + ahead * d.qvel[self._vel_index]
        cu, cv = self.current.velocity(pos[:, 0], pos[:, 1], -pos[:, 2], d.time + ahead)
        self._current[:, 0], self._current[:, 1] = cu, cv

    def _hold_water(self, ahead: float) -> None:
        """Take the density and hull volume where each vehicle will be ``ahead`` seconds on."""
        if self.ocean is None:
            return
        d = self.data
        pos = d.qpos[self._pos_index] + ahead * d.qvel[self._vel_index]
        rho, temperature, pressure = self.ocean.water(pos[:, 0], pos[:, 1], -pos[:, 2],
                                                      d.time + ahead)  # fmt: skip
        self._rho[:] = rho
        self._volume[:] = self._volume0 * self.hull.volume_factor(pressure, temperature)

    def seabed_depth_at(self, x, y):
        """Depth of the seabed [m] under (x, y) [m]: the grid's over it, else the plane's."""
        gx, gy = self.seabed_slope
        plane = self.seabed_depth + gx * x + gy * y
        if self.bathymetry is None:
            return plane
        over = self.bathymetry.covers(x, y)
        return np.where(over, self.bathymetry.depth_at(x, y), plane)

    def _altimeter_arguments(self) -> tuple:
        """The altimeters as the compiled flight data read them (:func:`altimeter_reading`)."""
        return (
            self._altimeter, self._altimeter_ok, self._altimeter_noise, self._noise_key,
            float(self.altimeter.range_m),
        )  # fmt: skip

    def set_altimeter_failed(self, i: int, failed: bool = True) -> None:
        """Fault injection: vehicle ``i``'s altimeter finds no bottom (it reads -1)."""
        self._altimeter_ok[i] = not failed

    def on_the_bottom(self) -> np.ndarray:
        """(n,) bool: which vehicles touch the seabed now (MuJoCo's contacts)."""
        touching = np.zeros(len(self.names), bool)
        d = self.data
        for c in range(d.ncon):
            g1, g2 = d.contact.geom1[c], d.contact.geom2[c]
            for bed, other in ((g1, g2), (g2, g1)):
                if bed not in self._seabed_geoms:
                    continue
                if self._geom_vehicle[other] >= 0:
                    touching[self._geom_vehicle[other]] = True
        return touching

    def mass(self, i: int) -> float:
        """Vehicle ``i``'s mass [kg], moving parts included."""
        return float(self.model.body_subtreemass[self._body[i]])

    def hull_volume(self, i: int) -> float:
        """Vehicle ``i``'s hull volume at zero pump [m^3] at the surface and the hull's T0.

        Neutral in ``rho``, or at ``ballast_depth`` of the ocean when one was given.
        """
        return float(self._volume0[i])

    def water_at(self, i: int) -> tuple[float, float]:
        """(density [kg/m^3], zero-pump hull volume [m^3]) where vehicle ``i`` is.

        As the physics holds them for the last stretch of steps.
        """
        return float(self._rho[i]), float(self._volume[i])

    def water_tables(self) -> tuple | None:
        """The ocean as the compiled flight reads it (empty tables: the constant tank).

        None for water that is not a table over depth (a gridded ocean: flown tick by tick).
        """
        h = self.hull
        tables = self.ocean.tables() if self.ocean is not None else (np.empty(0),) * 4
        if tables is None:
            return None
        return (
            *tables, self._volume0, float(h.compressibility), float(h.thermal_expansion),
            float(h.reference_temperature),
        )  # fmt: skip

    def _engine(self) -> tuple:
        """MuJoCo as the compiled kernels call it: mj_step, the model, the data, the warnings."""
        return (
            mujoco_kernels.MJ_STEP_ADDRESS, self.model._address, self.data._address,
            self._warnings, self._unstable,
        )  # fmt: skip

    def physics_arguments(self) -> tuple:
        """The arguments of :func:`~uuvsim.plant.mujoco_kernels.apply_forces`, for compiled callers.

        Views of MuJoCo's buffers and of the plant's own arrays, in that function's order;
        read afresh (cheap) for every call, as the plant itself does.
        """
        d, m = self.data, self.model
        return (
            d.qpos, d.qvel, d.ctrl, d.qfrc_applied, float(m.opt.timestep),
            self._qadr, self._dadr, self._rudder_q, self._act,
            self._command, self._setpoint, self._rate, self._frozen, self._dropped,
            self._volume, self._current, self._params, self._radius, self._rho,
        )  # fmt: skip

    def _steps(self, steps: int) -> None:
        """``steps`` physics steps in the current at each vehicle's mid-stretch position.

        The current is read where each vehicle will be half-way through the stretch (from its
        present velocity), and held: second-order accurate in the stretch's length.
        """
        self._hold_current(0.5 * steps * self.model.opt.timestep)
        self._hold_water(0.5 * steps * self.model.opt.timestep)
        m, d, args = self.model, self.data, self.physics_arguments()
        if mujoco_kernels.MJ_STEP_ADDRESS:
            mujoco_kernels.advance_steps(self._engine(), steps, args)
            if self._warnings[self._unstable].any():  # raised on the last step too
                self._check_warnings()
        else:
            for _ in range(steps):
                mujoco_kernels.apply_forces(args)
                mujoco.mj_step(m, d)
            self._check_warnings()

    def _check_warnings(self) -> None:
        """Stop on MuJoCo's instability warnings (it would reset the state and go on)."""
        d = self.data
        for kind in UNSTABLE:
            if d.warning[kind].number > 0:
                raise SimulationError(
                    f"MuJoCo plant unstable before t = {d.time:.2f} s: {kind.name} "
                    f"(a NaN or a huge value in the state; try a smaller plant.timestep_s)"
                )
