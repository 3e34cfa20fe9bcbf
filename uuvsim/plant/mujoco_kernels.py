"""Compiled kernels of the MuJoCo fleet: physics steps with hydrodynamics, and state read-outs.

A glider fleet's ``mj_step`` is cheap (about 10 µs for five gliders), so anything done in Python
between two steps would dominate a run. :func:`advance_steps` is compiled with Numba and does a
whole stretch of steps: move each actuator toward its command at its rate limit, compute each
vehicle's wrench (:func:`uuvsim.plant.hydrodynamics.wrench_one`) from its velocity relative to the
water, write it to ``qfrc_applied`` and call MuJoCo's own ``mj_step`` from the shared library
the ``mujoco`` package ships (through ``ctypes``). Where that library cannot be found, the
plant calls :func:`apply_forces` and ``mujoco.mj_step`` step by step instead: the same physics,
slower.

:func:`rotations` and :func:`flight_data` read the vehicles' attitude and what LOWCTRL flies on
without a round of small NumPy operations per vehicle.

The arrays passed in are views of the ``mjData`` buffers (``qpos``, ``qvel``, ``ctrl``,
``qfrc_applied``), which MuJoCo never reallocates, so the kernels read and write MuJoCo's state
in place.

Called this way ``mj_step`` bypasses the Python binding: a MuJoCo *error* inside it (none is
expected of gliders in open water; an arena overflow from thousands of contacts would be one)
ends the process with MuJoCo's message instead of raising ``mujoco.FatalError``, and MuJoCo's
*warnings* are printed by MuJoCo (and appended to ``MUJOCO_LOG.TXT`` in the working folder); the
plant checks the warning counters after every stretch and stops on an instability.
The kernels' Numba cache is dropped when :mod:`uuvsim.plant.hydrodynamics`, whose code they compile
in, changes (:mod:`controllers.numba_cache`).
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import mujoco
import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from controllers.numba_cache import drop_stale
from uuvsim.plant import hydrodynamics
from uuvsim.plant.hydrodynamics import wet_fraction, wrench_one

CC = 1e-6  # m^3 per cubic centimetre


def _load_mj_step():
    """MuJoCo's ``mj_step`` as a ctypes function, or None if the library is not found."""
    folder = Path(mujoco.__file__).parent
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        for path in sorted(folder.glob(pattern)):
            try:
                function = ctypes.CDLL(str(path)).mj_step
            except (OSError, AttributeError):
                continue
            function.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
            function.restype = None
            return function
    return None


#: How a compiled flight (a controller ticking between stretches of steps) ended: flown in
#: full, a command not finite, a MuJoCo instability warning, a state not finite.
FLOWN, BAD_COMMAND, UNSTABLE_STEP, NOT_FINITE = 0, 1, 2, 3

_MJ_STEP = _load_mj_step()
#: Address of MuJoCo's ``mj_step`` for :func:`advance_steps`, or 0 if the library was not found.
MJ_STEP_ADDRESS = ctypes.cast(_MJ_STEP, ctypes.c_void_p).value if _MJ_STEP else 0


@njit(cache=True, inline="always")
def _rotation_into(qpos, a, rot):
    """Rotation matrix (body to world) of the free joint at qpos address ``a``."""
    w, x, y, z = qpos[a + 3], qpos[a + 4], qpos[a + 5], qpos[a + 6]
    norm = np.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    rot[0, 0] = 1 - 2 * (y * y + z * z)
    rot[0, 1] = 2 * (x * y - w * z)
    rot[0, 2] = 2 * (x * z + w * y)
    rot[1, 0] = 2 * (x * y + w * z)
    rot[1, 1] = 1 - 2 * (x * x + z * z)
    rot[1, 2] = 2 * (y * z - w * x)
    rot[2, 0] = 2 * (x * z - w * y)
    rot[2, 1] = 2 * (y * z + w * x)
    rot[2, 2] = 1 - 2 * (x * x + y * y)


@njit(cache=True)
def apply_forces(physics):
    """One step's actuator moves and external wrenches, written into MuJoCo's buffers.

    Parameters
    ----------
    physics : tuple
        :meth:`~uuvsim.plant.mujoco.MujocoPlant.physics_arguments`: the entries below, in order.
    qpos, qvel, ctrl, qfrc : ndarray
        Views of ``mjData.qpos``, ``qvel``, ``ctrl`` and ``qfrc_applied``.
    dt : float
        Physics time step [s].
    qadr, dadr, rudder_q : ndarray of int, shape (n,)
        Per vehicle: root joint qpos and dof address, rudder qpos address.
    act : ndarray of int, shape (n, 2)
        Rudder and battery actuator ids.
    command, setpoint, rate : ndarray, shape (n, 3)
        Commands, rate-limited set-points (updated here; the pump column is its state) and rate
        limits, in the order rudder [rad], battery [m], pump [cc].
    frozen : ndarray of bool, shape (n, 3)
        Frozen actuators keep their set-point.
    dropped, volume : ndarray, shape (n,)
        Buoyancy of a released drop weight [cc]; displaced volume at zero pump [m^3].
    current : ndarray, shape (n, 2)
        Current at each vehicle (east, north) [m/s].
    params : ndarray, shape (n, k)
        :func:`~uuvsim.plant.hydrodynamics.packed_parameters` of each vehicle's model.
    radius : ndarray, shape (n,)
        Hull radius, for the immersed fraction at the surface [m].
    rho : ndarray, shape (n,)
        Density of the water at each vehicle [kg/m^3].
    """
    qpos, qvel, ctrl, qfrc, dt, qadr, dadr, rudder_q, act = physics[:9]
    command, setpoint, rate, frozen, dropped, volume, current, params, radius, rho = physics[9:]
    v_body, omega, g_body = np.empty(3), np.empty(3), np.empty(3)
    wrench, rot = np.empty(6), np.empty((3, 3))
    for i in range(qadr.shape[0]):
        for j in range(3):
            if not frozen[i, j]:
                step = min(max(command[i, j] - setpoint[i, j], -rate[i, j] * dt), rate[i, j] * dt)
                setpoint[i, j] += step
        ctrl[act[i, 0]] = setpoint[i, 0]
        ctrl[act[i, 1]] = setpoint[i, 1]
        a, d = qadr[i], dadr[i]
        _rotation_into(qpos, a, rot)
        rel = (qvel[d] - current[i, 0], qvel[d + 1] - current[i, 1], qvel[d + 2])
        for j in range(3):
            v_body[j] = rot[0, j] * rel[0] + rot[1, j] * rel[1] + rot[2, j] * rel[2]
            omega[j] = qvel[d + 3 + j]
            g_body[j] = -rot[2, j]  # world -z in the body frame
        wet = wet_fraction(qpos[a + 2], radius[i])
        pump = (setpoint[i, 2] + dropped[i]) * CC
        wrench_one(
            params[i],
            v_body,
            omega,
            qpos[rudder_q[i]],
            pump,
            g_body,
            volume[i],
            wet,
            rho[i],
            wrench,
        )
        # As generalised forces of the free joint: its translational dofs take the force in the
        # world frame, its rotational dofs the torque about the body origin (the CB) in the body
        # frame, which is what wrench_one gives. (Cheaper than xfrc_applied's Jacobians.)
        for j in range(3):
            qfrc[d + j] = rot[j, 0] * wrench[0] + rot[j, 1] * wrench[1] + rot[j, 2] * wrench[2]
            qfrc[d + 3 + j] = wrench[3 + j]


@intrinsic
def _call_mj_step(typingctx, function_address, model_address, data_address):
    """Call ``mj_step`` at ``function_address``: an address as an argument keeps it cacheable."""
    signature = types.void(types.intp, types.intp, types.intp)

    def codegen(context, builder, sig, args):
        function, model, data = args
        pointer = ir.IntType(8).as_pointer()
        kind = ir.FunctionType(ir.VoidType(), [pointer, pointer])
        mj_step = builder.inttoptr(function, kind.as_pointer())
        builder.call(mj_step, [builder.inttoptr(model, pointer), builder.inttoptr(data, pointer)])
        return context.get_dummy_value()

    return signature, codegen


@njit(cache=True, nogil=True)
def advance_steps(engine, steps, physics):
    """``steps`` physics steps, each :func:`apply_forces` then ``mj_step``, in compiled code.

    ``engine`` is ``(mj_step_address, model_address, data_address, warnings, unstable)``:
    :data:`MJ_STEP_ADDRESS`, the plant's ``mjModel*`` and ``mjData*``, a view of
    ``mjData.warning.number`` and the warnings that stop the stretch; ``physics`` is the tuple
    :func:`apply_forces` takes.

    Returns
    -------
    int
        Steps done: fewer than ``steps`` if one of the ``unstable`` warnings was raised (on the
        last step as well: check :func:`unstable_warning` after the call).
    """
    mj_step_address, model_address, data_address, warnings, unstable = engine
    for done in range(steps):
        apply_forces(physics)
        _call_mj_step(mj_step_address, model_address, data_address)
        if unstable_warning(warnings, unstable):
            return done + 1
    return steps


@njit(cache=True)
def unstable_warning(warnings, unstable) -> bool:
    """Whether MuJoCo has raised one of the ``unstable`` warnings (it then resets the state)."""
    for kind in unstable:
        if warnings[kind] > 0:
            return True
    return False


@njit(cache=True)
def rotations(qpos, qadr):
    """Positions (n, 3) and body-to-world rotations (n, 3, 3) of the vehicles' free joints."""
    n = qadr.shape[0]
    pos, rot = np.empty((n, 3)), np.empty((n, 3, 3))
    for i in range(n):
        for j in range(3):
            pos[i, j] = qpos[qadr[i] + j]
        _rotation_into(qpos, qadr[i], rot[i])
    return pos, rot


@njit(cache=True)
def flight_data(qpos, qvel, a, d, rudder_q, battery_q, current, pump_cc, altitude, out):
    """What LOWCTRL flies on, of the vehicle at qpos address ``a`` and dof address ``d``.

    Written to ``out`` in LOWCTRL's order, :data:`controllers.flight_data.FLIGHT_FIELDS` (SI
    units, angles in rad, depth positive down; velocities world frame, "water" relative to the
    ``current`` (east, north)).
    """
    rot = np.empty((3, 3))
    _rotation_into(qpos, a, rot)
    wx, wy, wz = qvel[d] - current[0], qvel[d + 1] - current[1], qvel[d + 2]
    om0, om1, om2 = qvel[d + 3], qvel[d + 4], qvel[d + 5]
    out[0] = -qpos[a + 2]
    out[1] = np.arcsin(min(max(rot[2, 0], -1.0), 1.0))
    out[2] = np.arctan2(rot[1, 0], rot[0, 0])
    out[3] = rot[2, 0] * om0 + rot[2, 1] * om1 + rot[2, 2] * om2
    out[4] = np.sqrt(wx * wx + wy * wy + wz * wz)
    out[5], out[6], out[7] = wx, wy, wz
    out[8], out[9] = qvel[d], qvel[d + 1]
    out[10], out[11], out[12] = qpos[rudder_q], qpos[battery_q], pump_cc
    out[13] = altitude


@njit(cache=True)
def _mix64(x):
    """SplitMix64's finaliser: a well-mixed 64-bit integer from any other (counter-based)."""
    x = x + np.uint64(0x9E3779B97F4A7C15)
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


@njit(cache=True)
def altimeter_reading(raw, works, sigma, key, vehicle, time, reach):
    """What vehicle ``vehicle``'s altimeter reads at ``time`` [s] from MuJoCo's range ``raw``.

    -1 when it has failed or found no bottom within ``reach`` [m] (MuJoCo's rangefinder reads
    its cutoff for a bottom beyond it); otherwise the range plus Gaussian noise of
    ``sigma`` [m] (never below 0). The noise is a function of (``key``, vehicle, time in ms)
    alone, so that the compiled flight and the tick-by-tick one read the same numbers, and the
    same seed gives the same readings; ``sigma = 0`` returns ``raw`` untouched.
    """
    if not works or raw < 0.0 or raw >= reach:
        return -1.0
    if sigma <= 0.0:
        return raw
    tick = np.uint64(np.int64(np.round(time * 1000.0)))
    base = _mix64(key ^ (np.uint64(vehicle) << np.uint64(48)) ^ tick)
    u1 = (np.float64(base >> np.uint64(11)) + 1.0) * 2.0**-53  # (0, 1]
    u2 = np.float64(_mix64(base) >> np.uint64(11)) * 2.0**-53
    return max(raw + sigma * np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2), 0.0)


@njit(cache=True)
def flight_data_fleet(state, qadr, dadr, rudder_q, battery_q, altimeter, current, setpoint, out):
    """:func:`flight_data` of every vehicle, row ``i`` of ``out`` (n, len(FLIGHT_FIELDS)).

    ``state`` is ``(qpos, qvel, sensordata, time)``; ``altimeter`` is ``(sensordata address of
    each altimeter, whether it works, its noise sigma, the noise key, the range)`` (see
    :func:`altimeter_reading`); ``current`` is (n, 2) at each vehicle, ``setpoint`` the plant's
    (n, 3) set-points (the pump column is the buoyancy engine's state).
    """
    qpos, qvel, sensordata, time = state
    adr, ok, sigma, key, reach = altimeter
    for i in range(qadr.shape[0]):
        altitude = altimeter_reading(sensordata[adr[i]], ok[i], sigma[i], key, i, time, reach)
        flight_data(
            qpos, qvel, qadr[i], dadr[i], rudder_q[i], battery_q[i], current[i],
            setpoint[i, 2], altitude, out[i],
        )  # fmt: skip


drop_stale(apply_forces, __file__, [hydrodynamics.__file__])
