"""A whole formation sample of LOWCTRL and MuJoCo physics in one compiled call.

Between two formation samples each glider's LOWCTRL ticks 60 times and the plant takes 600
physics steps. Tick by tick, the Python around each tick (read the flight data, tick, set the
commands, read the current, step, check, integrate the water track) costs about three times
what the tick's ten physics steps cost in MuJoCo. :func:`fly` does the same sequence in
compiled code: for each tick, :func:`~controllers.lowctrl_core.tick_fleet` on the flight data,
the commands clipped as :meth:`~uuvsim.plant.mujoco.MujocoPlant.set_commands` clips them, the
current held per stretch at each vehicle's mid-stretch depth, the physics steps of
:func:`~uuvsim.plant.mujoco_kernels.advance_steps`, and the trapezoid of the water track.

It is the Python path of :meth:`MujocoPlant.advance <uuvsim.plant.mujoco.MujocoPlant.advance>`
and ``_steps`` written once more in compiled code (the stretch loop, the clipping, the mid-stretch
depth, the trapezoid): a change to one is a change to the other, which the tests comparing the two
paths to the bit catch.

It needs a current that compiled code can read: steady and varying with depth only
(:meth:`uuvsim.plant.currents.CurrentField.depth_profile`). Other fields (tidal, gridded) are flown
tick by tick, with the same result for the same field. :meth:`MujocoPlant.fly
<uuvsim.plant.mujoco.MujocoPlant.fly>` calls it and keeps the plant's books.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from controllers import angles, flight_data, lowctrl_core, pitch
from controllers.lowctrl_core import tick_fleet
from controllers.numba_cache import drop_stale
from uuvsim.plant import hydrodynamics, mujoco_kernels
from uuvsim.plant.mujoco_kernels import (
    BAD_COMMAND,
    FLOWN,
    NOT_FINITE,
    UNSTABLE_STEP,
    advance_steps,
    flight_data_fleet,
    unstable_warning,
)


@njit(cache=True, nogil=True)
def fly(ticks, dt, clock, controller, flight, water, engine, physics):
    """``ticks`` LOWCTRL samples of ``dt`` seconds, each followed by its physics steps.

    Parameters
    ----------
    ticks : int
        LOWCTRL samples to fly.
    dt : float
        LOWCTRL sample time [s].
    clock : tuple
        ``(t_target, time, hold)``, below.
    controller : tuple
        ``(states, gains, flights, outs)``, below.
    flight : tuple
        ``(lo, hi, battery_q, profile_depth, profile_u, profile_v, track_xy, track_velocity,
        sensordata, altimeters)``, the last as
        :func:`~uuvsim.plant.mujoco_kernels.flight_data_fleet` takes it.
    water : tuple
        :meth:`~uuvsim.plant.mujoco.MujocoPlant.water_tables`: the ocean's depth, density,
        temperature and pressure tables (empty: the constant tank), the hulls' zero-pump volumes
        and their compressibility, thermal expansion and reference temperature.
    engine : tuple
        ``(mj_step_address, model_address, data_address, warnings, unstable)``, as
        :func:`~uuvsim.plant.mujoco_kernels.advance_steps` takes it.
    physics : tuple
        :meth:`~uuvsim.plant.mujoco.MujocoPlant.physics_arguments`, whose ``current`` is the
        held current, written here per stretch.

    The entries:

    t_target, time : float
        The plant's clock: where its time should be (the sum of what it was asked to advance)
        and ``mjData.time``, which the kernel counts on as MuJoCo does to size each tick's
        steps as :meth:`~uuvsim.plant.mujoco.MujocoPlant.advance` sizes them.
    hold : int
        Physics steps per stretch of held current.
    states, gains, flights, outs
        The arguments of :func:`~controllers.lowctrl_core.tick_fleet` (the fleet's arrays).
    lo, hi : ndarray, shape (n, 3)
        The actuators' travel, which the commands are clipped to.
    battery_q : ndarray of int, shape (n,)
        qpos address of each battery joint (for the flight data).
    profile_depth, profile_u, profile_v : ndarray
        The current as a table over depth
        (:meth:`~uuvsim.plant.currents.CurrentField.depth_profile`).
    track_xy, track_velocity : ndarray, shape (n, 2) or (0, 2)
        The water track being integrated and the velocity through the water at its last
        point; empty if the plant is not tracking.

    Returns
    -------
    done, status, vehicle, t_target : int, int, int, float
        Ticks flown in full; :data:`~uuvsim.plant.mujoco_kernels.FLOWN` or why the flight stopped
        (``BAD_COMMAND``, ``UNSTABLE_STEP``, ``NOT_FINITE``); the vehicle concerned or -1;
        where the plant's time should now be.
    """
    t_target, time, hold = clock
    states, gains, flights, outs = controller
    lo, hi, battery_q, profile_depth, profile_u, profile_v, track_xy, track_velocity = flight[:8]
    sensordata, altimeter = flight[8], flight[9]
    warnings, unstable = engine[3], engine[4]
    qpos, qvel, timestep, qadr, dadr, rudder_q = (
        physics[0], physics[1], physics[4], physics[5], physics[6], physics[7]
    )  # fmt: skip
    command, setpoint, volume, current, rho = (
        physics[9],
        physics[10],
        physics[14],
        physics[15],
        physics[18],
    )
    water_depth, water_rho, water_t, water_p, volume0, eps, alpha, t0 = water
    stratified = water_depth.shape[0] > 0
    n = qadr.shape[0]
    for tick in range(ticks):
        flight_data_fleet(
            (qpos, qvel, sensordata, time), qadr, dadr, rudder_q, battery_q, altimeter, current,
            setpoint, flights,
        )  # fmt: skip
        tick_fleet(states, gains, flights, dt, outs)
        for i in range(n):
            if not np.isfinite(outs[i, 0] + outs[i, 1] + outs[i, 2]):
                return tick, BAD_COMMAND, i, t_target
        for i in range(n):
            for j in range(3):
                command[i, j] = min(max(outs[i, j], lo[i, j]), hi[i, j])
        t_target += dt
        steps = int(round((t_target - time) / timestep))
        while steps > 0:
            stretch = min(steps, hold)
            half = 0.5 * stretch * timestep
            for i in range(n):
                depth = -(qpos[qadr[i] + 2] + half * qvel[dadr[i] + 2])
                current[i, 0] = np.interp(depth, profile_depth, profile_u)
                current[i, 1] = np.interp(depth, profile_depth, profile_v)
                if stratified:  # as MujocoPlant._hold_water, at the same depth
                    pressure = np.interp(depth, water_depth, water_p)
                    temperature = np.interp(depth, water_depth, water_t)
                    rho[i] = np.interp(depth, water_depth, water_rho)
                    volume[i] = volume0[i] * (1.0 - eps * pressure + alpha * (temperature - t0))
            done = advance_steps(engine, stretch, physics)
            for _ in range(done):
                time += timestep  # mjData.time, counted as MuJoCo counts it (not readable here)
            if unstable_warning(warnings, unstable):
                return tick, UNSTABLE_STEP, -1, t_target
            steps -= stretch
        if not np.isfinite(qpos.sum() + qvel.sum()):
            return tick, NOT_FINITE, -1, t_target
        if track_xy.shape[0] > 0:
            for i in range(n):
                for j in range(2):
                    velocity = qvel[dadr[i] + j] - current[i, j]
                    track_xy[i, j] += 0.5 * (track_velocity[i, j] + velocity) * dt
                    track_velocity[i, j] = velocity
    return ticks, FLOWN, -1, t_target


drop_stale(
    fly,
    __file__,
    [
        lowctrl_core.__file__,
        angles.__file__,
        pitch.__file__,
        flight_data.__file__,
        mujoco_kernels.__file__,
        hydrodynamics.__file__,
    ],
)
