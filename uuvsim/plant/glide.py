"""The steady-glide experiment: fly one MuJoCo glider at a fixed pitch and buoyancy change.

The buoyancy engine is set to the ballast, a PI controller holds the pitch with the moving
mass, and the glide is read once it is steady. Sign convention: positive ballast is a climb,
negative a dive; the pitch is given as a magnitude and takes the sign of the ballast (nose up
to climb, down to dive). At zero ballast the pitch is held as given.

Examples
--------
>>> result = fly_steady_glide(26.0, 230.0)  # doctest: +SKIP
>>> round(result.horizontal_speed, 2)  # doctest: +SKIP
0.31
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from controllers.pitch import PitchController
from uuvsim.errors import UserError
from uuvsim.plant.currents import CurrentField
from uuvsim.plant.mujoco import MODELS, MujocoPlant
from uuvsim.plant.ocean import Ocean, Water

CONTROL_PERIOD = 0.5  # s, sample time of the pitch controller
WINDOW = 30.0  # s, length of the window that must be steady
SPEED_TOL = 0.002  # m/s, allowed spread of the speed over the window
PITCH_TOL = np.radians(0.2)  # rad, allowed pitch error over the window
MAX_TIME = 900.0  # s, give up after this much simulated time
START_DEPTH = 60.0  # m, for dives and level runs; climbs start at SEABED - START_DEPTH
SEABED = 2000.0  # m, deep enough for any glide of MAX_TIME


@dataclass(frozen=True)
class GlideResult:
    """Steady glide figures (through the water unless said otherwise).

    Angles in degrees: pitch positive nose up, glide angle positive climbing, angle of attack
    = pitch - glide angle. Speeds in m/s; vertical speed positive up.
    """

    pitch_deg: float
    glide_angle_deg: float
    aoa_deg: float
    speed_through_water: float
    horizontal_speed: float
    vertical_speed: float
    settle_s: float
    ballast_cc: float
    ground_velocity: tuple[float, float, float]  # m/s, over ground (x, y, z)
    depth_m: float = 0.0  # mean depth of the steady window
    density_kg_m3: float = 0.0  # of the water there
    hull_volume_l: float = 0.0  # displaced at zero pump there (the hull compressed, expanded)

    def to_dict(self) -> dict:
        """Return the result as a plain dictionary (for JSON)."""
        return asdict(self)


def _target_pitch(pitch_deg: float, ballast_cc: float) -> float:
    if ballast_cc == 0:
        return np.radians(pitch_deg)
    sign = np.sign(ballast_cc)
    if pitch_deg < 0 < ballast_cc:
        raise UserError(
            f"pitch {pitch_deg} deg with ballast {ballast_cc} cc: a climb needs nose up; "
            "give the pitch as a magnitude, the sign of the ballast picks climb or dive"
        )
    return sign * np.radians(abs(pitch_deg))


def fly_steady_glide(
    pitch_deg: float,
    ballast_cc: float,
    current: tuple[float, float] = (0.0, 0.0),
    model: str = "slocum",
    timestep: float = 0.05,
    max_time: float = MAX_TIME,
    depth: float | None = None,
    ocean: Ocean | None = None,
) -> GlideResult:
    """Fly one glider until its glide is steady and return the figures.

    Parameters
    ----------
    pitch_deg : float
        Pitch to hold [deg]; see the module's sign convention.
    ballast_cc : float
        Buoyancy-engine volume change [cc], positive to climb.
    current : (float, float)
        Uniform current (east, north) [m/s].
    model : str
        Vehicle model name.
    timestep : float
        Physics time step [s].
    max_time : float
        Simulated time after which an unsteady glide is an error [s].
    depth : float, optional
        Depth to start the glide at [m]; default 60 m for a dive, 60 m above the seabed for a
        climb (the figures are those of the steady window, whose mean depth is reported).
    ocean : Ocean, optional
        Stratified water and a compressible hull; default the constant-density tank.

    Returns
    -------
    GlideResult
    """
    limit = MODELS[model].pump_limit if model in MODELS else np.inf
    if abs(ballast_cc) > limit:
        raise UserError(f"ballast {ballast_cc} cc exceeds the {model} pump limit of ±{limit} cc")
    if not 0 <= abs(pitch_deg) < 80:
        raise UserError(f"pitch {pitch_deg} deg: expected a magnitude below 80 deg")
    target = _target_pitch(pitch_deg, ballast_cc)
    if depth is None:
        depth = SEABED - START_DEPTH if ballast_cc > 0 else START_DEPTH
    elif not 0 < depth < SEABED:
        raise UserError(f"depth {depth} m: expected 0 < depth < {SEABED:g} m")
    field = CurrentField.from_config({"kind": "uniform", "u": current[0], "v": current[1]})
    plant = MujocoPlant(
        [("glider", model, 0.0, 0.0, 0.0, depth)],
        field,
        timestep=timestep,
        seabed_depth=SEABED,
        water=None if ocean is None else Water(ocean),
    )
    control = PitchController()
    n_window = int(round(WINDOW / CONTROL_PERIOD))
    log = []  # (time, pitch, speed, water velocity (3), position (3))
    while plant.time < max_time:
        s = plant.vehicle_state(0)
        battery = control(target, s.pitch, CONTROL_PERIOD)
        plant.set_command(0, [0.0, battery, ballast_cc])
        plant.advance(CONTROL_PERIOD)
        s = plant.vehicle_state(0)
        density, volume = plant.water_at(0)
        log.append(
            (s.time, s.pitch, s.speed_through_water, *s.velocity_water, *s.position, density,
             volume)
        )  # fmt: skip
        if len(log) > n_window and abs(s.pump_cc - ballast_cc) < 1e-9:
            w = np.array(log[-n_window - 1 :])
            steady_speed = np.ptp(w[:, 2]) < SPEED_TOL
            steady_pitch = np.max(np.abs(w[:, 1] - target)) < PITCH_TOL
            if steady_speed and steady_pitch:
                return _result(w, ballast_cc)
    raise UserError(
        f"glide at pitch {pitch_deg} deg and {ballast_cc} cc did not settle in {max_time} s"
    )


def _result(w: np.ndarray, ballast_cc: float) -> GlideResult:
    """Figures averaged over the steady window ``w`` (rows of the experiment's log)."""
    t, pitch, speed = w[:, 0], w[:, 1].mean(), w[:, 2].mean()
    vx, vy, vz = w[:, 3:6].mean(axis=0)
    horizontal = float(np.hypot(vx, vy))
    glide = np.arctan2(vz, horizontal)
    ground = (w[-1, 6:9] - w[0, 6:9]) / (t[-1] - t[0])
    return GlideResult(
        pitch_deg=float(np.degrees(pitch)),
        glide_angle_deg=float(np.degrees(glide)),
        aoa_deg=float(np.degrees(pitch - glide)),
        speed_through_water=float(speed),
        horizontal_speed=horizontal,
        vertical_speed=float(vz),
        settle_s=float(t[0]),
        ballast_cc=float(ballast_cc),
        ground_velocity=tuple(float(g) for g in ground),
        depth_m=float(-w[:, 8].mean()),
        density_kg_m3=float(w[:, 9].mean()),
        hull_volume_l=float(1e3 * w[:, 10].mean()),
    )
