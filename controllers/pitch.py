"""Pitch hold on the moving mass: a PID from pitch to battery position.

LOWCTRL holds the glide pitch with it (:mod:`controllers.lowctrl_core`, compiled) and the
steady-glide experiment flies one glider on it (:mod:`uuvsim.plant.glide`);
:func:`pitch_pid` is compiled so that both run the same code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit


@njit(cache=True)
def pitch_pid(kp, ki, kd, travel, integral, last, target, pitch, dt):
    """One sample of the pitch PID: ``(battery [m], integral, last pitch)``.

    ``last`` is the pitch of the previous sample, NaN on the first one (no derivative then).
    The integral stops while the battery is at its travel (anti-windup). Compiled, so that
    LOWCTRL's compiled tick calls the same code as :class:`PitchController`.
    """
    error = target - pitch
    rate = 0.0 if np.isnan(last) else (pitch - last) / dt
    u = -(kp * error + ki * (integral + error * dt)) + kd * rate
    if abs(u) < travel:
        integral += error * dt
    return min(max(u, -travel), travel), integral, pitch


@dataclass
class PitchController:
    """PID control of pitch with the battery position (negative battery is nose up).

    The derivative acts on the measured pitch, so a step of the target does not kick.

    Parameters
    ----------
    kp : float
        Proportional gain [m/rad].
    ki : float
        Integral gain [m/(rad s)].
    kd : float
        Derivative gain [m s/rad]; damps the pendulum mode of the bottom-heavy hull.
    travel : float
        Battery travel limit [m]; the integrator stops at it (anti-windup).
    """

    kp: float = 0.03
    ki: float = 0.004
    kd: float = 0.1
    travel: float = 0.025
    _integral: float = 0.0
    _last: float | None = None

    def __call__(self, target: float, pitch: float, dt: float) -> float:
        """Return the battery set-point [m] for a pitch ``target`` and measured ``pitch`` [rad]."""
        last = np.nan if self._last is None else self._last
        u, self._integral, self._last = pitch_pid(
            self.kp, self.ki, self.kd, self.travel, self._integral, last, target, pitch, dt
        )
        return float(u)
