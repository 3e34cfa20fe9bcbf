"""Hydrodynamic and hydrostatic forces against the published glider model they implement."""

import numpy as np
import pytest

from uuvsim.plant.hydrodynamics import (
    GRAVITY,
    RHO_SEAWATER,
    SLOCUM,
    HullState,
    body_wrench,
    immersion,
    steady_glide,
    wing_lift_slope,
)

DOWN = np.array([[0.0, 0.0, -1.0]])
V0 = 0.05  # m^3, displaced volume used in these checks


def wrench(v, omega=(0, 0, 0), rudder=0.0, pump=0.0, gravity=DOWN, wet=1.0, p=SLOCUM):
    f, t = body_wrench(
        p,
        HullState(
            np.atleast_2d(np.asarray(v, float)),
            np.atleast_2d(np.asarray(omega, float)),
            np.array([rudder]),
            np.array([pump]),
            gravity,
            V0,
            np.array([wet]),
        ),
    )
    return f[0], t[0]


def hydro(v, **kw):
    """The wrench without the buoyancy of the hull."""
    f, t = wrench(v, **kw)
    return f - [0, 0, RHO_SEAWATER * GRAVITY * V0 * kw.get("wet", 1.0)], t


def test_wing_lift_slope_grows_with_aspect_ratio_and_falls_with_sweep():
    assert wing_lift_slope(7, 0.0) > wing_lift_slope(7, np.radians(43)) > wing_lift_slope(3, 0.7)
    assert wing_lift_slope(1e6, 0.0) == pytest.approx(2 * np.pi, rel=1e-3)  # 2-D thin aerofoil


def test_at_rest_only_buoyancy_acts_at_the_centre_of_buoyancy():
    f, t = wrench([0, 0, 0])
    np.testing.assert_allclose(f, [0, 0, RHO_SEAWATER * GRAVITY * V0], rtol=1e-9)
    np.testing.assert_allclose(t, 0, atol=1e-9)


def test_pump_volume_at_the_nose_pitches_nose_up():
    f, t = wrench([0, 0, 0], pump=230e-6)
    assert f[2] == pytest.approx(RHO_SEAWATER * GRAVITY * (V0 + 230e-6))
    assert t[1] == pytest.approx(-RHO_SEAWATER * GRAVITY * 230e-6 * SLOCUM.pump_pos[0])
    assert t[1] < 0  # about +y, negative is nose up


@pytest.mark.parametrize("alpha_deg", [1.0, 2.5, 4.0])
def test_small_angle_lift_and_drag_equal_the_merckelbach_model(alpha_deg):
    alpha, speed = np.radians(alpha_deg), 0.35
    v = speed * np.array([np.cos(alpha), 0.0, -np.sin(alpha)])  # flow from below: alpha > 0
    f, _ = hydro(v)
    vhat = v / speed
    lift_dir = np.array([np.sin(alpha), 0.0, np.cos(alpha)])
    q_s = 0.5 * RHO_SEAWATER * speed**2 * SLOCUM.area
    drag = -f @ vhat
    lift = f @ lift_dir
    assert drag == pytest.approx(q_s * (SLOCUM.cd0 + SLOCUM.induced_drag * alpha**2), rel=5e-3)
    assert lift == pytest.approx(q_s * SLOCUM.lift_slope * alpha, rel=5e-3)  # sin(a)cos(a) vs a


def test_hydrodynamic_force_never_does_positive_work():
    rng = np.random.default_rng(3)
    for _ in range(200):
        v = rng.normal(scale=0.4, size=3)
        f, _ = hydro(v, rudder=rng.uniform(-0.45, 0.45))
        assert f @ v < 0


def test_forces_scale_with_speed_squared():
    v = np.array([0.3, 0.02, -0.03])
    f1, t1 = hydro(v)
    f2, t2 = hydro(2 * v)
    np.testing.assert_allclose(f2, 4 * f1, rtol=1e-4)  # up to the rest regulariser
    np.testing.assert_allclose(t2, 4 * t1, rtol=1e-4)


def test_sideslip_and_rudder_give_mirror_images():
    f_port, t_port = hydro([0.3, 0.03, 0.0])
    f_stbd, t_stbd = hydro([0.3, -0.03, 0.0])
    assert f_port[1] < 0 and f_stbd[1] == pytest.approx(-f_port[1])
    assert t_stbd[2] == pytest.approx(-t_port[2])
    _, t_left = hydro([0.3, 0, 0], rudder=0.2)
    _, t_right = hydro([0.3, 0, 0], rudder=-0.2)
    assert t_left[2] > 0 and t_right[2] == pytest.approx(-t_left[2])  # positive: to port


def test_rotation_is_damped_by_the_wings_and_fin():
    _, t_pitch = hydro([0.3, 0, 0], omega=[0, 0.1, 0])
    _, t_yaw = hydro([0.3, 0, 0], omega=[0, 0, 0.1])
    assert t_pitch[1] < 0 and t_yaw[2] < 0


def test_munk_moment_is_destabilising():
    p = SLOCUM
    no_wings = type(p)(**{**p.__dict__, "wing_pos": (0.0, 0.0, 0.0)})
    _, t = hydro([0.3, 0.0, -0.02], p=no_wings)  # alpha > 0: nose above the flow
    assert t[1] < 0  # pushes the nose further up
    assert t[1] == pytest.approx(-(p.added_mass[2] - p.added_mass[0]) * 0.3 * 0.02, rel=1e-6)


def test_surface_reduces_buoyancy_and_forces():
    assert immersion(-1.0, 0.11) == 1.0 and immersion(1.0, 0.11) == 0.0
    assert immersion(0.0, 0.11) == pytest.approx(0.5)
    f_dry, _ = wrench([0.3, 0, 0], wet=0.0)
    np.testing.assert_allclose(f_dry, 0, atol=1e-12)


def test_steady_glide_solves_its_own_equations():
    g = steady_glide(SLOCUM, np.radians(26), 230e-6)
    alpha, xi = g.aoa, g.glide_angle
    cd = SLOCUM.cd0 + SLOCUM.induced_drag * alpha**2
    cl = SLOCUM.lift_slope * alpha
    assert xi == pytest.approx(np.radians(26) + alpha)  # the path is steeper than the pitch
    assert np.tan(xi) == pytest.approx(cd / cl)
    buoyancy = RHO_SEAWATER * GRAVITY * 230e-6
    q_s = 0.5 * RHO_SEAWATER * g.speed**2 * SLOCUM.area
    assert buoyancy == pytest.approx(q_s * np.hypot(cd, cl))
    assert steady_glide(SLOCUM, 0.45, 400e-6).speed == pytest.approx(
        steady_glide(SLOCUM, 0.45, 100e-6).speed * 2
    )


def test_packed_parameters_are_where_their_names_say():
    from uuvsim.plant.hydrodynamics import PACKED_FIELDS, packed_parameters

    packed = dict(zip(PACKED_FIELDS, packed_parameters(SLOCUM), strict=True))
    assert packed["fin_area"] == SLOCUM.fin_area
    assert packed["rudder_effectiveness"] == SLOCUM.rudder_effectiveness
    assert (packed["pump_x"], packed["pump_z"]) == (SLOCUM.pump_pos[0], SLOCUM.pump_pos[2])
    assert packed["extra_mass_z"] == SLOCUM.added_mass[2] - SLOCUM.added_mass[0]
    assert packed["wing_lift_slope"] == SLOCUM.wing_lift_slope
