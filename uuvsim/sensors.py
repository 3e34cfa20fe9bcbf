"""Sensors: how truth in the plant becomes what an agent knows of itself and its neighbours.

Two sets:

- :class:`PerfectSensors`: the own pose and the relative configuration of every other vehicle
  without error, as the paper assumes for FORMCTRL (``localization.filter = "truth"``).
- :class:`VehicleSensors`: what a glider really has: an AHRS heading, a depth sensor, the acoustic
  slant range to its leader made horizontal with both depths, and a GPS fix only at the surface,
  each with the noise, bias and dropout of the scenario's ``[sensors]`` section.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uuvsim.kinematics import displacement, wrap_angle


@dataclass
class Readings:
    """One vehicle's own measurements at one sample (lengths in formation units, NaN: dropout)."""

    heading: float
    depth_m: float
    range: float  # horizontal range to the leader
    leader: int  # 1-based, 0: none
    gps: tuple[float, float] | None


class PerfectSensors:
    """Own pose and relative configurations of the others, without error (formation units)."""

    def relative(self, i: int, poses: np.ndarray, present: list[int]) -> dict[int, np.ndarray]:
        """d^{ji} of every other vehicle in the water, keyed by 1-based index (``i`` 0-based)."""
        own = poses[i]
        return {j + 1: displacement(poses[j], own) for j in present if j != i}


class VehicleSensors:
    """AHRS, depth, acoustic range and surface GPS of one vehicle.

    Parameters
    ----------
    config : uuvsim.scenario.Sensors
        Noise (1 sigma), bias and dropout of each sensor.
    length_m : float
        Metres per formation unit.
    seed : int
        Seed of this vehicle's noise (one stream per vehicle, so results do not depend on the
        order in which vehicles are read).
    """

    def __init__(self, config, length_m: float, seed):
        self.c = config
        self.length_m = length_m
        self.rng = np.random.default_rng(seed)

    def read(self, i: int, poses: np.ndarray, depths: np.ndarray, leader: int | None) -> Readings:
        """Measurements of vehicle ``i`` (0-based) with ``leader`` (1-based; 0 or None: none)."""
        c, rng, L = self.c, self.rng, self.length_m
        draws = rng.standard_normal(5)
        drop = rng.random(2)
        heading = float(
            wrap_angle(
                poses[i, 2] + np.radians(c.heading_bias_deg + c.heading_sigma_deg * draws[0])
            )
        )
        if drop[0] < c.heading_dropout:
            heading = float("nan")
        depth = max(float(depths[i] + c.depth_sigma_m * draws[1]), 0.0)
        rng_h = float("nan")
        if leader:
            j = leader - 1
            horizontal = float(np.hypot(*(poses[j, :2] - poses[i, :2]))) * L
            dz = float(depths[j] - depths[i])
            slant = np.hypot(horizontal, dz) + c.range_bias_m + c.range_sigma_m * draws[2]
            # made horizontal with both depths (the leader's as it reported it)
            rng_h = float(np.sqrt(max(slant**2 - dz**2, 0.0))) / L
            if drop[1] < c.range_dropout:
                rng_h = float("nan")
        gps = None
        if depths[i] <= c.gps_depth_m:
            gps = (
                float(poses[i, 0] + c.gps_sigma_m * draws[3] / L),
                float(poses[i, 1] + c.gps_sigma_m * draws[4] / L),
            )
        return Readings(heading, depth, rng_h, leader or 0, gps)
