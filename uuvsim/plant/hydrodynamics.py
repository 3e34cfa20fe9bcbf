"""Hydrostatics and quasi-steady hydrodynamics of a Slocum-class glider.

MuJoCo computes no buoyancy and its built-in fluid model is far from a glider's lift and drag
(see ``models/slocum/README.md``), so the plant switches the built-in fluid forces off and
applies the wrench computed here, from the velocity relative to the water.

Lift and drag follow the Slocum flight model of Merckelbach et al. (2019) (Python package
``gliderflight``)::

    L = q S (a_h + a_w) alpha          D = q S (C_D0 + C_D1 alpha^2),   q = rho V^2 / 2

split over three elements so that moments and rotational damping come out of the geometry, as in
the Leonard-Graver model: the hull (lift a_h, parasitic drag C_D0, its share of induced drag) at
the centre of buoyancy, the wings (a_w and their induced drag) at their aerodynamic centre, and
the vertical fin with rudder (side force) at the tail. In a straight steady glide the fin carries
no load and the sum is exactly the Merckelbach model, whose steady solution
:func:`steady_glide` gives. Each element uses ``sin`` and ``cos`` of its incidence instead of the
angle, which equals the published form at small angles and stays bounded in any flow (a glider
at rest, sinking broadside, or backing).

Added mass acts in two parts: its acceleration part goes into MuJoCo's joint ``armature`` (see
:attr:`GliderHydro.added_mass`), its velocity part (the Munk moment and the Kirchhoff coupling
force) is applied here. Linear rotational damping goes into the joint ``damping``, which the
``implicitfast`` integrator treats implicitly.

All vectors are in the body frame (x forward, y to port, z up, origin at the centre of
buoyancy) unless said otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit
from scipy.optimize import brentq

RHO_SEAWATER = 1025.0  # kg/m^3, in-situ density of the default ocean
GRAVITY = 9.81  # m/s^2, as MuJoCo's default gravity
_V_EPS = 1e-4  # m/s, regularises the flow direction of a vehicle at rest


def wing_lift_slope(aspect_ratio: float, sweep: float) -> float:
    """Lift slope of a swept wing [1/rad], the parameterisation used by Merckelbach et al.

    Parameters
    ----------
    aspect_ratio : float
        Wing aspect ratio (span^2 / area).
    sweep : float
        Sweep angle of the wing [rad].

    Returns
    -------
    float
        ``2 pi A / (2 + sqrt(A^2 (1 + tan^2 sweep) + 4))``.

    Examples
    --------
    >>> print(round(wing_lift_slope(7.0, np.radians(43.0)), 2))
    3.73
    """
    return 2 * np.pi * aspect_ratio / (2 + np.sqrt(aspect_ratio**2 * (1 + np.tan(sweep) ** 2) + 4))


@dataclass(frozen=True)
class GliderHydro:
    """Hydrodynamic and hydrostatic parameters of one glider model.

    Coefficients are referenced to ``½ rho S V²`` with the reference area ``area``; positions
    are in the body frame [m]. Defaults are the Slocum G2 values documented, with their
    sources, in ``models/slocum/README.md``.
    """

    area: float = 0.1  # m^2, reference area S (Merckelbach et al. 2019)
    cd0: float = 0.15  # -, parasitic drag coefficient (gliderflight reference value)
    hull_lift_slope: float = 3.8  # 1/rad, a_h (gliderflight)
    hull_induced_drag: float = 9.7  # 1/rad^2, hull share of C_D1 (gliderflight)
    wing_aspect_ratio: float = 7.0  # -, (gliderflight)
    wing_sweep: float = np.radians(43.0)  # rad, (gliderflight)
    oswald: float = 0.8  # -, Oswald efficiency of the wings (gliderflight)
    wing_pos: tuple[float, float, float] = (-0.30, 0.0, 0.0)  # m, wing aerodynamic centre
    fin_area: float = 0.014  # m^2, vertical fin and rudder
    fin_lift_slope: float = 2.6  # 1/rad, fin of effective aspect ratio 2 (hull as end plate)
    fin_pos: tuple[float, float, float] = (-0.82, 0.0, 0.13)  # m, fin aerodynamic centre
    rudder_effectiveness: float = 0.6  # -, fin incidence per rudder angle (flap theory)
    pump_pos: tuple[float, float, float] = (0.50, 0.0, 0.0)  # m, external bladder (nose)
    hull_radius: float = 0.11  # m, for the immersion fraction at the surface
    # Added mass (surge, sway, heave) [kg] and added inertia (roll, pitch, yaw) [kg m^2]:
    # slender-body and strip estimates, see README.
    added_mass: tuple[float, float, float] = (2.0, 53.0, 61.0)
    added_inertia: tuple[float, float, float] = (0.05, 10.6, 10.7)
    # Linear rotational damping (roll, pitch, yaw) [N m s] beyond what the wing and fin
    # produce through their lever arms: hull skin friction and roll damping of the wings.
    rotational_damping: tuple[float, float, float] = (4.0, 2.0, 2.0)

    @property
    def wing_lift_slope(self) -> float:
        """Wing lift slope a_w [1/rad]."""
        return wing_lift_slope(self.wing_aspect_ratio, self.wing_sweep)

    @property
    def wing_induced_drag(self) -> float:
        """Induced drag of the wings, a_w² / (pi e A) [1/rad²]."""
        return self.wing_lift_slope**2 / (np.pi * self.oswald * self.wing_aspect_ratio)

    @property
    def fin_induced_drag(self) -> float:
        """Induced drag of the fin [1/rad²], for an effective aspect ratio of 2."""
        return self.fin_lift_slope**2 / (np.pi * self.oswald * 2.0)

    @property
    def lift_slope(self) -> float:
        """Lift slope of the whole vehicle, a_h + a_w [1/rad]."""
        return self.hull_lift_slope + self.wing_lift_slope

    @property
    def induced_drag(self) -> float:
        """Induced drag of the whole vehicle, C_D1 [1/rad²]."""
        return self.hull_induced_drag + self.wing_induced_drag


SLOCUM = GliderHydro()


@njit(cache=True)
def wet_fraction(z: float, radius: float) -> float:
    """Immersed fraction of a hull whose axis is at height ``z`` [m, 0 at the sea surface]."""
    return min(max(0.5 - z / (2.0 * radius), 0.0), 1.0)


def immersion(z: np.ndarray, radius: float) -> np.ndarray:
    """:func:`wet_fraction` of each height in ``z`` (read-outs and tests, not a hot path)."""
    return np.vectorize(wet_fraction, otypes=[float])(z, radius)


def packed_parameters(p: GliderHydro) -> np.ndarray:
    """The parameters :func:`wrench_one` reads, in its order (see :data:`PACKED_FIELDS`)."""
    m = p.added_mass
    return np.array(
        [
            p.area, p.cd0, p.hull_lift_slope, p.hull_induced_drag,
            p.wing_lift_slope, p.wing_induced_drag, *p.wing_pos,
            p.fin_area, p.fin_lift_slope, p.fin_induced_drag, *p.fin_pos,
            p.rudder_effectiveness, *p.pump_pos,
            0.0, m[1] - m[0], m[2] - m[0],
        ],
        dtype=float,
    )  # fmt: skip


#: Names of the entries of :func:`packed_parameters`.
PACKED_FIELDS = (
    "area", "cd0", "hull_lift_slope", "hull_induced_drag", "wing_lift_slope", "wing_induced_drag",
    "wing_x", "wing_y", "wing_z", "fin_area", "fin_lift_slope", "fin_induced_drag",
    "fin_x", "fin_y", "fin_z", "rudder_effectiveness", "pump_x", "pump_y", "pump_z",
    "extra_mass_x", "extra_mass_y", "extra_mass_z",
)  # fmt: skip
# Where wrench_one finds them (named, so that the two lists above cannot drift apart silently).
_AREA, _CD0, _HULL_LIFT, _HULL_INDUCED, _WING_LIFT, _WING_INDUCED, _WING = (
    PACKED_FIELDS.index(name)
    for name in ("area", "cd0", "hull_lift_slope", "hull_induced_drag", "wing_lift_slope",
                 "wing_induced_drag", "wing_x")
)  # fmt: skip
_FIN_AREA, _FIN_LIFT, _FIN_INDUCED, _FIN, _RUDDER_EFF, _PUMP, _EXTRA_MASS = (
    PACKED_FIELDS.index(name)
    for name in ("fin_area", "fin_lift_slope", "fin_induced_drag", "fin_x",
                 "rudder_effectiveness", "pump_x", "extra_mass_x")
)  # fmt: skip


@njit(cache=True, inline="always")
def _cross3(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True, inline="always")
def _flow(v, om, r0, r1, r2, rho, wet):
    """Unit flow direction and dynamic pressure at body point r (the point's own velocity)."""
    c0, c1, c2 = _cross3(om[0], om[1], om[2], r0, r1, r2)
    u0, u1, u2 = v[0] + c0, v[1] + c1, v[2] + c2
    speed = np.sqrt(u0 * u0 + u1 * u1 + u2 * u2 + _V_EPS * _V_EPS)
    return u0 / speed, u1 / speed, u2 / speed, 0.5 * rho * speed * speed * wet


@njit(cache=True, inline="always")
def _surface(qa, h0, h1, h2, n0, n1, n2, lift_slope, induced_drag):
    """Lift and induced drag of a thin surface with unit normal n in the flow direction h."""
    s = n0 * h0 + n1 * h1 + n2 * h2  # sine of the incidence
    lift, drag = -lift_slope * s, -induced_drag * s * s
    return (
        qa * (lift * (n0 - s * h0) + drag * h0),
        qa * (lift * (n1 - s * h1) + drag * h1),
        qa * (lift * (n2 - s * h2) + drag * h2),
    )


@njit(cache=True)
def wrench_one(p, v, om, rudder, pump_volume, g, displaced_volume, wet, rho, out):
    """Wrench on one glider, body frame, written to ``out`` (force [N], torque [N m]).

    The compiled kernel behind :func:`body_wrench` and the MuJoCo plant; ``p`` is
    :func:`packed_parameters`, the other arguments are one row of :func:`body_wrench`'s.
    """
    area, cd0, a_h, cdi_h = p[_AREA], p[_CD0], p[_HULL_LIFT], p[_HULL_INDUCED]
    a_w, cdi_w = p[_WING_LIFT], p[_WING_INDUCED]
    fin_area, a_f, cdi_f = p[_FIN_AREA], p[_FIN_LIFT], p[_FIN_INDUCED]
    wx, wy, wz = p[_WING], p[_WING + 1], p[_WING + 2]
    fx, fy, fz = p[_FIN], p[_FIN + 1], p[_FIN + 2]
    px, py, pz = p[_PUMP], p[_PUMP + 1], p[_PUMP + 2]
    # Hull: axisymmetric, lift from the crossflow, parasitic drag plus its induced drag.
    h0, h1, h2, q = _flow(v, om, 0.0, 0.0, 0.0, rho, wet)
    c = h0  # cosine of the total incidence
    lift, drag = q * area * a_h * c, q * area * (cd0 + cdi_h * (1.0 - c * c))
    f0 = lift * (1.0 - c * h0) - drag * h0
    f1 = lift * (0.0 - c * h1) - drag * h1
    f2 = lift * (0.0 - c * h2) - drag * h2
    # Wings: a thin surface with normal z at the wing aerodynamic centre.
    h0, h1, h2, q = _flow(v, om, wx, wy, wz, rho, wet)
    w0, w1, w2 = _surface(q * area, h0, h1, h2, 0.0, 0.0, 1.0, a_w, cdi_w)
    # Fin and rudder: normal y turned by the effective rudder incidence (hinge axis -z).
    delta = p[_RUDDER_EFF] * rudder
    h0, h1, h2, q = _flow(v, om, fx, fy, fz, rho, wet)
    n0, n1 = np.sin(delta), np.cos(delta)
    r0, r1, r2 = _surface(q * fin_area, h0, h1, h2, n0, n1, 0.0, a_f, cdi_f)
    # Velocity part of the anisotropic added mass (Kirchhoff): the isotropic surge value is in
    # MuJoCo's armature, the remainder gives the Munk moment P x v and coupling force P x omega.
    e = _EXTRA_MASS
    m0, m1, m2 = p[e] * v[0] * wet, p[e + 1] * v[1] * wet, p[e + 2] * v[2] * wet
    # Buoyancy: the hull's displaced volume at the CB, the pump's volume at the nose bladder.
    hull_b = -rho * GRAVITY * displaced_volume * wet
    pump_b = -rho * GRAVITY * pump_volume * wet
    b0, b1, b2 = pump_b * g[0], pump_b * g[1], pump_b * g[2]
    k0, k1, k2 = _cross3(m0, m1, m2, om[0], om[1], om[2])
    out[0] = f0 + w0 + r0 + hull_b * g[0] + b0 + k0
    out[1] = f1 + w1 + r1 + hull_b * g[1] + b1 + k1
    out[2] = f2 + w2 + r2 + hull_b * g[2] + b2 + k2
    t = _cross3(wx, wy, wz, w0, w1, w2)
    u = _cross3(fx, fy, fz, r0, r1, r2)
    b = _cross3(px, py, pz, b0, b1, b2)
    k = _cross3(m0, m1, m2, v[0], v[1], v[2])
    for j in range(3):
        out[3 + j] = t[j] + u[j] + b[j] + k[j]


class HullState(NamedTuple):
    """What the wrench on ``n`` gliders depends on, each row one glider, in its body frame.

    Attributes
    ----------
    v_body : ndarray, shape (n, 3)
        Velocity of the centre of buoyancy relative to the water [m/s].
    omega_body : ndarray, shape (n, 3)
        Angular velocity [rad/s].
    rudder : ndarray, shape (n,)
        Rudder angle [rad], positive turning to port.
    pump_volume : ndarray, shape (n,)
        Volume change of the buoyancy engine [m^3], positive more buoyant.
    gravity_body : ndarray, shape (n, 3)
        Unit vector of gravity (pointing down) in the body frame.
    displaced_volume : float or ndarray, shape (n,)
        Displaced volume at zero pump volume [m^3].
    wet : ndarray, shape (n,)
        Immersed fraction in [0, 1]; scales buoyancy and hydrodynamic forces.
    """

    v_body: np.ndarray
    omega_body: np.ndarray
    rudder: np.ndarray
    pump_volume: np.ndarray
    gravity_body: np.ndarray
    displaced_volume: float | np.ndarray
    wet: np.ndarray


def body_wrench(
    p: GliderHydro, hull: HullState, rho: float = RHO_SEAWATER
) -> tuple[np.ndarray, np.ndarray]:
    """Hydrodynamic and hydrostatic wrench on ``n`` gliders, in their body frames.

    The reference, in Python, of what the plant's compiled kernels compute (:func:`wrench_one`).

    Parameters
    ----------
    p : GliderHydro
        Parameters of the glider model.
    hull : HullState
        The gliders' velocities, actuators and immersion.
    rho : float
        Water density [kg/m^3].

    Returns
    -------
    force, torque : ndarray, shape (n, 3)
        Force [N] and torque about the centre of buoyancy [N m], body frame.
    """
    v_body, omega_body = np.asarray(hull.v_body, float), np.asarray(hull.omega_body, float)
    n = v_body.shape[0]
    row = np.ones(n)
    per_glider = (hull.rudder, hull.pump_volume, hull.wet)
    rudder, pump, wet = (np.asarray(x, float) * row for x in per_glider)
    volume = np.asarray(hull.displaced_volume, float) * row
    g = np.asarray(hull.gravity_body, float)
    packed, out = packed_parameters(p), np.empty((n, 6))
    for i in range(n):
        wrench_one(
            packed, v_body[i], omega_body[i], rudder[i], pump[i], g[i], volume[i], wet[i], rho,
            out[i],
        )  # fmt: skip
    return out[:, :3], out[:, 3:]


@dataclass(frozen=True)
class SteadyGlide:
    """Steady glide predicted by the Merckelbach model (angles in rad, speeds in m/s)."""

    aoa: float  # rad, angle of attack magnitude
    glide_angle: float  # rad, magnitude of the glide path angle below/above horizontal
    speed: float  # m/s, speed through water

    @property
    def horizontal_speed(self) -> float:
        """Horizontal speed through water [m/s]."""
        return self.speed * np.cos(self.glide_angle)

    @property
    def vertical_speed(self) -> float:
        """Magnitude of the vertical speed through water [m/s]."""
        return self.speed * np.sin(self.glide_angle)


def steady_glide(
    p: GliderHydro, pitch: float, pump_volume: float, rho: float = RHO_SEAWATER
) -> SteadyGlide:
    """Solve the published steady-glide equations for a pitch and a buoyancy change.

    The glide path is steeper than the pitch by the angle of attack:
    ``tan(|pitch| + alpha) = (C_D0 + C_D1 alpha²) / (a alpha)`` and
    ``rho g |dV| sin(glide) = q S (C_D0 + C_D1 alpha²)``.

    Parameters
    ----------
    p : GliderHydro
        Parameters of the glider model.
    pitch : float
        Pitch magnitude [rad], between 0 and pi/2.
    pump_volume : float
        Buoyancy change [m^3]; only its magnitude matters.
    rho : float
        Water density [kg/m^3].

    Returns
    -------
    SteadyGlide
    """
    theta = abs(pitch)
    a, cd0, cd1 = p.lift_slope, p.cd0, p.induced_drag

    def residual(alpha):
        return a * alpha * np.tan(theta + alpha) - (cd0 + cd1 * alpha**2)

    alpha = brentq(residual, 1e-9, np.pi / 2 - theta - 1e-9)
    glide = theta + alpha
    cd = cd0 + cd1 * alpha**2
    speed = np.sqrt(2 * GRAVITY * abs(pump_volume) * np.sin(glide) / (p.area * cd))
    return SteadyGlide(aoa=alpha, glide_angle=glide, speed=float(speed))
