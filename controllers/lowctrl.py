"""LOWCTRL for a MuJoCo glider: heading, horizontal speed and a depth band.

FORMCTRL asks every sample Ts for a normalised (v, s, w): a surge movement per sample, a sway
(always 0: a glider cannot command it) and a yaw per sample. LOWCTRL flies it at its own, smaller
sample time (``dt``, a divisor of Ts) with the glider's three actuators:

* **Heading** (rudder). The heading reference ramps from the measured heading to heading + w over
  the sample, which is what FORMCTRL's unicycle model predicts. A PID acts on the heading error
  (derivative on the measured yaw rate, so a reference step does not kick the rudder), plus a
  feed-forward of the reference turn rate. The integral holds the heading against steady yaw
  moments (trim asymmetry, sheared currents). Gains are scheduled on the speed through water,
  since the rudder's yaw rate per radian grows with it. With ``track = "course"`` the loop
  instead steers the course over ground: the heading reference is the water-relative direction
  that, with the current the vehicle knows from its GPS fixes (:meth:`GliderLowctrl.set_current`),
  gives the wanted ground track.
* **Horizontal speed** (buoyancy engine, with the pitch held by the moving mass). The pump
  magnitude is the steady-glide feed-forward ``(v / k_h)^2`` (speed ∝ √buoyancy) plus a PI on
  the horizontal speed through the water; the sign of the pump follows the dive or climb. The
  pitch is held at ±``glide_pitch_deg`` by the PID of :class:`controllers.pitch.PitchController`.
* **Depth band**. Dive to the lower depth, climb to the upper, and inflect ahead of each limit
  by the distance the glider covers while the pump reverses, so the band is kept. The speed
  integrator is frozen while the pump reverses (the horizontal speed collapses then; integrating
  it would wind up). ``depth_target_m = 0`` surfaces the glider: a climb at the speed asked
  whose top is the surface (as a glider surfaces for its GPS fix), then float; ESCAPE climbs at
  full pump.
* **Limits**. Rudder, battery and pump commands are clipped to the model's travel and moved at
  most at its rate limits, as the plant does, so the anti-windup sees what is really applied.
* **Movement predicted**. ``set_setpoint`` returns as "applied" the forward movement the glider
  is predicted to fly over the coming sample rather than the commanded one: a small model of the
  dive cycle (the reference pre-filter, the pump at its rate limit, an inflection when the depth
  reaches the band less the reversal lead, and the horizontal speed lagging the steady glide of
  the pump volume) run from the vehicle's present depth, vertical speed, pump and speed. A speed
  step is flown only in part within a sample and an inflection costs the horizontal distance of
  the pump's reversal; a surfacing stops at the surface and floats until the pump is negative
  again (ESCAPE's climb is at full pump, some 0.46 m/s whatever FORMCTRL asked). FORMCTRL's
  knowledge and LOC's prior carry the estimates with this.
* **Faults and ESCAPE**. With a fault (set by the fault injector) LOWCTRL's built-in test
  reports it and its integrators stop; the plant freezes the actuators. ``emergency=True`` (ESCAPE)
  surfaces the vehicle; with failed actuators it releases the emergency drop weight.

Gains come from a JSON file written by ``uuvsim tune`` (``controllers/gains/<vehicle>.json`` is
the committed default), checked on load; a bad file raises :class:`GainsError`
naming the file and the field.

Examples
--------
>>> from uuvsim.plant.mujoco import MujocoPlant
>>> from uuvsim.units import FormationUnits
>>> plant = MujocoPlant([("g", "slocum", 0.0, 0.0, 0.0, 10.0)], timestep=0.05)
>>> ctrl = GliderLowctrl(plant, 0, FormationUnits(30.0, 30.0))
>>> applied = ctrl.set_setpoint([0.3, 0.0, 0.0], depth_target_m=30.0)
>>> for _ in range(4):
...     plant.set_command(0, ctrl.tick())
...     plant.advance(ctrl.dt)
>>> ctrl.mode
'dive'
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from controllers import lowctrl_core as core
from controllers.angles import wrap
from controllers.flight_data import FLIGHT_FIELDS

GAINS_DIR = Path(__file__).resolve().parent / "gains"  # committed default gains, per vehicle


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class HeadingGains(_Strict):
    """Heading loop on the rudder, at the design speed through water."""

    kp: float = Field(gt=0, description="rad rudder per rad heading error")
    ki: float = Field(ge=0, description="rad rudder per rad s of heading error")
    kd: float = Field(ge=0, description="rad rudder per rad/s of yaw-rate error")
    turn_gain: float = Field(gt=0, description="steady yaw rate per rad rudder at design speed")
    design_speed: float = Field(gt=0, description="speed through water of the design, m/s")
    schedule_min: float = Field(0.5, gt=0, description="smallest gain-schedule factor")
    schedule_max: float = Field(3.0, gt=0, description="largest gain-schedule factor")
    max_turn_rate_deg_s: float = Field(3.0, gt=0, description="turn rate FORMCTRL may ask for")


class SpeedGains(_Strict):
    """Horizontal-speed loop on the pump magnitude."""

    kp: float = Field(ge=0, description="cc per m/s of horizontal-speed error")
    ki: float = Field(ge=0, description="cc per m of horizontal-speed error (per m/s s)")
    reference_tau: float = Field(0.0, ge=0, description="first-order speed-reference filter, s")
    k_horizontal: float = Field(gt=0, description="steady horizontal speed per sqrt(cc), m/s")
    min_pump_cc: float = Field(gt=0, description="smallest pump magnitude flown, cc")
    max_pump_cc: float = Field(gt=0, description="largest pump magnitude flown, cc")


class PitchGains(_Strict):
    """Pitch hold on the moving mass (see :class:`controllers.pitch.PitchController`)."""

    kp: float = Field(gt=0, description="m per rad")
    ki: float = Field(ge=0, description="m per rad s")
    kd: float = Field(ge=0, description="m s per rad")
    glide_pitch_deg: float = Field(gt=5, lt=60, description="pitch magnitude of dives and climbs")


class Gains(_Strict):
    """A LOWCTRL gains file, as ``uuvsim tune`` writes it."""

    vehicle: str
    dt: float = Field(gt=0, description="LOWCTRL sample time the gains were designed for, s")
    heading: HeadingGains
    speed: SpeedGains
    pitch: PitchGains
    design: dict = Field(default_factory=dict, description="margins and steps, for the record")


def gains_path(vehicle: str = "slocum") -> Path:
    """The committed default gains file of ``vehicle``."""
    return GAINS_DIR / f"{vehicle}.json"


class GainsError(ValueError):
    """A gains file that cannot be read, or whose values are missing or out of range."""


def load_gains(path: str | Path | None = None, vehicle: str = "slocum") -> Gains:
    """Read and check a gains file.

    Parameters
    ----------
    path : str or Path, optional
        The file; default :func:`gains_path` of ``vehicle``.
    vehicle : str
        Vehicle model whose default file is read when ``path`` is None.

    Returns
    -------
    Gains

    Raises
    ------
    GainsError
        The file is missing, not JSON, or a field is missing or out of range; the message names
        the file and the field.
    """
    path = Path(path) if path is not None else gains_path(vehicle)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise GainsError(f"{path}: gains file not found; write one with 'uuvsim tune'") from None
    except (OSError, json.JSONDecodeError) as err:
        raise GainsError(f"{path}: not a readable JSON gains file ({err})") from None
    try:
        return Gains.model_validate(data)
    except ValidationError as err:
        first = err.errors()[0]
        field = ".".join(str(p) for p in first["loc"]) or "<root>"
        got = "" if first["type"] == "missing" else f", got {first.get('input')!r}"
        raise GainsError(f"{path}: {field}: {first['msg']}{got}") from None


def save_gains(gains: Gains, path: str | Path) -> Path:
    """Write ``gains`` as JSON to ``path`` (folders are created) and return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(gains.model_dump(), indent=2) + "\n")
    return path


def _water_speed(f: np.ndarray) -> float:
    """Horizontal speed through the water [m/s] from flight data ``f``.

    By math.hypot, whose last bit np.hypot does not always match.
    """
    return math.hypot(f[core.WATER_X], f[core.WATER_Y])


class GliderLowctrl:
    """LOWCTRL of one MuJoCo glider (see the module docstring for the design).

    Parameters
    ----------
    plant : uuvsim.plant.mujoco.MujocoPlant
        The plant; only vehicle ``index``'s own state (AHRS, depth, flow and DVL) is read.
    index : int
        The vehicle's index in the plant.
    units : FormationUnits
        Conversion of FORMCTRL's normalised setpoints to SI.
    gains : Gains, optional
        Default: the committed file of the vehicle's model.
    depth_band : (float, float)
        Upper and lower depth of the dive cycle [m].
    dt : float, optional
        LOWCTRL sample time [s]; default the one the gains were designed for.
    track : {"heading", "course"}
        Steer the hull heading (FORMCTRL's theta is the heading) or the course over ground.
    min_altitude : float
        Altitude above the bottom [m] at which a dive inflects, as the altimeter reads it
        (flight data ``altitude``); 0: the altimeter is not used.

    Attributes
    ----------
    fault : LowLevelFault or None
        Set by the fault injector; a failed LOWCTRL stops acting.
    mode : str
        ``"dive"``, ``"climb"``, ``"surface"`` (climbing to it) or ``"surfaced"``.
    """

    def __init__(
        self,
        plant,
        index: int,
        units,
        gains: Gains | None = None,
        depth_band: tuple[float, float] = (10.0, 50.0),
        dt: float | None = None,
        track: Literal["heading", "course"] = "heading",
        min_altitude: float = 0.0,
    ):
        self.plant = plant
        self.index = index
        self.units = units
        model = plant.model_names[index]
        self.gains = gains if gains is not None else load_gains(vehicle=model)
        self.dt = float(dt if dt is not None else self.gains.dt)
        upper, lower = (float(d) for d in depth_band)
        if not 0 <= upper < lower:
            raise ValueError(f"depth band {depth_band}: expected 0 <= upper < lower [m]")
        self.depth_band = (upper, lower)
        if track not in ("heading", "course"):
            raise ValueError(f"track {track!r}: expected 'heading' or 'course'")
        self.track = track
        self._lo, self._hi, self._rate = plant.actuator_limits(index)
        self._gains = self._gains_record()
        self._state = np.zeros(1, core.STATE)
        self._flight = np.empty(len(FLIGHT_FIELDS))
        self._out = np.empty(3)
        f = plant.flight_data(index, self._flight)
        st = self._state[0]
        st["cmd_rudder"], st["cmd_battery"], st["cmd_pump"] = (
            f[core.RUDDER], f[core.BATTERY], f[core.PUMP_CC]
        )  # fmt: skip
        st["mode"] = core.DIVE if f[core.DEPTH] < lower else core.CLIMB
        st["band_upper"], st["band_lower"] = self.depth_band
        if not 0.0 <= min_altitude < 1000.0:
            raise ValueError(f"min_altitude {min_altitude}: expected 0 <= m < 1000")
        st["min_altitude"] = float(min_altitude)
        st["v_filtered"] = st["pitch_last"] = np.nan
        st["ref0"] = f[core.HEADING]  # hold the present heading (ref_turn, ref_span = 0)
        st["speed_ref"] = self._speed_limits()[0]
        self._emergency = False
        self.fault = None
        # Load (or on a new machine compile) the compiled ticks now, during set-up.
        core.tick(self._state.copy(), self._gains, plant.flight_data(index), self.dt, self._out)

    def _bind(self, state_row: np.ndarray, gains_row: np.ndarray) -> None:
        """Keep the state and gains in rows of a fleet's arrays (see :class:`FleetLowctrl`).

        ``state_row`` and ``gains_row`` are one-row slices (views) of the fleet's arrays; the
        present values are copied in first. A copy of the controller (``copy.deepcopy``,
        pickling) no longer shares the fleet's rows.
        """
        state_row[0], gains_row[0] = self._state[0], self._gains[0]
        self._state, self._gains = state_row, gains_row

    def _gains_record(self) -> np.ndarray:
        """Gains and limits as the compiled tick reads them."""
        g, rec = self.gains, np.zeros(1, core.GAINS)
        r = rec[0]
        h, sp, p = g.heading, g.speed, g.pitch
        r["h_kp"], r["h_ki"], r["h_kd"], r["turn_gain"] = h.kp, h.ki, h.kd, h.turn_gain
        r["design_speed"], r["schedule_min"], r["schedule_max"] = (
            h.design_speed, h.schedule_min, h.schedule_max
        )  # fmt: skip
        r["s_kp"], r["s_ki"], r["reference_tau"] = sp.kp, sp.ki, sp.reference_tau
        r["k_horizontal"], r["min_pump"], r["max_pump"] = (
            sp.k_horizontal, sp.min_pump_cc, sp.max_pump_cc
        )  # fmt: skip
        r["v_lo"], r["v_hi"] = self._speed_limits()
        r["p_kp"], r["p_ki"], r["p_kd"] = p.kp, p.ki, p.kd
        r["glide_pitch"] = np.radians(p.glide_pitch_deg)
        for j, name in enumerate(("rudder", "battery", "pump")):
            r[f"lo_{name}"], r[f"hi_{name}"], r[f"rate_{name}"] = (
                self._lo[j], self._hi[j], self._rate[j]
            )  # fmt: skip
        r["course"] = int(self.track == "course")
        return rec

    # -- interface with the mission loop -----------------------------------------------------

    def health(self) -> tuple[bool, bool]:
        """Built-in test: (healthy, recoverable)."""
        if self.fault is None:
            return True, True
        return False, self.fault.recoverable

    def set_current(self, drift) -> None:
        """Take the current the vehicle knows: its drift per sample, formation units (x, y).

        A glider cannot measure the current under water; it learns the depth-averaged current
        from its GPS fixes against its dead reckoning (LOC's drift estimate). With ``track =
        "course"`` LOWCTRL flies through the water the course over ground less this current;
        until it is told one it assumes still water.
        """
        per_second = self.units.length_m / self.units.sample_s
        st = self._state[0]
        st["current_x"], st["current_y"] = (float(c) * per_second for c in drift)

    def set_setpoint(self, setpoint, depth_target_m=None, emergency: bool = False) -> np.ndarray:
        """Take FORMCTRL's setpoint for the next sample and return the control applied.

        Parameters
        ----------
        setpoint : array_like, shape (3,)
            Normalised (v, s, w): surge and sway movement per sample (formation units), yaw per
            sample [rad]. Sway is ignored.
        depth_target_m : float or (float, float), optional
            From SURFACE: 0 (or less) surfaces; a positive depth inside the band flies the band,
            one outside it centres the band on it; a pair (upper, lower) replaces the band; None
            keeps the band.
        emergency : bool
            ESCAPE: surface, and release the drop weight if the actuators have failed.

        Returns
        -------
        ndarray, shape (3,)
            The normalised control the formation layer should take as applied: the setpoint
            within what the glider can fly (v inside the speed envelope, s = 0, w within the
            turn-rate limit) with v replaced by the forward movement predicted for the sample
            (:meth:`predict_forward`; with ``track = "course"`` the commanded one); zeros
            while the glider floats at the surface. While LOWCTRL is failed, the movement the
            glider makes on its own (:meth:`glide_on`), or zeros under ESCAPE.
        """
        sp = np.asarray(setpoint, float)
        ts = self.units.sample_s
        self._emergency = bool(emergency)
        # an emersion is the top of a normal climb; only ESCAPE climbs at full pump
        self._state[0]["full_climb"] = int(self._emergency)
        self._set_depth_target(depth_target_m)
        if self.fault is not None:
            if emergency:
                # ESCAPE's ascent on the dropped weight: the fleet plans round it as not moving
                self.plant.drop_weight(self.index)
                return np.zeros(3)
            return self.glide_on()
        if self._state[0]["band_lower"] <= 0 and self.mode == "surfaced":
            # Floating for SURFACE: no glide and no flow over the rudder, so the glider does not
            # move through the water whatever FORMCTRL asked; it only drifts with the current.
            return np.zeros(3)
        g = self._gains[0]  # the speed envelope as the compiled tick holds it
        # on floats (np.clip costs more than the rest of a scalar's clipping)
        v = min(max(float(sp[0]) * self.units.length_m / ts, g["v_lo"]), g["v_hi"])
        w_max = float(np.radians(self.gains.heading.max_turn_rate_deg_s)) * ts
        w = min(max(float(sp[2]), -w_max), w_max)
        f = self.plant.flight_data(self.index, self._flight)  # once for the heading and the model
        start = self._tracked_heading(f)
        self._ramp(start, start + w, v, ts)
        # the model flies through the water; with track = "course" v is over ground, which it
        # does not model, so the commanded movement stands
        forward = self._predict_forward(f, v, ts) if self.track == "heading" else v * ts
        return np.array([forward / self.units.length_m, 0.0, w])

    def glide_on(self) -> np.ndarray:
        """The normalised movement over the next sample of a glider whose actuators froze.

        With its pump, battery and rudder stuck, a glider does not stop: it glides on as it
        was, at its speed through the water and turn rate (a frozen Slocum at 0.44 m/s covers
        13 m a sample). Near zero once it floats at the surface.
        """
        f = self.plant.flight_data(self.index, self._flight)
        ts = self.units.sample_s
        forward = _water_speed(f) * ts
        return np.array([forward / self.units.length_m, 0.0, float(f[core.YAW_RATE]) * ts])

    def predict_forward(self, speed: float, duration: float) -> float:
        """The horizontal distance [m] through the water flown in ``duration`` s at ``speed``.

        A small model of the dive cycle, run from the vehicle's present state: the speed
        reference passes LOWCTRL's pre-filter, the pump moves at its rate limit to the
        feed-forward volume (its sign reversing where the tick's own mode rule inflects), and
        the horizontal speed lags the steady glide of the pump volume by
        ``lowctrl_core.SPEED_LAG_S``; the depth follows at the glide slope tan(glide pitch). At
        the surface the glider floats (no glide) until its pump has turned negative again; an
        emergency climb (ESCAPE) is at full pump whatever ``speed`` is.
        """
        return self._predict_forward(
            self.plant.flight_data(self.index, self._flight), speed, duration
        )

    def _predict_forward(self, f: np.ndarray, speed: float, duration: float) -> float:
        """:meth:`predict_forward` on the flight data ``f`` already read."""
        # the compiled model (lowctrl_core.predict_forward)
        return core.predict_forward(
            self._state,
            self._gains,
            f,
            _water_speed(f),
            float(speed),
            float(duration),
        )

    def set_reference(self, heading: float, speed: float, duration: float = 0.0) -> None:
        """Steer to ``heading`` [rad] (or course, see ``track``) at horizontal ``speed`` [m/s].

        The reference ramps from the measured heading to ``heading`` over ``duration`` seconds;
        ``duration = 0`` is a step. Used by :meth:`set_setpoint`, by the tuning and by tests.
        """
        self._ramp(
            self._tracked_heading(self.plant.flight_data(self.index, self._flight)),
            heading,
            speed,
            duration,
        )

    def _ramp(self, start: float, heading: float, speed: float, duration: float) -> None:
        """The reference: from ``start`` to ``heading`` over ``duration`` s, at ``speed``."""
        st = self._state[0]
        st["ref0"] = start
        st["ref_turn"] = wrap(heading - start)
        st["ref_span"] = max(float(duration), 0.0)
        st["ref_t"] = 0.0
        st["speed_ref"] = float(speed)

    def tick(self, dt: float | None = None) -> np.ndarray:
        """One LOWCTRL sample: read the vehicle, return its command (rudder rad, battery m, cc)."""
        dt = self.dt if dt is None else float(dt)
        f = self.plant.flight_data(self.index, self._flight)
        core.tick(self._state, self._gains, f, dt, self._out)  # a fault sets the failed path
        return self._out.copy()

    @property
    def fault(self):
        """The fault set by the injector, or None; the compiled fleet tick reads its flag."""
        return self._fault

    @fault.setter
    def fault(self, value) -> None:
        self._fault = value
        self._state[0]["failed"] = value is not None

    # -- read-outs ---------------------------------------------------------------------------

    @property
    def mode(self) -> str:
        """``"dive"``, ``"climb"``, ``"surface"`` (climbing to it) or ``"surfaced"``."""
        return core.MODES[int(self._state[0]["mode"])]

    @property
    def speed_ref(self) -> float:
        """Horizontal speed reference [m/s] (over ground along the track if ``course``)."""
        return float(self._state[0]["speed_ref"])

    @property
    def heading_ref(self) -> float:
        """The heading (or course) reference now [rad]."""
        return float(core.heading_ref(self._state[0]))

    @property
    def band_now(self) -> tuple[float, float]:
        """The depth band flown now [m]: (upper, lower); (0, 0) while surfacing."""
        return float(self._state[0]["band_upper"]), float(self._state[0]["band_lower"])

    # -- helpers -----------------------------------------------------------------------------

    def _speed_limits(self) -> tuple[float, float]:
        sg = self.gains.speed
        return sg.k_horizontal * np.sqrt(sg.min_pump_cc), sg.k_horizontal * np.sqrt(sg.max_pump_cc)

    def _tracked_heading(self, f: np.ndarray) -> float:
        """The heading in the flight data ``f`` (with ``track = "course"`` the course) [rad]."""
        return float(f[core.HEADING] if self.track == "heading" else core.course(f))

    def _set_depth_target(self, target) -> None:
        upper, lower = self.depth_band
        if target is None:
            band = self.depth_band
        elif not isinstance(target, float | int) and np.ndim(target) == 1:
            band = (float(target[0]), float(target[1]))
        elif float(target) <= 0:
            band = (0.0, 0.0)
        elif upper <= float(target) <= lower:
            band = self.depth_band  # the cruise depth lies in the band: fly the band
        else:
            half = 0.5 * (lower - upper)
            top = max(float(target) - half, 2 * core.SURFACE_DEPTH)
            band = (top, top + 2 * half)
        if self._emergency:
            band = (0.0, 0.0)
        self._state[0]["band_upper"], self._state[0]["band_lower"] = band


class FleetLowctrl:
    """The LOWCTRL samples of a whole MuJoCo fleet in one compiled call (a simulation's hot loop).

    The controllers keep their interface: their state and gains become rows of one array
    each (views, so what ``set_setpoint`` writes is what the fleet tick reads), the flight data
    of every glider are read in one call, and :meth:`tick` does what calling each controller's
    ``tick`` in turn does, to the bit. A fleet built later over the same controllers takes
    their state over, and the earlier one no longer drives them.

    Parameters
    ----------
    controllers : list of GliderLowctrl
        One per vehicle of one plant, in the plant's order.
    """

    def __init__(self, controllers: list[GliderLowctrl]):
        plant = controllers[0].plant
        if [c.index for c in controllers] != list(range(len(plant.names))) or any(
            c.plant is not plant for c in controllers
        ):
            raise ValueError("FleetLowctrl needs one controller per vehicle of one plant, in order")
        self.controllers = list(controllers)
        self.plant = plant
        n = len(controllers)
        self._states = np.zeros(n, core.STATE)
        self._gains = np.zeros(n, core.GAINS)
        for i, c in enumerate(controllers):
            c._bind(self._states[i : i + 1], self._gains[i : i + 1])
        self._flights = np.empty((n, len(FLIGHT_FIELDS)))
        self._out = np.empty((n, 3))
        # Load (or on a new machine compile) the compiled fleet tick now, during set-up.
        flights = plant.flight_data_fleet(np.empty_like(self._flights))
        dt = controllers[0].dt
        core.tick_fleet(self._states.copy(), self._gains, flights, dt, self._out)
        self.fly(0, dt)  # no tick: loads (or compiles) the whole-sample flight now, too

    def drives(self, controllers) -> bool:
        """Whether this fleet ticks exactly these controllers (the same objects, in order)."""
        return len(controllers) == len(self.controllers) and all(
            a is b for a, b in zip(controllers, self.controllers, strict=True)
        )

    def tick(self, dt: float) -> np.ndarray:
        """One LOWCTRL sample of every glider.

        Returns
        -------
        ndarray (n, 3)
            The commands, as ``plant.set_commands`` takes them: the fleet's own buffer,
            overwritten by the next tick (copy it to keep it).
        """
        self.plant.flight_data_fleet(self._flights)
        core.tick_fleet(self._states, self._gains, self._flights, float(dt), self._out)
        return self._out

    def fly(self, ticks: int, dt: float) -> bool:
        """``ticks`` samples of :meth:`tick`, the plant advancing ``dt`` after each, compiled.

        The same flight as ticking and advancing the plant ``ticks`` times, to the bit, in one
        call (the plant's ``fly``, which compiles these loops in), when the plant can fly it so
        (a current that is steady and varies with depth only).

        Returns
        -------
        bool
            Whether it was flown; if not, nothing was done: tick and advance one by one.
        """
        arrays = (self._states, self._gains, self._flights, self._out)
        return self.plant.fly(ticks, dt, arrays, self._out)
