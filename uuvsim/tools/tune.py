"""Tuning LOWCTRL against the MuJoCo glider: linearise, design, check on the nonlinear plant.

Pipeline (:func:`tune`):

1. **Trim.** Fly one glider to a steady glide (dive and climb at ``glide_pitch_deg`` and
   ``TRIM_PUMP_CC``) with the pitch held by the moving mass.
2. **Linearise.** Central finite differences of the plant's one-LOWCTRL-sample map
   x[k+1] = F(x[k], u[k]) (physics steps with the hydrodynamic forces recomputed at every step;
   ``mujoco.mjd_transitionFD`` would hold the applied forces fixed and so miss the
   hydrodynamics). The state is MuJoCo's tangent state (joint positions via
   ``mj_integratePos`` / ``mj_differentiatePos``, velocities); the inputs are rudder, battery
   and pump; the outputs heading, yaw rate, horizontal speed through water, pitch, depth. The
   result is a discrete python-control ``StateSpace`` with sample time ``dt``.
3. **Channels.** The pitch PID closes the battery loop; the heading channel is rudder ->
   (heading, yaw rate), the speed channel pump magnitude -> horizontal speed.
4. **Design.** Fixed-structure controllers as LOWCTRL implements them (heading: PI on the
   heading error + D on the yaw rate; speed: PI on the pump magnitude plus the steady-glide
   feed-forward), gains chosen on a grid: the fastest 2 % settling whose worst gain and phase
   margins over dive and climb meet :data:`MIN_PHASE_MARGIN_DEG` / :data:`MIN_GAIN_MARGIN_DB`
   and whose linear overshoot stays below :data:`MAX_LINEAR_OVERSHOOT`; for the heading, the
   first such candidate whose 30° step on the nonlinear plant (rudder saturation and rate limit
   included) overshoots by at most :data:`MAX_NONLINEAR_OVERSHOOT`.
5. **Check.** Step responses (rise time, overshoot, settling, steady-state error) of the linear
   design and of LOWCTRL on the nonlinear MuJoCo plant, side by side; Bode and step plots.

Examples
--------
>>> result = tune("slocum")  # doctest: +SKIP
>>> result.gains.heading.kp > 0  # doctest: +SKIP
True
"""

from __future__ import annotations

import itertools
from dataclasses import asdict, dataclass, field
from pathlib import Path

import control as ct
import mujoco
import numpy as np

from controllers.lowctrl import (
    Gains,
    GliderLowctrl,
    HeadingGains,
    PitchGains,
    SpeedGains,
    save_gains,
)
from controllers.pitch import PitchController
from uuvsim.errors import UserError
from uuvsim.plant.currents import CurrentField
from uuvsim.plant.mujoco import MODELS, MujocoPlant
from uuvsim.tools.tune_targets import MAX_LINEAR_OVERSHOOT as MAX_LINEAR_OVERSHOOT
from uuvsim.tools.tune_targets import MAX_NONLINEAR_OVERSHOOT as MAX_NONLINEAR_OVERSHOOT
from uuvsim.tools.tune_targets import MIN_GAIN_MARGIN_DB as MIN_GAIN_MARGIN_DB
from uuvsim.tools.tune_targets import MIN_PHASE_MARGIN_DEG as MIN_PHASE_MARGIN_DEG
from uuvsim.tools.tune_targets import DesignTargets
from uuvsim.units import FormationUnits

LOWCTRL_DT = 0.5  # s, LOWCTRL sample time designed for
PHYSICS_DT = 0.05  # s, physics step of the design and the checks
TRIM_PUMP_CC = 230.0  # cc, buoyancy magnitude of the trim glide (the nominal Slocum 200 m pump)
GLIDE_PITCH_DEG = 26.0  # deg, pitch of the trim glides (nominal Slocum flight)
TRIM_TIME = 300.0  # s, flown before linearising (the validation glides settle in about 60 s)
SEABED = 2000.0  # m, far below anything flown here
START_DEPTH = 60.0  # m, dives start here, climbs this far above the seabed
EPS_STATE = 1e-6  # finite-difference step of the states (m, rad, m/s, rad/s)
EPS_INPUT = (1e-4, 1e-5, 0.01)  # and of the inputs (rad, m, cc): below one physics step's rate
PITCH_GAINS = PitchGains(kp=0.03, ki=0.004, kd=0.1, glide_pitch_deg=GLIDE_PITCH_DEG)

HEADING_STEP_DEG = 30.0  # deg, the heading step the design is checked with
SPEED_STEP = 0.05  # m/s, up from the trim speed: inside the envelope
HEADING_RUN = 120.0  # s, flown after the heading step
SPEED_RUN = 240.0  # s, flown after the speed step
PRE_STEP = 60.0  # s, flown at the trim before a nonlinear step
# Slowest glide flown: 0.093 m/s horizontal at 26 deg. Full rudder still turns the glider at
# about 2.6 deg/s there, above the 2 deg/s a formation asks for.
MIN_PUMP_CC = 20.0  # cc
MAX_PUMP_CC = 450.0  # cc, fastest (0.44 m/s), leaving the last 50 cc of the pump as margin
MAX_TURN_RATE_DEG_S = 3.0  # deg/s, about half the full-rudder turn rate at nominal speed

OUTPUTS = ("heading", "yaw_rate", "speed", "pitch", "depth")
INPUTS = ("rudder", "battery", "pump")
# Design grids: proportional, derivative (rate) and integral time of the heading PID, and
# proportional and integral time of the speed PI.
HEADING_KP = (0.6, 0.8, 1.0, 1.3, 1.6, 2.0, 2.5, 3.0)  # rad/rad
HEADING_KD = (2.0, 3.0, 4.0, 6.0, 8.0, 10.0)  # rad/(rad/s)
HEADING_TI = (120.0, 240.0, 480.0)  # s; slow: the heading is already an integrator
SPEED_KP = (100.0, 200.0, 400.0, 700.0, 1000.0, 1500.0)  # cc/(m/s)
SPEED_TI = (10.0, 20.0, 40.0, 80.0)  # s
SPEED_TAU = (0.0, 5.0, 10.0, 20.0)  # s, reference pre-filter (the pump's own step overshoots)
SPEED_SETTLING = 0.05  # settling band of the speed step (2 % of 0.05 m/s is below the noise)


@dataclass
class Trim:
    """A steady glide: the plant in it and the inputs that hold it."""

    plant: MujocoPlant
    inputs: np.ndarray  # rudder rad, battery m, pump cc
    speed: float  # m/s, through water
    horizontal_speed: float  # m/s
    direction: str  # "dive" or "climb"


@dataclass
class StepFigures:
    """Step-response figures of one channel (times in s, overshoot in %)."""

    rise_time: float
    overshoot: float
    settling_time: float
    steady_state_error: float  # in the channel's unit (deg or m/s)

    def as_dict(self) -> dict:
        """The figures as a plain dictionary."""
        return {k: float(v) for k, v in self.__dict__.items()}


@dataclass
class Loop:
    """A designed loop: its margins and its steps (linear and nonlinear)."""

    gain_margin_db: float  # worst over dive and climb
    phase_margin_deg: float
    crossover_rad_s: float
    linear: StepFigures
    nonlinear: StepFigures | None = None
    linear_response: tuple = ()  # (t, y) of the linear step, in the step's unit
    nonlinear_response: tuple = ()  # (t, y) of the MuJoCo step


@dataclass
class TuneResult:
    """Everything ``uuvsim tune`` reports."""

    gains: Gains
    heading: Loop
    speed: Loop
    models: dict = field(default_factory=dict)  # direction -> linear StateSpace of the glider
    loops: dict = field(default_factory=dict)  # (channel, direction) -> loop transfer function
    files: list = field(default_factory=list)


# -- trim and linearisation ------------------------------------------------------------------


def trim(vehicle: str = "slocum", direction: str = "dive") -> Trim:
    """Fly one glider to a steady glide and return the plant in it.

    Parameters
    ----------
    vehicle : str
        Vehicle model.
    direction : {"dive", "climb"}
        Sign of the glide.
    """
    if vehicle not in MODELS:
        raise UserError(f"unknown vehicle model '{vehicle}'; known models: {', '.join(MODELS)}")
    sign = -1.0 if direction == "dive" else 1.0
    depth = START_DEPTH if direction == "dive" else SEABED - START_DEPTH
    plant = MujocoPlant(
        [("glider", vehicle, 0.0, 0.0, 0.0, depth)], timestep=PHYSICS_DT, seabed_depth=SEABED
    )
    pitch = PitchController(kp=PITCH_GAINS.kp, ki=PITCH_GAINS.ki, kd=PITCH_GAINS.kd)
    target = sign * np.radians(GLIDE_PITCH_DEG)
    for _ in range(int(TRIM_TIME / LOWCTRL_DT)):
        battery = pitch(target, plant.vehicle_state(0).pitch, LOWCTRL_DT)
        plant.set_command(0, [0.0, battery, sign * TRIM_PUMP_CC])
        plant.advance(LOWCTRL_DT)
    s = plant.vehicle_state(0)
    return Trim(
        plant=plant,
        inputs=np.array([0.0, battery, sign * TRIM_PUMP_CC]),
        speed=s.speed_through_water,
        horizontal_speed=float(np.hypot(*s.velocity_water[:2])),
        direction=direction,
    )


def _outputs(plant: MujocoPlant) -> np.ndarray:
    s = plant.vehicle_state(0)
    return np.array([s.heading, s.yaw_rate, np.hypot(*s.velocity_water[:2]), s.pitch, s.depth])


def _set_state(plant: MujocoPlant, base: dict, dx: np.ndarray) -> None:
    plant.restore(base)
    m, d = plant.model, plant.data
    qpos = d.qpos.copy()
    mujoco.mj_integratePos(m, qpos, dx[: m.nv], 1.0)
    d.qpos[:] = qpos
    d.qvel[:] += dx[m.nv :]


def _state_difference(plant: MujocoPlant, a: tuple, b: tuple) -> np.ndarray:
    """The tangent-space difference b - a of states a, b = (qpos, qvel)."""
    dq = np.zeros(plant.model.nv)
    mujoco.mj_differentiatePos(plant.model, dq, 1.0, a[0], b[0])
    return np.concatenate([dq, b[1] - a[1]])


def linearise(t: Trim, dt: float = LOWCTRL_DT) -> ct.StateSpace:
    """Linearise the glider's sample map about the trim ``t`` by central differences.

    Returns
    -------
    control.StateSpace
        Discrete (sample time ``dt``), inputs :data:`INPUTS`, outputs :data:`OUTPUTS`; the
        state is the tangent state of the plant (``2 nv``).
    """
    plant = t.plant
    base = plant.snapshot()
    nv = plant.model.nv
    nx = 2 * nv

    def step(dx, du):
        _set_state(plant, base, dx)
        plant.set_command(0, t.inputs + du)
        plant.advance(dt)
        return plant.data.qpos.copy(), plant.data.qvel.copy()

    def output(dx):
        _set_state(plant, base, dx)
        return _outputs(plant)

    a = np.zeros((nx, nx))
    c = np.zeros((len(OUTPUTS), nx))
    for j in range(nx):
        e = np.zeros(nx)
        e[j] = EPS_STATE
        a[:, j] = _state_difference(plant, step(-e, 0), step(e, 0)) / (2 * EPS_STATE)
        dy = output(e) - output(-e)
        dy[0] = np.angle(np.exp(1j * dy[0]))  # heading difference across +-pi
        c[:, j] = dy / (2 * EPS_STATE)
    b = np.zeros((nx, len(INPUTS)))
    zero = np.zeros(nx)
    for j, eps in enumerate(EPS_INPUT):
        du = np.zeros(len(INPUTS))
        du[j] = eps
        b[:, j] = _state_difference(plant, step(zero, -du), step(zero, du)) / (2 * eps)
    plant.restore(base)
    return ct.ss(
        a,
        b,
        c,
        np.zeros((len(OUTPUTS), len(INPUTS))),
        dt,
        inputs=list(INPUTS),
        outputs=list(OUTPUTS),
        name=f"glider_{t.direction}",
    )


def pitch_pid(gains: PitchGains, dt: float = LOWCTRL_DT) -> ct.TransferFunction:
    """The pitch PID of :class:`~controllers.pitch.PitchController` as battery = K(z) pitch.

    With the pitch target fixed, the controller's battery command is
    kp y + ki dt sum(y) + kd (y[k] - y[k-1]) / dt (the signs of its error cancel).
    """
    z = ct.tf([1.0, 0.0], [1.0], dt)
    return gains.kp + gains.ki * dt * z / (z - 1) + gains.kd * (z - 1) / (z * dt)


def close_pitch_loop(model: ct.StateSpace, gains: PitchGains = PITCH_GAINS) -> ct.StateSpace:
    """Close battery <- pitch with the pitch PID; inputs rudder, pump; outputs as ``model``."""
    k = ct.tf2ss(pitch_pid(gains, model.dt), inputs="pitch", outputs="battery", name="pitch_pid")
    return ct.interconnect(
        [model, k],
        inplist=["rudder", "pump"],
        outlist=list(OUTPUTS),
        inputs=["rudder", "pump"],
        outputs=list(OUTPUTS),
        name=model.name + "_cl",
    )


def _subspace(m: np.ndarray, tol: float) -> np.ndarray:
    """Orthonormal basis of the range of ``m`` (columns), to relative tolerance ``tol``."""
    u, sv, _ = np.linalg.svd(m, full_matrices=False)
    return u[:, sv > tol * sv[0]]


def reduce(sys: ct.StateSpace, tol: float = 1e-7) -> ct.StateSpace:
    """Minimal realisation of ``sys`` without slycot: drop unobservable, then uncontrollable modes.

    The observable part is the orthogonal complement of the kernel of the observability matrix,
    the controllable part the range of the controllability matrix; both kernels/ranges are
    A-invariant, so the projections are exact (e.g. the glider's east and north position, which
    nothing depends on, go).
    """
    a, b, c, d = sys.A, sys.B, sys.C, sys.D
    n = a.shape[0]
    obs = np.vstack([c @ np.linalg.matrix_power(a, k) for k in range(n)])
    v = _subspace(obs.T, tol)
    a, b, c = v.T @ a @ v, v.T @ b, c @ v
    n = a.shape[0]
    ctrb = np.hstack([np.linalg.matrix_power(a, k) @ b for k in range(n)])
    u = _subspace(ctrb, tol)
    a, b, c = u.T @ a @ u, u.T @ b, c @ u
    return ct.ss(a, b, c, d, sys.dt, inputs=sys.input_labels, outputs=sys.output_labels)


def _siso(sys: ct.StateSpace, out: str, inp: str) -> ct.StateSpace:
    return reduce(sys[sys.output_labels.index(out), sys.input_labels.index(inp)])


# -- design ----------------------------------------------------------------------------------


def _pi(kp: float, ki: float, dt: float) -> ct.StateSpace:
    """The PI kp + ki * (integral of the previous samples), as LOWCTRL integrates.

    A state-space model: products of transfer functions of this order lose accuracy.
    """
    return ct.ss([[1.0]], [[dt]], [[ki]], [[kp]], dt)


def _prefilter(tau: float, dt: float) -> ct.StateSpace:
    """LOWCTRL's first-order speed-reference filter (backward Euler), unity gain."""
    a = dt / (tau + dt)
    return ct.ss([[1.0 - a]], [[a]], [[1.0 - a]], [[a]], dt)


def margins(loop: ct.StateSpace, n: int = 4000) -> tuple[float, float, float]:
    """Gain margin [dB], phase margin [deg] and crossover frequency [rad/s] of a loop.

    From the frequency response on a log grid up to the Nyquist frequency. With the heading's
    integrator and the PI's, the phase starts at -180 deg, so python-control's
    ``stability_margins`` may report the gain-*reduction* margin of a low-frequency phase
    crossing; here the gain margin is the usual one, the gain *increase* to instability (phase
    crossings where ``|L| < 1``). The phase margin is the smallest over all gain crossovers,
    the crossover the highest.
    """
    nyquist = np.pi / loop.dt
    w = np.logspace(-4, np.log10(nyquist * 0.999), n)
    resp = np.squeeze(loop(np.exp(1j * w * loop.dt)))
    mag, phase = np.abs(resp), np.unwrap(np.angle(resp))
    gm = np.inf
    # Phase crossings of -180 (mod 360) deg where the gain is below one.
    k = np.floor((phase + np.pi) / (2 * np.pi))
    for i in np.nonzero(np.diff(k))[0]:
        if mag[i] < 1:
            gm = min(gm, 1 / mag[i])
    if mag[-1] < 1 and np.abs(np.angle(resp[-1]) - np.pi) < 1e-6:
        gm = min(gm, 1 / mag[-1])
    pm, wc = np.inf, 0.0
    for i in np.nonzero(np.diff(np.sign(mag - 1)))[0]:
        margin = np.degrees(np.angle(resp[i])) + 180.0
        margin = (margin + 180.0) % 360.0 - 180.0
        pm, wc = min(pm, margin), max(wc, w[i])
    return float(20 * np.log10(gm)), float(pm), float(wc)


def _closed_loop_stable(loop) -> bool:
    cl = ct.feedback(loop, 1)
    return bool(np.all(np.abs(cl.poles()) < 1 - 1e-9))


def _linear_step(sys, horizon: float, scale: float) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, horizon + sys.dt / 2, sys.dt)
    resp = ct.step_response(sys, t)
    return resp.time, scale * np.squeeze(resp.outputs)


def step_figures(
    t: np.ndarray, y: np.ndarray, target: float, settling: float = 0.02
) -> StepFigures:
    """Rise time (10-90 %), overshoot [%], settling time and steady-state error of a step.

    ``y`` starts at 0 and the reference steps to ``target`` at ``t = 0``; the settling time is
    the last entry into the band of ``settling`` times the step around ``target``.
    """
    t, y = np.asarray(t), np.asarray(y)
    info = ct.step_info(y, t, final_output=target, SettlingTimeThreshold=settling)
    final = float(np.mean(y[-max(len(y) // 10, 1) :]))
    return StepFigures(
        rise_time=float(info["RiseTime"]),
        overshoot=float(max(info["Overshoot"], 0.0)),
        settling_time=float(info["SettlingTime"]),
        steady_state_error=float(target - final),
    )


def _worst_margins(loops: list) -> tuple[float, float, float] | None:
    """The smallest gain and phase margins and the highest crossover of ``loops``.

    None if one of them is unstable in closed loop.
    """
    worst_gm, worst_pm, wc = np.inf, np.inf, 0.0
    for loop in loops:
        if not _closed_loop_stable(loop):
            return None
        gm, pm, w = margins(loop)
        worst_gm, worst_pm, wc = min(worst_gm, gm), min(worst_pm, pm), max(wc, w)
    return worst_gm, worst_pm, wc


def _judged(worst: tuple, figures: StepFigures, t, y) -> dict:
    """What a candidate is judged by: its worst margins, its linear step and that step."""
    gm, pm, wc = worst
    return {"gm": gm, "pm": pm, "wc": wc, "figures": figures, "response": (t, y)}


def _heading_candidates(
    channels: dict, dt: float, grid: tuple, targets: DesignTargets
) -> list[dict]:
    """Heading PIDs meeting the margins, fastest linear settling first."""
    found = []
    for kp, kd, ti in itertools.product(*grid):
        ki = kp / ti
        loops = [_pi(kp, ki, dt) * p_psi + kd * p_r for p_psi, p_r in channels.values()]
        worst = _worst_margins(loops)
        if worst is None or not targets.meets(*worst):
            continue
        p_psi, p_r = channels["dive"]
        loop = _pi(kp, ki, dt) * p_psi + kd * p_r
        closed = _pi(kp, ki, dt) * p_psi * ct.feedback(1, loop)
        t, y = _linear_step(closed, HEADING_RUN, HEADING_STEP_DEG)
        figures = step_figures(t, y, HEADING_STEP_DEG)
        if figures.overshoot > targets.overshoot_pct or not np.isfinite(figures.settling_time):
            continue
        found.append({"kp": kp, "kd": kd, "ki": ki, **_judged(worst, figures, t, y)})
    found.sort(key=lambda c: (c["figures"].settling_time, c["figures"].rise_time))
    return found


def _speed_candidates(
    channels: dict, ff_slope: float, dt: float, grid: tuple, targets: DesignTargets
) -> list[dict]:
    """Speed PIs meeting the margins, fastest linear settling first."""
    found = []
    for kp, ti, tau in itertools.product(*grid):
        ki = kp / ti
        worst = _worst_margins([_pi(kp, ki, dt) * p_v for p_v in channels.values()])
        if worst is None or not targets.meets(*worst):
            continue
        p_v = channels["dive"]
        c = _pi(kp, ki, dt)
        closed = _prefilter(tau, dt) * (c + ff_slope) * p_v * ct.feedback(1, c * p_v)
        t, y = _linear_step(closed, SPEED_RUN, SPEED_STEP)
        figures = step_figures(t, y, SPEED_STEP, SPEED_SETTLING)
        if figures.overshoot > targets.overshoot_pct or not np.isfinite(figures.settling_time):
            continue
        found.append({"kp": kp, "ki": ki, "tau": tau, **_judged(worst, figures, t, y)})
    found.sort(key=lambda c: (c["figures"].settling_time, c["figures"].rise_time))
    return found


# -- nonlinear checks ------------------------------------------------------------------------


def heading_step(
    gains: Gains,
    step_deg: float = HEADING_STEP_DEG,
    current: tuple[float, float] = (0.0, 0.0),
    track: str = "heading",
    run: float = HEADING_RUN,
    physics_dt: float = PHYSICS_DT,
    pre: float = PRE_STEP,
    known_current: tuple[float, float] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """A heading (or course) step flown by LOWCTRL on the MuJoCo glider.

    The glider dives from 20 m heading east at its trim speed; after ``pre`` seconds the
    reference steps by ``step_deg``. Returns time after the step [s] and the heading (course)
    change [deg]. ``known_current`` [m/s] is the current LOWCTRL is told (default: the true
    one, as after a surfacing in this steady water).
    """
    field = CurrentField.from_config({"kind": "uniform", "u": current[0], "v": current[1]})
    plant = MujocoPlant(
        [("glider", gains.vehicle, 0.0, 0.0, 0.0, 20.0)],
        field,
        timestep=physics_dt,
        seabed_depth=SEABED,
    )
    ctrl = GliderLowctrl(
        plant, 0, FormationUnits(), gains=gains, depth_band=(10.0, SEABED - 100), track=track
    )
    speed = gains.speed.k_horizontal * np.sqrt(TRIM_PUMP_CC)
    ctrl.set_reference(0.0, speed)
    known = np.asarray(current if known_current is None else known_current, float)
    ctrl.set_current(known * ctrl.units.sample_s / ctrl.units.length_m)

    def measure():
        s = plant.vehicle_state(0)
        return s.heading if track == "heading" else np.arctan2(*s.velocity_ground[1::-1])

    ts, ys = [], []
    n_pre, n_run = int(round(pre / ctrl.dt)), int(round(run / ctrl.dt))
    for k in range(n_pre + n_run):
        if k == n_pre:
            start = measure()
            ctrl.set_reference(start + np.radians(step_deg), speed)
        plant.set_command(0, ctrl.tick())
        plant.advance(ctrl.dt)
        if k >= n_pre:
            ts.append((k + 1 - n_pre) * ctrl.dt)
            ys.append(np.degrees(np.angle(np.exp(1j * (measure() - start)))))
    return np.concatenate([[0.0], ts]), np.concatenate([[0.0], ys])


def speed_step(
    gains: Gains,
    step: float = SPEED_STEP,
    run: float = SPEED_RUN,
    physics_dt: float = PHYSICS_DT,
    pre: float = PRE_STEP * 2,
) -> tuple[np.ndarray, np.ndarray, float]:
    """A horizontal-speed step flown by LOWCTRL on the MuJoCo glider, in a long dive.

    Returns time after the step [s], the horizontal speed through water minus its value at
    the step [m/s], and that starting speed.
    """
    plant = MujocoPlant(
        [("glider", gains.vehicle, 0.0, 0.0, 0.0, 20.0)], timestep=physics_dt, seabed_depth=SEABED
    )
    ctrl = GliderLowctrl(plant, 0, FormationUnits(), gains=gains, depth_band=(10.0, SEABED - 100))
    v0 = gains.speed.k_horizontal * np.sqrt(TRIM_PUMP_CC)
    ctrl.set_reference(0.0, v0)
    ts, ys = [], []
    n_pre, n_run = int(round(pre / ctrl.dt)), int(round(run / ctrl.dt))
    start = v0
    for k in range(n_pre + n_run):
        if k == n_pre:
            start = float(np.hypot(*plant.vehicle_state(0).velocity_water[:2]))
            ctrl.set_reference(0.0, v0 + step)
        plant.set_command(0, ctrl.tick())
        plant.advance(ctrl.dt)
        if k >= n_pre:
            ts.append((k + 1 - n_pre) * ctrl.dt)
            ys.append(np.hypot(*plant.vehicle_state(0).velocity_water[:2]) - start)
    # Measured from the speed at the step: the trim speed is held to the PI's accuracy.
    return np.concatenate([[0.0], ts]), np.concatenate([[0.0], ys]) + (start - v0), v0


# -- the pipeline ----------------------------------------------------------------------------


def tune(
    vehicle: str = "slocum",
    dt: float = LOWCTRL_DT,
    heading_grid: tuple = (HEADING_KP, HEADING_KD, HEADING_TI),
    speed_grid: tuple = (SPEED_KP, SPEED_TI, SPEED_TAU),
    stage=None,
    targets: DesignTargets | None = None,
) -> TuneResult:
    """Linearise the glider, design LOWCTRL's gains and check them on the MuJoCo plant.

    Parameters
    ----------
    vehicle : str
        Vehicle model.
    dt : float
        LOWCTRL sample time [s].
    heading_grid : (kp values, kd values, integral times)
        Candidates of the heading PID [rad/rad, rad s/rad, s].
    speed_grid : (kp values, integral times, pre-filter times)
        Candidates of the speed PI [cc s/m, s, s].
    stage : callable, optional
        Called with a few words as each stage begins (the whole takes about a minute).
    targets : DesignTargets, optional
        Margins, overshoots and bandwidth to meet (default: :class:`DesignTargets`'s).

    Returns
    -------
    TuneResult

    Raises
    ------
    UserError
        No candidate meets the margins (a changed model may need other design grids).
    """
    stage = stage or (lambda words: None)
    targets = targets or DesignTargets()
    stage("trimming the glider in steady dive and climb on MuJoCo")
    dive, models, heading_ch, speed_ch = _linearised_channels(vehicle, dt)
    k_h = dive.horizontal_speed / np.sqrt(TRIM_PUMP_CC)
    ff_slope = 2 * dive.horizontal_speed / k_h**2  # d/dv of (v / k_h)^2 at the trim, cc/(m/s)
    turn_gain = float(np.real(heading_ch["dive"][1].dcgain()))  # yaw rate per rudder, 1/s

    stage("designing the speed loop on the linearised glider")
    speed_found = _speed_candidates(speed_ch, ff_slope, dt, speed_grid, targets)
    if not speed_found:
        raise UserError(f"tune {vehicle}: no speed PI meets {targets}; relax the targets")
    sp = speed_found[0]
    speed_gains = SpeedGains(
        kp=sp["kp"], ki=sp["ki"], reference_tau=sp["tau"], k_horizontal=float(k_h),
        min_pump_cc=MIN_PUMP_CC, max_pump_cc=MAX_PUMP_CC,
    )  # fmt: skip

    stage("designing the heading loop")
    heading_found = _heading_candidates(heading_ch, dt, heading_grid, targets)
    stage("checking the heading candidates with 30 deg steps on MuJoCo")
    if not heading_found:
        raise UserError(f"tune {vehicle}: no heading PID meets {targets}; relax the targets")
    design = (vehicle, dt, turn_gain, dive.speed, speed_gains)
    chosen, nonlinear = _first_nonlinear_pass(heading_found[:12], design, targets)
    gains = _gains(vehicle, dt, chosen, turn_gain, dive.speed, speed_gains)
    heading = Loop(
        chosen["gm"], chosen["pm"], chosen["wc"], chosen["figures"], nonlinear[2],
        chosen["response"], nonlinear[:2],
    )  # fmt: skip
    stage("checking the speed loop with a step on MuJoCo")
    t, y, _ = speed_step(gains)
    speed = Loop(
        sp["gm"], sp["pm"], sp["wc"], sp["figures"],
        step_figures(t, y, SPEED_STEP, SPEED_SETTLING), sp["response"], (t, y),
    )  # fmt: skip
    loops = _open_loops(gains, heading_ch, speed_ch, dt)
    record = _design_record(heading, speed, targets, dive)
    gains = gains.model_copy(update={"design": record})
    return TuneResult(gains=gains, heading=heading, speed=speed, models=models, loops=loops)


def _linearised_channels(vehicle: str, dt: float):
    """The glider trimmed and linearised in dive and climb, and its heading and speed channels.

    Returns the dive's trim, the linear models, per direction the (heading, yaw rate) per
    rudder transfer functions and the speed per pump magnitude.
    """
    trims = {d: trim(vehicle, d) for d in ("dive", "climb")}
    models = {d: linearise(t, dt) for d, t in trims.items()}
    closed = {d: close_pitch_loop(m) for d, m in models.items()}
    heading_ch = {
        d: (_siso(c, "heading", "rudder"), _siso(c, "yaw_rate", "rudder"))
        for d, c in closed.items()
    }
    # The speed loop acts on the pump magnitude: in a dive more magnitude is more negative.
    speed_ch = {
        d: (-1.0 if d == "dive" else 1.0) * _siso(c, "speed", "pump") for d, c in closed.items()
    }
    return trims["dive"], models, heading_ch, speed_ch


def _open_loops(gains: Gains, heading_ch: dict, speed_ch: dict, dt: float) -> dict:
    """The open loops (controller times plant) of heading and speed, in dive and climb."""
    loops = {}
    for d in ("dive", "climb"):
        p_psi, p_r = heading_ch[d]
        loops[("heading", d)] = _pi(gains.heading.kp, gains.heading.ki, dt) * p_psi + (
            gains.heading.kd * p_r
        )
        loops[("speed", d)] = _pi(gains.speed.kp, gains.speed.ki, dt) * speed_ch[d]
    return loops


def _first_nonlinear_pass(candidates: list, design: tuple, targets: DesignTargets):
    """The first heading candidate whose 30 deg step on MuJoCo settles within the overshoot."""
    vehicle = design[0]
    for cand in candidates:
        gains = _gains(vehicle, design[1], cand, *design[2:])
        t, y = heading_step(gains)
        figures = step_figures(t, y, HEADING_STEP_DEG)
        if figures.overshoot <= targets.nonlinear_overshoot_pct and np.isfinite(
            figures.settling_time
        ):
            return cand, (t, y, figures)
    raise UserError(
        f"tune {vehicle}: no heading PID keeps the nonlinear 30 deg step within "
        f"{targets.nonlinear_overshoot_pct} % overshoot"
    )


def _design_record(heading: Loop, speed: Loop, targets: DesignTargets, dive) -> dict:
    """What the gains file keeps of the design: margins, targets and the trim designed at."""
    return {
        "heading": _record(heading, "deg"),
        "speed": _record(speed, "m/s"),
        "targets": asdict(targets),
        "trim": {
            "pitch_deg": GLIDE_PITCH_DEG,
            "pump_cc": TRIM_PUMP_CC,
            "speed_through_water_m_s": dive.speed,
            "horizontal_speed_m_s": dive.horizontal_speed,
        },
    }


def _gains(vehicle, dt, cand, turn_gain, design_speed, speed_gains) -> Gains:
    return Gains(
        vehicle=vehicle,
        dt=dt,
        heading=HeadingGains(
            kp=cand["kp"],
            ki=cand["ki"],
            kd=cand["kd"],
            turn_gain=turn_gain,
            design_speed=float(design_speed),
            max_turn_rate_deg_s=MAX_TURN_RATE_DEG_S,
        ),
        speed=speed_gains,
        pitch=PITCH_GAINS,
    )


def _record(loop: Loop, unit: str) -> dict:
    return {
        "gain_margin_db": loop.gain_margin_db,
        "phase_margin_deg": loop.phase_margin_deg,
        "crossover_rad_s": loop.crossover_rad_s,
        "step_unit": unit,
        "linear": loop.linear.as_dict(),
        "mujoco": loop.nonlinear.as_dict() if loop.nonlinear else None,
    }


def write_outputs(result: TuneResult, out: str | Path) -> list[Path]:
    """Write the gains file, a JSON report and the Bode and step plots into ``out``."""
    import json

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = [save_gains(result.gains, out / f"{result.gains.vehicle}.json")]
    report = out / "tune_report.json"
    report.write_text(json.dumps(result.gains.design, indent=2) + "\n")
    files.append(report)
    for channel in ("heading", "speed"):
        fig = plt.figure(figsize=(7, 6))
        loops = [result.loops[(channel, d)] for d in ("dive", "climb")]
        for sys, d in zip(loops, ("dive", "climb"), strict=True):
            sys.name = f"{channel} loop, {d}"
        # the decades that matter: from slower than any design to the Nyquist frequency, in dB;
        # the margins as the console gives them (python-control's differ for the heading loop,
        # whose integrators put a low-frequency phase crossing: see margins())
        omega = np.logspace(-4, np.log10(0.999 * np.pi / loops[0].dt), 600)
        ct.bode_plot(ct.frequency_response(loops, omega), dB=True, display_margins=False)
        loop = getattr(result, channel)
        plt.suptitle(
            f"LOWCTRL {channel} loop L(z)\ngain margin {loop.gain_margin_db:.1f} dB, phase "
            f"margin {loop.phase_margin_deg:.1f} deg, crossover {loop.crossover_rad_s:.3f} rad/s "
            "(worst of dive and climb)",
            fontsize=9,
        )
        path = out / f"bode_{channel}.png"
        plt.gcf().savefig(path, dpi=110)
        plt.close("all")
        files.append(path)
        loop = getattr(result, channel)
        fig, ax = plt.subplots(figsize=(7, 4))
        ax.plot(*loop.linear_response, label="linear design")
        ax.plot(*loop.nonlinear_response, label="MuJoCo plant")
        target = HEADING_STEP_DEG if channel == "heading" else SPEED_STEP
        ax.axhline(target, color="k", lw=0.6, ls="--")
        ax.set_xlabel("time after the step [s]")
        ax.set_ylabel("heading change [deg]" if channel == "heading" else "speed change [m/s]")
        ax.set_title(f"LOWCTRL {channel} step")
        ax.legend()
        ax.grid(alpha=0.3)
        path = out / f"step_{channel}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        files.append(path)
    result.files = files
    return files
