"""Sensors: how truth in the plant becomes what an agent knows of itself and its neighbours.

In this version a vehicle knows its own pose and the relative configuration of every other
vehicle exactly, as the paper assumes ("each control agent is able to measure the relative
configurations of the neighbors"); noise, bias, dropout and the LOC estimator come later.
"""

from __future__ import annotations

import numpy as np

from uuvsim.agent.module import Sensed
from uuvsim.kinematics import displacement


class PerfectSensors:
    """Own pose and relative configurations of the others, without error (formation units)."""

    def read(self, i: int, poses: np.ndarray, present: list[int]) -> Sensed:
        """What vehicle ``i`` (0-based) senses; ``present`` lists the 0-based vehicles in the water.

        Returns relative configurations keyed by 1-based vehicle index.
        """
        own = poses[i]
        rel = {j + 1: displacement(poses[j], own) for j in present if j != i}
        return Sensed(pose=own.copy(), relative=rel)
