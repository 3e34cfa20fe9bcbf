"""The one place where the formation layer's normalised units meet SI.

The formation layer (FORMCTRL, FTC, the scenario's formation) measures lengths in a *length unit*
and time in samples of length Ts; its controls are movements per sample. The plant is SI.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FormationUnits:
    """Conversion between formation units and SI.

    Parameters
    ----------
    length_m : float
        Metres per formation length unit.
    sample_s : float
        Ts: seconds per sample.

    Examples
    --------
    >>> FormationUnits(20.0, 60.0).velocity_to_si(np.array([0.5, 0.0, 0.1]))
    array([0.16666667, 0.        , 0.00166667])
    """

    length_m: float = 1.0
    sample_s: float = 1.0

    def velocity_to_si(self, u: np.ndarray) -> np.ndarray:
        """(v, s, w) per sample -> (m/s, m/s, rad/s)."""
        scale = np.array([self.length_m, self.length_m, 1.0]) / self.sample_s
        return np.asarray(u, float) * scale

    def pose_from_si(self, q: np.ndarray) -> np.ndarray:
        """(x [m], y [m], theta) -> formation units; works on (..., 3) arrays."""
        q = np.array(q, float)
        q[..., :2] /= self.length_m
        return q

    def pose_to_si(self, q: np.ndarray) -> np.ndarray:
        """Formation units -> (x [m], y [m], theta)."""
        q = np.array(q, float)
        q[..., :2] *= self.length_m
        return q
