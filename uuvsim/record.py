"""The run's record: per-sample truth, controls, slots, errors and fault states, and its NetCDF log.

The log follows CF conventions where they apply (``standard_name``, ``units``, ``flag_values``),
with dimensions ``sample`` and ``vehicle`` and time in seconds.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from uuvsim.agent.module import AgentStatus

FAULT_STATE_FLAGS = " ".join(s.name.lower() for s in AgentStatus)


class RunRecord:
    """Arrays of a run, filled sample by sample (formation units inside, SI in the log)."""

    def __init__(self, names: list[str], samples: int):
        n = len(names)
        self.names = list(names)
        self.capacity = samples
        self.samples = 0
        shape = (samples, n)
        self.q = np.full((samples, n, 3), np.nan)
        self.u = np.full((samples, n, 3), np.nan)
        self.setpoint = np.full((samples, n, 3), np.nan)
        self.slot = np.zeros(shape, dtype=np.int32)
        self.leader = np.full(shape, -1, dtype=np.int32)
        self.error = np.full(shape, np.nan)
        self.fault_state = np.zeros(shape, dtype=np.int8)
        self.injected = np.zeros(shape, dtype=np.int8)  # 0 none, 1 communication, 2 vehicle
        self.depth = np.full(shape, np.nan)  # m, positive down
        self.estimate = np.full((samples, n, 3), np.nan)  # main leader's A-EKF prior q_{k|k-1}
        # what the sensors gave (formation units; NaN: dropout or none), for re-running LOC offline
        self.meas_heading = np.full(shape, np.nan)
        self.meas_depth = np.full(shape, np.nan)
        self.meas_range = np.full(shape, np.nan)
        self.range_to = np.zeros(shape, dtype=np.int32)  # 1-based vehicle ranged to, 0: none
        self.meas_gps = np.full((samples, n, 2), np.nan)
        self.meas_moved = np.full((samples, n, 3), np.nan)  # dead reckoning of k-1 -> k
        self.meas_range_all = None  # (samples, n, n): ranges to every vehicle, when taken
        self.nees = np.full(samples, np.nan)  # NEES of the leader-follower offsets
        self.v0 = np.full((samples, 3), np.nan)  # V0 as the fleet flew it (paced or fixed)
        self.v0_delay = np.zeros(samples)  # samples V0 is behind its fixed schedule
        self.nees_dim = np.zeros(samples, dtype=np.int32)  # its dimension (3 per pair)

    def add(
        self,
        k: int,
        q,
        u,
        setpoint,
        slot,
        leader,
        error,
        fault_state,
        injected,
        depth=None,
        estimate=None,
        nees=np.nan,
        nees_dim=0,
    ) -> None:
        """Store sample ``k``."""
        self.q[k], self.u[k], self.setpoint[k] = q, u, setpoint
        self.slot[k], self.leader[k], self.error[k] = slot, leader, error
        self.fault_state[k], self.injected[k] = fault_state, injected
        if depth is not None:
            self.depth[k] = depth
        if estimate is not None:
            self.estimate[k] = estimate
        self.nees[k], self.nees_dim[k] = nees, nees_dim
        self.samples = k + 1

    def add_readings(self, k: int, readings) -> None:
        """Store what each vehicle's sensors gave at sample ``k``."""
        for i, r in enumerate(readings):
            self.meas_heading[k, i], self.meas_depth[k, i] = r.heading, r.depth_m
            self.meas_range[k, i], self.range_to[k, i] = r.range, r.leader
            if r.gps is not None:
                self.meas_gps[k, i] = r.gps
            if r.movement is not None:
                self.meas_moved[k, i] = r.movement
            if r.ranges is not None:
                if self.meas_range_all is None:
                    n = len(self.names)
                    self.meas_range_all = np.full((self.capacity, n, n), np.nan)
                for j, value in r.ranges:
                    self.meas_range_all[k, i, j - 1] = value

    def to_dataset(self, length_m: float, sample_s: float, attrs: dict):
        """The record as an ``xarray.Dataset`` in SI units."""
        import xarray as xr

        m = self.samples
        sample = np.arange(m)
        per = ("sample", "vehicle")
        lin = length_m / sample_s

        def var(data, units, long_name, **extra):
            return (per, data[:m], {"units": units, "long_name": long_name, **extra})

        extra = {}
        if self.meas_range_all is not None:
            extra["meas_range_all"] = (
                ("sample", "vehicle", "other"),
                self.meas_range_all[:m] * length_m,
                {"units": "m", "long_name": "horizontal acoustic range from vehicle to other"},
            )
        ds = xr.Dataset(
            {
                "x": var(
                    self.q[..., 0] * length_m, "m", "true easting", standard_name="platform_x"
                ),
                "y": var(
                    self.q[..., 1] * length_m, "m", "true northing", standard_name="platform_y"
                ),
                "theta": var(self.q[..., 2], "rad", "true heading, from east, counter-clockwise"),
                "v": var(self.u[..., 0] * lin, "m s-1", "applied surge speed"),
                "s": var(self.u[..., 1] * lin, "m s-1", "applied sway speed"),
                "w": var(self.u[..., 2] / sample_s, "rad s-1", "applied yaw rate"),
                "v_setpoint": var(self.setpoint[..., 0] * lin, "m s-1", "FORMCTRL surge setpoint"),
                "w_setpoint": var(
                    self.setpoint[..., 2] / sample_s, "rad s-1", "FORMCTRL yaw-rate setpoint"
                ),
                "slot": var(self.slot, "1", "formation slot held (0: none)"),
                "leader": var(
                    self.leader, "1", "vehicle followed (1-based; 0: virtual vehicle V0; -1: none)"
                ),
                "formation_error": var(
                    self.error * length_m,
                    "m",
                    "distance from the desired position relative to the leader",
                ),
                "fault_state": var(
                    self.fault_state,
                    "1",
                    "agent state",
                    flag_values=np.arange(len(AgentStatus), dtype=np.int8),
                    flag_meanings=FAULT_STATE_FLAGS,
                ),
                "fault_injected": var(
                    self.injected,
                    "1",
                    "fault injected by the scenario",
                    flag_values=np.array([0, 1, 2], dtype=np.int8),
                    flag_meanings="none communication vehicle",
                ),
                "depth": var(self.depth, "m", "true depth", positive="down"),
                "x_est": var(self.estimate[..., 0] * length_m, "m", "A-EKF estimate of easting"),
                "y_est": var(self.estimate[..., 1] * length_m, "m", "A-EKF estimate of northing"),
                "theta_est": var(self.estimate[..., 2], "rad", "A-EKF estimate of heading"),
                "meas_heading": var(self.meas_heading, "rad", "AHRS heading measured"),
                "meas_depth": var(self.meas_depth, "m", "depth measured", positive="down"),
                "meas_range": var(
                    self.meas_range * length_m, "m", "horizontal acoustic range to range_to"
                ),
                "range_to": var(self.range_to, "1", "vehicle ranged to (1-based; 0: none)"),
                "meas_gps_x": var(self.meas_gps[..., 0] * length_m, "m", "GPS easting fix"),
                "meas_gps_y": var(self.meas_gps[..., 1] * length_m, "m", "GPS northing fix"),
                # the filter's control input: the applied movement per sample, formation units
                "u_surge": var(self.u[..., 0], "1", "applied surge movement per sample"),
                "u_sway": var(self.u[..., 1], "1", "applied sway movement per sample"),
                "u_yaw": var(self.u[..., 2], "rad", "applied yaw per sample"),
                # the filter's motion input: the movement of k-1 -> k as dead-reckoned at k
                "dr_forward": var(
                    self.meas_moved[..., 0] * length_m, "m", "dead-reckoned forward movement"
                ),
                "dr_lateral": var(
                    self.meas_moved[..., 1] * length_m, "m", "dead-reckoned lateral movement"
                ),
                "dr_turn": var(self.meas_moved[..., 2], "rad", "dead-reckoned heading change"),
                **extra,
            },
            coords={
                "sample": ("sample", sample, {"long_name": "formation sample k"}),
                "nees": (
                    "sample",
                    self.nees[:m],
                    {"long_name": "NEES of the estimated leader-follower offsets", "units": "1"},
                ),
                "v0_x": ("sample", self.v0[:m, 0] * length_m, {"units": "m", "long_name": "V0 x"}),
                "v0_y": ("sample", self.v0[:m, 1] * length_m, {"units": "m", "long_name": "V0 y"}),
                "v0_theta": (
                    "sample",
                    self.v0[:m, 2],
                    {"units": "rad", "long_name": "V0 heading, from east, counter-clockwise"},
                ),
                "v0_delay": (
                    "sample",
                    self.v0_delay[:m] * sample_s,
                    {"units": "s", "long_name": "how far V0 is behind its fixed schedule"},
                ),
                "vehicle": ("vehicle", np.array(self.names, dtype=object)),
                **({"other": ("other", np.array(self.names, dtype=object))} if extra else {}),
                "time": ("sample", sample * sample_s, {"units": "s", "standard_name": "time"}),
            },
            attrs={
                "Conventions": "CF-1.10",
                "length_unit_m": length_m,
                "sample_time_s": sample_s,
                "complete": int(self.samples == self.capacity),
                **{
                    k: (json.dumps(v) if isinstance(v, dict | list) else v)
                    for k, v in attrs.items()
                },
            },
        )
        return ds

    def write_netcdf(self, path: Path, length_m: float, sample_s: float, attrs: dict) -> None:
        """Write the log to ``path`` (through a temporary file, so a crash leaves no half file)."""
        path = Path(path)
        tmp = path.with_suffix(path.suffix + ".part")
        self.to_dataset(length_m, sample_s, attrs).to_netcdf(tmp, engine="netcdf4")
        tmp.replace(path)
