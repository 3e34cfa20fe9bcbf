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
    #: dead-reckoned movement through the water over the last sample, (forward, lateral, turn)
    movement: tuple[float, float, float] | None = None
    #: with ``range_to = "all"``: (vehicle, horizontal range) to every other vehicle
    ranges: tuple[tuple[int, float], ...] | None = None


class PerfectSensors:
    """Own pose and relative configurations of the others, without error (formation units)."""

    def relative(self, i: int, poses: np.ndarray, present: list[int]) -> dict[int, np.ndarray]:
        """d^{ji} of every other vehicle in the water, keyed by 1-based index (``i`` 0-based)."""
        others = [j for j in present if j != i]
        if not others:
            return {}
        d = displacement(poses[others], poses[i])
        return {j + 1: row for j, row in zip(others, d, strict=True)}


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
    sample_time_s : float
        Ts, over which a dead-reckoned movement is integrated.
    """

    def __init__(self, config, length_m: float, seed, sample_time_s: float = 1.0):
        self.c = config
        self.length_m = length_m
        self.sample_time_s = sample_time_s
        self.rng = np.random.default_rng(seed)
        # the dead reckoning draws from a stream of its own: the other sensors' noise stays as
        # it was for a given seed
        streams = np.random.SeedSequence(seed).spawn(2)
        self.track_rng = np.random.default_rng(streams[0])
        self.range_rng = np.random.default_rng(streams[1])

    def read(
        self,
        i: int,
        poses: np.ndarray,
        depths: np.ndarray,
        leader: int | None,
        water_track: np.ndarray | None = None,
        heard: set[int] | None = None,
    ) -> Readings:
        """Measurements of one vehicle.

        Parameters
        ----------
        i : int
            The vehicle (0-based).
        poses : ndarray (n, 3)
            True poses of the fleet, formation units.
        depths : ndarray (n,)
            True depths [m].
        leader : int or None
            The vehicle it ranges to (1-based; 0 or None: none).
        water_track : ndarray (3,), optional
            Its true movement through the water over the last sample, ``(forward [m],
            lateral [m], turn [rad])`` (:meth:`uuvsim.plant.base.Plant.water_track`); None or
            NaN: no dead reckoning yet.
        heard : set of int, optional
            With ``range_to = "all"``: the vehicles (1-based) whose modems transmit this
            sample, the ones it can range to; default all.

        Returns
        -------
        Readings
        """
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
            rng_h = self._horizontal_range(i, leader - 1, poses, depths, draws[2])
            if drop[1] < c.range_dropout:
                rng_h = float("nan")
        gps = None
        if depths[i] <= c.gps_depth_m:
            gps = (
                float(poses[i, 0] + c.gps_sigma_m * draws[3] / L),
                float(poses[i, 1] + c.gps_sigma_m * draws[4] / L),
            )
        return Readings(
            heading,
            depth,
            rng_h,
            leader or 0,
            gps,
            self._dead_reckoning(water_track),
            self._ranges_to_all(i, poses, depths, heard, leader, rng_h)
            if c.range_to == "all"
            else None,
        )

    def _ranges_to_all(self, i, poses, depths, heard, leader, leader_range):
        """One-way travel-time ranges to every other vehicle, made horizontal with the depths.

        Every broadcast of the TDMA cycle is timed on arrival (synchronised clocks), so each
        vehicle ranges to every vehicle it hears. Own noise stream: the other sensors draw as
        with ranges to the leader only.
        """
        c = self.c
        n = len(poses)
        draws = self.range_rng.standard_normal(n)
        drop = self.range_rng.random(n)
        out = []
        for j in range(n):
            if j == i or (heard is not None and j + 1 not in heard):
                continue
            if leader and j + 1 == leader:  # the range to the leader, as read() took it
                if np.isfinite(leader_range):
                    out.append((j + 1, leader_range))
                continue
            if drop[j] < c.range_dropout:
                continue
            out.append((j + 1, self._horizontal_range(i, j, poses, depths, draws[j])))
        return tuple(out)

    def _horizontal_range(self, i: int, j: int, poses, depths, draw: float) -> float:
        """The slant range from i to j, ``draw`` sigmas of noise, made horizontal with the depths.

        In formation units.
        """
        c, L = self.c, self.length_m
        horizontal = float(np.hypot(*(poses[j, :2] - poses[i, :2]))) * L
        dz = float(depths[j] - depths[i])
        slant = np.hypot(horizontal, dz) + c.range_bias_m + c.range_sigma_m * draw
        return float(np.sqrt(max(slant**2 - dz**2, 0.0))) / L

    def _dead_reckoning(self, water_track) -> tuple[float, float, float] | None:
        """The movement as the vehicle measures it: speed-through-water and AHRS noise."""
        if water_track is None or not np.all(np.isfinite(water_track)):
            return None
        c, L = self.c, self.length_m
        draws = self.track_rng.standard_normal(3)
        along = c.water_track_sigma_m_s * self.sample_time_s
        turn_sigma = np.radians(c.turn_sigma_deg)  # the gyro's turn, far finer than the AHRS's
        return (
            float((water_track[0] + along * draws[0]) / L),
            float((water_track[1] + along * draws[1]) / L),
            float(water_track[2] + turn_sigma * draws[2]),
        )
