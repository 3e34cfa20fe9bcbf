"""LOWCTRL's loops for one sample, compiled: heading, horizontal speed, pitch, depth band, limits.

:class:`controllers.lowctrl.GliderLowctrl` keeps the interface, the gains and what
changes once per formation sample (set-point, depth target, faults); every LOWCTRL sample it
calls :func:`tick` here with the vehicle's flight data, or
:class:`controllers.lowctrl.FleetLowctrl` calls :func:`tick_fleet` for every glider at once.
The design is described in the ``controllers.lowctrl`` module docstring; this module is the
same design written so that Numba compiles it, since a fleet runs it some 600 times per
formation sample and Python's per-call costs would otherwise exceed the physics.

State and gains are NumPy record arrays (:data:`STATE`, :data:`GAINS`), one element per
controller (or one row of a fleet's arrays), so both Python and the compiled code read them by
field name. Flight data follow :data:`controllers.flight_data.FLIGHT_FIELDS`. The Numba
cache is dropped when the modules whose code or constants the tick compiles in change
(:mod:`controllers.numba_cache`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from controllers import angles, flight_data, pitch
from controllers.angles import wrap
from controllers.flight_data import (
    ALTITUDE,
    BATTERY,
    DEPTH,
    GROUND_X,
    GROUND_Y,
    HEADING,
    PITCH,
    PUMP_CC,
    RUDDER,
    SPEED,
    WATER_X,
    WATER_Y,
    WATER_Z,
    YAW_RATE,
)
from controllers.numba_cache import drop_stale
from controllers.pitch import pitch_pid

MIN_SPEED = 0.05  # m/s, below this the speed schedule and the rudder feed-forward saturate
INFLECT_TOL_CC = 20.0  # cc, the pump is "reversing" until this close to its command
# The movement LOWCTRL predicts for the coming sample (see ``predict_forward``): the horizontal
# speed through the water follows the steady glide of the pump volume with this lag (vehicle
# inertia, pitch settling and the speed PI lumped; fitted on the MuJoCo Slocum: 8 s leaves
# 0.6 m rms of the 2 m rms the commanded movement misses per 30 s sample), in steps of 1 s.
SPEED_LAG_S = 8.0
PREDICT_STEP_S = 1.0
SURFACE_DEPTH = 0.5  # m, shallower than this the glider is at the surface (antenna out)
PITCH_OFF = np.radians(5.0)  # rad, pitch error beyond which the speed loop does not integrate

#: Modes, by their number in :data:`STATE` ``mode``.
MODES = ("dive", "climb", "surface", "surfaced")
DIVE, CLIMB, SURFACE, SURFACED = range(4)

#: What LOWCTRL remembers between samples.
STATE = np.dtype(
    [
        ("cmd_rudder", "f8"), ("cmd_battery", "f8"), ("cmd_pump", "f8"),  # rad, m, cc
        ("current_x", "f8"), ("current_y", "f8"),  # m/s, the current the vehicle knows
        ("heading_i", "f8"),  # rad s, heading-error integral
        ("speed_i", "f8"),  # m, speed-error integral
        ("v_filtered", "f8"),  # m/s, pre-filtered speed reference, NaN before the first
        ("ref0", "f8"), ("ref_turn", "f8"), ("ref_span", "f8"), ("ref_t", "f8"),  # heading ramp
        ("speed_ref", "f8"),  # m/s, horizontal (ground along the track if course)
        ("mode", "i8"),  # index in MODES
        ("failed", "i8"),  # 1: LOWCTRL has a fault (the fleet tick runs the failed path)
        ("full_climb", "i8"),  # 1: SURFACE climbs at full pump (ESCAPE), 0: at the speed asked
        ("band_upper", "f8"), ("band_lower", "f8"),  # m, the depth band flown now
        ("min_altitude", "f8"),  # m, climb when the altimeter reads less (0: never)
        ("pitch_integral", "f8"), ("pitch_last", "f8"),  # pitch PID; last is NaN at first
    ]
)  # fmt: skip

#: Gains and limits, fixed for a controller.
GAINS = np.dtype(
    [
        ("h_kp", "f8"), ("h_ki", "f8"), ("h_kd", "f8"), ("turn_gain", "f8"),
        ("design_speed", "f8"), ("schedule_min", "f8"), ("schedule_max", "f8"),
        ("s_kp", "f8"), ("s_ki", "f8"), ("reference_tau", "f8"), ("k_horizontal", "f8"),
        ("min_pump", "f8"), ("max_pump", "f8"), ("v_lo", "f8"), ("v_hi", "f8"),
        ("p_kp", "f8"), ("p_ki", "f8"), ("p_kd", "f8"), ("glide_pitch", "f8"),
        ("lo_rudder", "f8"), ("lo_battery", "f8"), ("lo_pump", "f8"),
        ("hi_rudder", "f8"), ("hi_battery", "f8"), ("hi_pump", "f8"),
        ("rate_rudder", "f8"), ("rate_battery", "f8"), ("rate_pump", "f8"),
        ("course", "i8"),  # 1: steer the course over ground, 0: the hull heading
    ]
)  # fmt: skip


@njit(cache=True)
def heading_ref(s):
    """The heading (or course) reference now [rad]: the ramp of the present sample."""
    if s.ref_span <= 0:
        return wrap(s.ref0 + s.ref_turn)
    return wrap(s.ref0 + s.ref_turn * min(s.ref_t / s.ref_span, 1.0))


@njit(cache=True)
def course(f):
    """Course over ground [rad] from flight data ``f``; the heading when nearly at rest."""
    vx, vy = f[GROUND_X], f[GROUND_Y]
    if np.hypot(vx, vy) < MIN_SPEED:
        return f[HEADING]
    return np.arctan2(vy, vx)


@njit(cache=True)
def _water_reference(s, g):
    """(heading, horizontal speed through water, turn rate) that fly the reference."""
    rate = 0.0
    if s.ref_span > 0 and s.ref_t < s.ref_span:
        rate = s.ref_turn / s.ref_span
    if g.course == 0:
        return heading_ref(s), s.speed_ref, rate
    # Course over ground: fly through the water the ground velocity minus the current.
    chi = heading_ref(s)
    want_x = s.speed_ref * np.cos(chi) - s.current_x
    want_y = s.speed_ref * np.sin(chi) - s.current_y
    speed = min(max(np.hypot(want_x, want_y), g.v_lo), g.v_hi)
    return np.arctan2(want_y, want_x), speed, rate


@njit(cache=True)
def _band_mode(mode, lower):
    """The mode once the depth band ``lower`` (<= 0: surface) has been taken in."""
    if lower <= 0 and (mode == DIVE or mode == CLIMB):
        return SURFACE
    if lower > 0 and (mode == SURFACE or mode == SURFACED):
        return DIVE
    return mode


@njit(cache=True)
def _inflect(mode, depth, pump_cc, vz, rate_pump, upper, lower):
    """The mode after an inflection due at ``depth`` in the band (``upper``, ``lower``).

    Inflect early by the depth covered while the pump reverses (half the reversal time at the
    vertical speed ``vz``), so that the band is kept rather than overshot.
    """
    reversal = 2 * abs(pump_cc) / rate_pump
    lead = 0.5 * reversal * abs(vz)
    if mode == DIVE and depth >= lower - lead:
        return CLIMB
    if mode == CLIMB and depth <= upper + lead:
        return DIVE
    return mode


@njit(cache=True)
def _update_mode(s, g, f):
    s.mode = _band_mode(s.mode, s.band_lower)
    if s.band_lower <= 0:  # surface
        if s.mode == SURFACE and f[DEPTH] < SURFACE_DEPTH:
            s.mode = SURFACED
        return
    s.mode = _inflect(
        s.mode, f[DEPTH], f[PUMP_CC], f[WATER_Z], g.rate_pump, s.band_upper, s.band_lower
    )
    # the bottom comes first: a dive inflects where the altimeter sees it too close
    if s.mode == DIVE and 0.0 <= f[ALTITUDE] < s.min_altitude:
        s.mode = CLIMB


@njit(cache=True)
def predict_forward(state, gains, f, v_h, speed, duration):
    """The horizontal distance [m] through the water flown in ``duration`` s at ``speed``.

    See :meth:`controllers.lowctrl.GliderLowctrl.predict_forward`; ``v_h`` is the
    present horizontal speed through the water [m/s]. An ESCAPE climb is the state's
    ``full_climb``.
    """
    s, g = state[0], gains[0]
    slope = np.tan(g.glide_pitch)
    emergency = s.full_climb == 1
    steps = max(1, int(round(duration / PREDICT_STEP_S)))
    h = duration / steps
    mode = _band_mode(s.mode, s.band_lower)
    depth, pump, vz = f[DEPTH], f[PUMP_CC], abs(f[WATER_Z])
    v_ref = speed if np.isnan(s.v_filtered) else s.v_filtered
    a = h / (g.reference_tau + h)
    rate, distance = g.rate_pump, 0.0
    for _ in range(steps):
        v_ref += a * (speed - v_ref)
        mode = _inflect(mode, depth, pump, vz, rate, s.band_upper, s.band_lower)
        sign = -1.0 if mode == DIVE else 1.0
        volume = min(max((v_ref / g.k_horizontal) ** 2, g.min_pump), g.max_pump)
        full_pump = mode == SURFACED or (mode == SURFACE and emergency)
        target = sign * (g.hi_pump if full_pump else volume)
        pump = _limited(pump, target, g.lo_pump, g.hi_pump, rate, h)
        if depth < SURFACE_DEPTH and pump > 0:
            v_new = 0.0  # buoyant at the surface: floats (no glide) until the pump is negative
        else:
            v_new = v_h + h / SPEED_LAG_S * (g.k_horizontal * np.sqrt(abs(pump)) - v_h)
        depth = max(depth - np.copysign(1.0, pump) * slope * v_new * h, 0.0)
        distance += 0.5 * (v_h + v_new) * h
        v_h, vz = v_new, slope * v_new
    return distance


@njit(cache=True)
def _rudder(s, g, f, dt):
    if s.mode == SURFACED:
        s.heading_i = 0.0
        return 0.0  # no flow over the rudder worth steering with
    psi_ref, _, rate = _water_reference(s, g)
    error = wrap(psi_ref - f[HEADING])
    speed = max(f[SPEED], MIN_SPEED)
    k = min(max(g.design_speed / speed, g.schedule_min), g.schedule_max)
    # Feed-forward: the rudder of a steady turn at the reference rate (yaw rate per rudder grows
    # with speed, so the design-speed gain is scaled).
    ff = rate / (g.turn_gain * speed / g.design_speed)
    raw = ff + k * (g.h_kp * error + g.h_ki * s.heading_i + g.h_kd * (rate - f[YAW_RATE]))
    out = min(max(raw, g.lo_rudder), g.hi_rudder)
    # The integral acts on what is tracked: the heading, or the course over ground (so a wrong
    # current estimate or speed still leaves no steady course error).
    if g.course == 1:
        error = wrap(heading_ref(s) - course(f))
    # Anti-windup: integrate only while the rudder is free or the error unwinds it.
    if out == raw or np.sign(error) != np.sign(raw):
        s.heading_i += error * dt
    return out


@njit(cache=True)
def _vertical(s, g, f, dt):
    if s.mode == SURFACED:
        s.speed_i = 0.0
        return 0.0, g.hi_pump  # float: full buoyancy, battery centred
    _, v_want, _ = _water_reference(s, g)
    # Pre-filter the reference: a pump step alone overshoots in speed (the bladder at the nose
    # also pitches the glider), the designed filter keeps the step within bounds.
    if np.isnan(s.v_filtered):
        s.v_filtered = v_want
    else:
        s.v_filtered += dt / (g.reference_tau + dt) * (v_want - s.v_filtered)
    v_ref = s.v_filtered
    sign = 1.0 if (s.mode == CLIMB or s.mode == SURFACE) else -1.0
    if s.mode == SURFACE and s.full_climb == 1:
        magnitude = g.hi_pump
    else:
        error = v_ref - np.hypot(f[WATER_X], f[WATER_Y])
        raw = (v_ref / g.k_horizontal) ** 2 + g.s_kp * error + g.s_ki * s.speed_i
        magnitude = min(max(raw, g.min_pump), min(g.max_pump, g.hi_pump))
        # While the pump reverses (an inflection) the horizontal speed collapses whatever the
        # pump does: integrating that error would wind up.
        reversing = sign * f[PUMP_CC] < g.min_pump - INFLECT_TOL_CC
        pitch_off = abs(f[PITCH] - sign * g.glide_pitch) > PITCH_OFF
        unwinding = magnitude == raw or np.sign(error) != np.sign(raw)
        if not (reversing or pitch_off) and unwinding:
            s.speed_i += error * dt
    battery, s.pitch_integral, s.pitch_last = pitch_pid(
        g.p_kp, g.p_ki, g.p_kd, g.hi_battery, s.pitch_integral, s.pitch_last,
        sign * g.glide_pitch, f[PITCH], dt,
    )  # fmt: skip
    return battery, sign * magnitude


@njit(cache=True)
def _limited(cmd, target, lo, hi, rate, dt):
    step = min(max(target - cmd, -rate * dt), rate * dt)
    return min(max(cmd + step, lo), hi)


@njit(cache=True)
def tick(state, gains, f, dt, out):
    """One LOWCTRL sample; the command is written to ``out``.

    A failed controller (its state's ``failed`` flag) commands nothing: the actuators are
    frozen where they are (the plant ignores commands), so the command written is their
    position, and the integrals are forgotten so that a recovery starts bumpless from the
    state the vehicle is in then.

    Parameters
    ----------
    state : ndarray of :data:`STATE`, shape (1,)
        Updated in place.
    gains : ndarray of :data:`GAINS`, shape (1,)
        Gains and limits.
    f : ndarray
        Flight data (:data:`controllers.flight_data.FLIGHT_FIELDS`).
    dt : float
        Sample time [s].
    out : ndarray, shape (3,)
        Rudder [rad], battery [m], pump [cc]: the travel and rate limits already applied, as
        the plant applies them, so that the anti-windup sees what is really flown.
    """
    _sample(state[0], gains[0], f, dt, out)


@njit(cache=True)
def tick_fleet(states, gains, flights, dt, outs):
    """One LOWCTRL sample of a fleet: :func:`tick` of vehicle ``i``.

    ``states`` and ``gains`` are (n,) record arrays, ``flights`` (n, len(FLIGHT_FIELDS)) and
    ``outs`` (n, 3), row ``i`` that of vehicle ``i``.
    """
    for i in range(states.shape[0]):
        _sample(states[i], gains[i], flights[i], dt, outs[i])


@njit(cache=True)
def _sample(s, g, f, dt, out):
    if s.failed:
        _failed_one(s, f, out)
    else:
        _tick_one(s, g, f, dt, out)


@njit(cache=True)
def _tick_one(s, g, f, dt, out):
    _update_mode(s, g, f)
    rudder = _rudder(s, g, f, dt)
    battery, pump = _vertical(s, g, f, dt)
    s.cmd_rudder = _limited(s.cmd_rudder, rudder, g.lo_rudder, g.hi_rudder, g.rate_rudder, dt)
    s.cmd_battery = _limited(s.cmd_battery, battery, g.lo_battery, g.hi_battery, g.rate_battery, dt)
    s.cmd_pump = _limited(s.cmd_pump, pump, g.lo_pump, g.hi_pump, g.rate_pump, dt)
    s.ref_t += dt
    out[0], out[1], out[2] = s.cmd_rudder, s.cmd_battery, s.cmd_pump


@njit(cache=True)
def _failed_one(s, f, out):
    s.heading_i = 0.0
    s.speed_i = 0.0
    s.pitch_integral = 0.0
    s.pitch_last = np.nan
    s.cmd_rudder, s.cmd_battery, s.cmd_pump = f[RUDDER], f[BATTERY], f[PUMP_CC]
    s.mode = DIVE if f[PITCH] < 0 else CLIMB
    out[0], out[1], out[2] = s.cmd_rudder, s.cmd_battery, s.cmd_pump


drop_stale(tick, __file__, [angles.__file__, pitch.__file__, flight_data.__file__])
