"""Angles wrapped to one turn: the NumPy form for the formation layer, a compiled one for LOWCTRL.

:func:`wrap_angle` is the reference, used by the kinematics, the sensors and LOC on arrays.
:func:`wrap` is LOWCTRL's, compiled with Numba into its per-tick loops; it wraps to (-pi, pi]
through ``arctan2`` and equals :func:`wrap_angle` everywhere but at -pi itself (a test holds
them equal).
"""

from __future__ import annotations

import numpy as np
from numba import njit


def wrap_angle(angle):
    """Wrap an angle (or an array of angles) to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


@njit(cache=True)
def wrap(angle):
    """Angle in (-pi, pi], compiled (LOWCTRL's loops)."""
    return np.arctan2(np.sin(angle), np.cos(angle))
