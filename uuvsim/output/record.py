"""The run's record: per-sample truth, controls, slots, errors and fault states, and its NetCDF log.

The log follows CF-1.8 and ACDD-1.3: dimensions ``sample`` and ``vehicle`` (numbered from 1, as
``leader`` and ``range_to`` count), time in seconds since the mission's start, positions as
projection coordinates of the mission's grid mapping (``crs``) and as latitude and longitude,
``standard_name`` wherever CF has one, and ``coverage_content_type`` on every variable.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from uuvsim.agent.module import AgentStatus

FAULT_STATE_FLAGS = " ".join(s.name.lower() for s in AgentStatus)


def _info(long_name: str, units: str = "1") -> dict:
    """Attributes of a model result along ``sample`` (V0, filter consistency)."""
    return {"units": units, "long_name": long_name, "coverage_content_type": "modelResult"}


class FilterJournal:
    """Per sample and agent, the inputs of its LOC filter step (:class:`FilterInputs`).

    Kept in the log so that :func:`uuvsim.estimation.replay.replay_exact` re-runs every filter
    as it ran: which measurements arrived, the movements each prediction used and which of
    them were guesses, the guard's restarts, and whose estimate the fleet flew on.
    """

    STEP_FLAGS = "none step step_then_restart"
    GUESSED_MASKS = (1, 2)
    GUESSED_MEANINGS = "guessed_in_prior guessed_in_measured_prediction"

    def __init__(self, samples: int, n: int):
        self.step = np.zeros((samples, n), np.int8)
        self.received = np.zeros((samples, n, n), np.int8)
        self.guessed = np.zeros((samples, n, n), np.int8)
        self.u_prior = np.full((samples, n, n, 3), np.nan)
        self.u_measured = np.full((samples, n, n, 3), np.nan)
        self.main = np.zeros(samples, np.int32)

    def add(self, k: int, agent: int, inputs) -> None:
        """Store the inputs of agent ``agent``'s (0-based) filter step of sample ``k``."""
        self.step[k, agent] = 2 if inputs.restarted else 1
        for j in inputs.received:
            self.received[k, agent, j - 1] = 1
        for j in inputs.guessed:
            self.guessed[k, agent, j - 1] |= 1
        for j in inputs.measured_guessed:
            self.guessed[k, agent, j - 1] |= 2
        if inputs.u_prior is not None:
            self.u_prior[k, agent] = inputs.u_prior
        if inputs.u_measured is not None:
            self.u_measured[k, agent] = inputs.u_measured

    def variables(self, m: int, length_m: float) -> dict:
        """The journal's NetCDF variables, lengths in metres."""
        per = ("sample", "vehicle", "other")

        def aux(long_name, units="1", **extra):
            return {
                "units": units,
                "long_name": long_name,
                "coverage_content_type": "auxiliaryInformation",
                **extra,
            }

        out = {
            "loc_step": (
                ("sample", "vehicle"),
                self.step[:m],
                aux(
                    "LOC filter step of the vehicle's agent",
                    flag_values=np.arange(3, dtype=np.int8),
                    flag_meanings=self.STEP_FLAGS,
                ),
            ),
            "loc_received": (
                per,
                self.received[:m],
                aux("measurement of sample k-1 from other used by the vehicle's LOC filter"),
            ),
            "loc_guessed": (
                per,
                self.guessed[:m],
                aux(
                    "movement of other guessed by the vehicle's LOC filter",
                    flag_masks=np.array(self.GUESSED_MASKS, dtype=np.int8),
                    flag_meanings=self.GUESSED_MEANINGS,
                ),
            ),
            "loc_main": (
                "sample",
                self.main[:m],
                aux("vehicle whose LOC estimate is x_est, y_est, theta_est (0: none)"),
            ),
        }
        parts = (("forward", length_m, "m"), ("lateral", length_m, "m"), ("turn", 1.0, "rad"))
        for which, data, what in (
            ("prior", self.u_prior, "k-1 to k its broadcast prior was predicted with"),
            ("measured", self.u_measured, "k-2 to k-1 its prior of k-1 was predicted with"),
        ):
            for c, (name, scale, units) in enumerate(parts):
                out[f"loc_{which}_{name}"] = (
                    per,
                    data[:m, :, :, c] * scale,
                    aux(f"{name} movement of other from {what} by the vehicle's filter", units),
                )
        return out


@dataclass
class FleetSample:
    """One formation sample of the fleet, as :meth:`RunRecord.add` stores it.

    Per vehicle, in formation units: the true pose ``q`` (n, 3), the applied control ``u`` and
    FORMCTRL's ``setpoint`` (n, 3), the ``slot`` held (0: none), the ``leader`` followed
    (1-based, 0: V0, -1: none), the formation ``error``, the agent's ``fault_state``
    (:class:`~uuvsim.agent.module.AgentStatus`), the fault ``injected`` (0 none, 1
    communication, 2 vehicle), the true ``depth`` [m]; and the main leader's A-EKF prior
    ``estimate`` (n, 3) with the ``nees`` of its leader-follower offsets, of dimension
    ``nees_dim``, when LOC runs.
    """

    q: np.ndarray
    u: list
    setpoint: list
    slot: list
    leader: np.ndarray
    error: np.ndarray
    fault_state: list
    injected: list
    depth: np.ndarray | None = None
    estimate: np.ndarray | None = None
    nees: float = np.nan
    nees_dim: int = 0


@dataclass
class FunctionCounters:
    """What the paper's functions counted over a run, handed to the record as the run ends.

    Per agent (vehicle order): FORMCTRL's solver counters and solve times (``formctrl``,
    :class:`~uuvsim.agent.formctrl.FormctrlStats`), SURFACE's emersions, LOC's GPS fixes and
    divergence-guard firings (None without LOC); LANCOM's traffic (``lan``,
    :class:`~uuvsim.network.lan.LanStats`) and the channel's capacity [bytes per agent per
    sample, None: unlimited]; WANCOM's contacts and the TASK changes delivered (task id ->
    sample).
    """

    formctrl: list
    emersions: list[int]
    gps_fixes: list[int | None]
    guard_fired: list[int | None]
    lan: object
    lan_capacity: float | None
    wan_contacts: int = 0
    tasks_delivered: dict = field(default_factory=dict)


# yaw of the paper's convention: from east (the rest orientation), positive nose to port
_YAW = {"standard_name": "platform_yaw_fore_port"}
_POSITION = {"grid_mapping": "crs"}


class _Columns:
    """Attributes of the (sample, vehicle) variables, cut to the first ``samples`` samples."""

    def __init__(self, samples: int):
        self.m = samples

    def var(self, data, units, long_name, kind="physicalMeasurement", **extra):
        """A variable over (sample, vehicle) with CF units, long name and ACDD content type."""
        attrs = {"units": units, "long_name": long_name, "coverage_content_type": kind}
        return (("sample", "vehicle"), data[: self.m], {**attrs, **extra})

    def flags(self, data, long_name, meanings):
        """A flag variable: values 0, 1, ... named by the space-separated ``meanings``."""
        return self.var(
            data,
            "1",
            long_name,
            "auxiliaryInformation",
            flag_values=np.arange(len(meanings.split()), dtype=data.dtype),
            flag_meanings=meanings,
        )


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
        self.loc = None  # FilterJournal: what each agent's LOC filter took from the LAN
        self.counters: FunctionCounters | None = None  # set as the run ends
        self.bottom_strikes: list[tuple[int, int]] = []  # (sample, 0-based vehicle) of each
        # with an [ocean]: the density of the water at each vehicle and its hull volume [m^3]
        self.density: np.ndarray | None = None
        self.hull_volume: np.ndarray | None = None

    def add_water(self, k: int, density, hull_volume) -> None:
        """Store the water each vehicle was in at sample ``k`` (stratified ocean only)."""
        if self.density is None:
            shape = (self.capacity, len(self.names))
            self.density, self.hull_volume = np.full(shape, np.nan), np.full(shape, np.nan)
        self.density[k], self.hull_volume[k] = density, hull_volume

    def add_filter_inputs(self, k: int, steps: dict, main: int | None) -> None:
        """Store what the LOC filters took at ``k``.

        ``steps`` maps 0-based agents to their :class:`uuvsim.agent.loc.FilterInputs`; ``main``
        is the 0-based agent whose estimate is the logged one (None: none).
        """
        if self.loc is None:
            self.loc = FilterJournal(self.capacity, len(self.names))
        for agent, inputs in steps.items():
            self.loc.add(k, agent, inputs)
        self.loc.main[k] = 0 if main is None else main + 1

    def add(self, k: int, sample: FleetSample) -> None:
        """Store sample ``k``."""
        self.q[k], self.u[k], self.setpoint[k] = sample.q, sample.u, sample.setpoint
        self.slot[k], self.leader[k], self.error[k] = sample.slot, sample.leader, sample.error
        self.fault_state[k], self.injected[k] = sample.fault_state, sample.injected
        if sample.depth is not None:
            self.depth[k] = sample.depth
        if sample.estimate is not None:
            self.estimate[k] = sample.estimate
        self.nees[k], self.nees_dim[k] = sample.nees, sample.nees_dim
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

    def to_dataset(
        self,
        length_m: float,
        sample_s: float,
        attrs: dict,
        origin: tuple[float, float] = (36.8, -121.9),
        start: datetime | None = None,
    ):
        """The record as an ``xarray.Dataset`` in SI units, following CF-1.8.

        Parameters
        ----------
        length_m, sample_s : float
            Metres per formation unit and seconds per sample.
        attrs : dict
            Global attributes (ACDD); dicts and lists are stored as JSON.
        origin : (float, float)
            Latitude and longitude of x = y = 0 (:mod:`uuvsim.output.geo`).
        start : datetime, optional
            UTC time of sample 0 (default 2025-06-01T00:00:00Z).
        """
        import xarray as xr

        from uuvsim.output.geo import grid_mapping

        start = start or datetime(2025, 6, 1, tzinfo=UTC)
        col = _Columns(self.samples)
        extra = self._network_variables(length_m)
        data = {
            **self._position_variables(col, length_m),
            **self._control_variables(col, length_m, sample_s),
            **self._navigation_variables(col, length_m),
            "crs": ((), np.int32(0), grid_mapping(origin)),
            "vehicle_name": (
                "vehicle",
                np.array(self.names, dtype=object),
                {"long_name": "vehicle name", "coverage_content_type": "referenceInformation"},
            ),
            **extra,
            **self._water_variables(),
        }
        coords = self._coordinates(col, length_m, sample_s, origin, start, others=bool(extra))
        global_attrs = {
            "Conventions": "CF-1.8, ACDD-1.3",
            "length_unit_m": length_m,
            "sample_time_s": sample_s,
            "complete": int(self.samples == self.capacity),
            **{k: (json.dumps(v) if isinstance(v, dict | list) else v) for k, v in attrs.items()},
        }
        return xr.Dataset(data, coords=coords, attrs=global_attrs)

    def _position_variables(self, col: _Columns, length_m: float) -> dict:
        """Where each vehicle was and where it headed."""
        m = self.samples
        # heading as compass people read it: degrees clockwise from north
        compass = np.mod(90.0 - np.degrees(self.q[:m, :, 2]), 360.0)
        return {
            "x": col.var(
                self.q[..., 0] * length_m,
                "m",
                "true easting from the mission origin",
                standard_name="projection_x_coordinate",
                **_POSITION,
            ),
            "y": col.var(
                self.q[..., 1] * length_m,
                "m",
                "true northing from the mission origin",
                standard_name="projection_y_coordinate",
                **_POSITION,
            ),
            "theta": col.var(
                self.q[..., 2], "rad", "true heading, from east, counter-clockwise", **_YAW
            ),
            "heading": col.var(
                compass,
                "degree",
                "true heading, clockwise from north",
                standard_name="platform_orientation",
            ),
        }

    def _control_variables(self, col: _Columns, length_m: float, sample_s: float) -> dict:
        """What each vehicle applied and was told, its formation error, fault state and depth."""
        lin = length_m / sample_s
        return {
            "v": col.var(
                self.u[..., 0] * lin,
                "m s-1",
                "applied surge speed",
                standard_name="platform_speed_wrt_sea_water",
            ),
            "s": col.var(
                self.u[..., 1] * lin,
                "m s-1",
                "applied sway speed, positive to port",
                standard_name="platform_sway_rate_port",
            ),
            "w": col.var(
                self.u[..., 2] / sample_s,
                "rad s-1",
                "applied yaw rate, positive to port (counter-clockwise)",
                standard_name="platform_yaw_rate_fore_port",
            ),
            "v_setpoint": col.var(
                self.setpoint[..., 0] * lin,
                "m s-1",
                "FORMCTRL surge setpoint",
                "modelResult",
                standard_name="platform_speed_wrt_sea_water",
            ),
            "w_setpoint": col.var(
                self.setpoint[..., 2] / sample_s,
                "rad s-1",
                "FORMCTRL yaw-rate setpoint, positive to port",
                "modelResult",
                standard_name="platform_yaw_rate_fore_port",
            ),
            "formation_error": col.var(
                self.error * length_m,
                "m",
                "distance from the desired position relative to the leader",
                "modelResult",
            ),
            "fault_state": col.flags(self.fault_state, "agent state", FAULT_STATE_FLAGS),
            "fault_injected": col.flags(
                self.injected, "fault injected by the scenario", "none communication vehicle"
            ),
            "depth": col.var(
                self.depth,
                "m",
                "true depth",
                "coordinate",
                standard_name="depth",
                positive="down",
            ),
        }

    def _navigation_variables(self, col: _Columns, length_m: float) -> dict:
        """The main leader's A-EKF estimate and what each vehicle's sensors gave."""
        return {
            "x_est": col.var(
                self.estimate[..., 0] * length_m,
                "m",
                "A-EKF estimate of easting",
                "modelResult",
                **_POSITION,
            ),
            "y_est": col.var(
                self.estimate[..., 1] * length_m,
                "m",
                "A-EKF estimate of northing",
                "modelResult",
                **_POSITION,
            ),
            "theta_est": col.var(
                self.estimate[..., 2], "rad", "A-EKF estimate of heading", "modelResult", **_YAW
            ),
            "meas_heading": col.var(self.meas_heading, "rad", "AHRS heading measured", **_YAW),
            "meas_depth": col.var(
                self.meas_depth, "m", "depth measured", standard_name="depth", positive="down"
            ),
            "meas_range": col.var(
                self.meas_range * length_m, "m", "horizontal acoustic range to range_to"
            ),
            "meas_gps_x": col.var(
                self.meas_gps[..., 0] * length_m,
                "m",
                "GPS easting fix",
                **_POSITION,
            ),
            "meas_gps_y": col.var(
                self.meas_gps[..., 1] * length_m,
                "m",
                "GPS northing fix",
                **_POSITION,
            ),
            # the filter's motion input: the movement of k-1 -> k as dead-reckoned at k
            "dr_forward": col.var(
                self.meas_moved[..., 0] * length_m, "m", "dead-reckoned forward movement"
            ),
            "dr_lateral": col.var(
                self.meas_moved[..., 1] * length_m, "m", "dead-reckoned lateral movement"
            ),
            "dr_turn": col.var(self.meas_moved[..., 2], "rad", "dead-reckoned heading change"),
        }

    def _network_variables(self, length_m: float) -> dict:
        """Ranges to every vehicle and the LOC filters' journal, when the run kept them."""
        m = self.samples
        extra = {}
        if self.meas_range_all is not None:
            extra["meas_range_all"] = (
                ("sample", "vehicle", "other"),
                self.meas_range_all[:m] * length_m,
                {
                    "units": "m",
                    "long_name": "horizontal acoustic range from vehicle to other",
                    "coverage_content_type": "physicalMeasurement",
                },
            )
        if self.loc is not None:
            extra.update(self.loc.variables(m, length_m))
        return extra

    def _water_variables(self) -> dict:
        """The density and hull volume at each vehicle, when the run flew a stratified ocean."""
        m, extra = self.samples, {}
        if self.density is not None:
            per = ("sample", "vehicle")
            extra["density"] = (
                per,
                self.density[:m],
                {
                    "units": "kg m-3",
                    "standard_name": "sea_water_density",
                    "long_name": "in-situ density of the water at the vehicle (TEOS-10)",
                    "coverage_content_type": "modelResult",
                },
            )
            extra["hull_volume"] = (
                per,
                self.hull_volume[:m] * 1e3,
                {
                    "units": "l",
                    "long_name": "hull volume at zero pump, compressed and expanded by the water",
                    "coverage_content_type": "modelResult",
                },
            )
        return extra

    def _coordinates(self, col, length_m, sample_s, origin, start, others: bool) -> dict:
        """Sample, time, vehicle numbers, latitude and longitude, and the per-sample labels."""
        from uuvsim.output.geo import to_lat_lon

        m = self.samples
        sample = np.arange(m, dtype=np.int32)
        lat, lon = to_lat_lon(self.q[:m, :, 0] * length_m, self.q[:m, :, 1] * length_m, origin)
        return {
            # which slot, leader and ranged vehicle each sample belongs to: labels, not data
            "slot": col.var(
                self.slot, "1", "formation slot held (0: none)", "auxiliaryInformation"
            ),
            "leader": col.var(
                self.leader,
                "1",
                "vehicle followed (1-based; 0: virtual vehicle V0; -1: none)",
                "auxiliaryInformation",
            ),
            "range_to": col.var(
                self.range_to,
                "1",
                "vehicle ranged to (1-based; 0: none)",
                "auxiliaryInformation",
            ),
            "latitude": col.var(
                lat, "degrees_north", "true latitude", "coordinate", standard_name="latitude"
            ),
            "longitude": col.var(
                lon, "degrees_east", "true longitude", "coordinate", standard_name="longitude"
            ),
            "sample": (
                "sample",
                sample,
                {"long_name": "formation sample k", "coverage_content_type": "coordinate"},
            ),
            "nees": ("sample", self.nees[:m], _info("NEES of the leader-follower offsets")),
            "v0_x": ("sample", self.v0[:m, 0] * length_m, _info("V0 easting", "m")),
            "v0_y": ("sample", self.v0[:m, 1] * length_m, _info("V0 northing", "m")),
            "v0_theta": (
                "sample",
                self.v0[:m, 2],
                _info("V0 heading, from east, counter-clockwise", "rad"),
            ),
            "v0_delay": (
                "sample",
                self.v0_delay[:m] * sample_s,
                _info("how far V0 is behind its fixed schedule", "s"),
            ),
            "vehicle": (
                "vehicle",
                np.arange(1, len(self.names) + 1, dtype=np.int32),
                {
                    "long_name": "vehicle number (1-based)",
                    "coverage_content_type": "coordinate",
                },
            ),
            **(
                {
                    "other": (
                        "other",
                        np.arange(1, len(self.names) + 1, dtype=np.int32),
                        {"long_name": "vehicle number ranged to (1-based)"},
                    )
                }
                if others
                else {}
            ),
            "time": (
                "sample",
                sample * float(sample_s),
                {
                    "units": f"seconds since {start.astimezone(UTC):%Y-%m-%dT%H:%M:%SZ}",
                    "standard_name": "time",
                    "long_name": "time of the formation sample",
                    "calendar": "standard",
                    "axis": "T",
                    "coverage_content_type": "coordinate",
                },
            ),
        }

    def write_netcdf(self, path: Path, length_m: float, sample_s: float, attrs: dict, **where):
        """Write the log to ``path`` (through a temporary file, so a crash leaves no half file).

        ``where``: ``origin`` and ``start`` of :meth:`to_dataset`.
        """
        path = Path(path)
        tmp = path.with_suffix(path.suffix + ".part")
        ds = self.to_dataset(length_m, sample_s, attrs, **where)
        ds.to_netcdf(tmp, engine="netcdf4")
        tmp.replace(path)
