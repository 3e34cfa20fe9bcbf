"""Scenarios: TOML files validated on load into typed settings.

A scenario names the fleet, the formation shape, the mission of the virtual vehicle V0, the
ND-MPC settings (the paper's Table 1), the LAN, the faults and the plant. Numbers may be written
as expressions of ``pi`` (``"pi/3"``, ``"2*pi/9"``), as in the paper.

Every problem is reported as a :class:`~uuvsim.errors.ScenarioError` naming the file, the dotted
field and what was expected.

Examples
--------
>>> sc = load_scenario(scenario_path("paper_sect5"), overrides=["faults.f1.enabled=false"])
>>> sc.faults["f1"].enabled
False
"""

from __future__ import annotations

import math
import tomllib
from datetime import UTC, datetime
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    AwareDatetime,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    model_validator,
)

from uuvsim.errors import ScenarioError, UserError
from uuvsim.expressions import parse_number
from uuvsim.formation import FormationTree, Slot
from uuvsim.patterns import PatternError, expand_scenario_data, safety_distance_of
from uuvsim.plant.bathymetry import SeabedConfig
from uuvsim.plant.currents import CurrentConfig
from uuvsim.plant.ocean import OceanConfig
from uuvsim.resources import data_dir, vehicle_models

DEFAULT_SCENARIO = "paper_sect5"

Number = Annotated[float, BeforeValidator(parse_number)]
Pose = Annotated[tuple[Number, Number, Number], Field(description="x, y, theta")]


class _Section(BaseModel):
    # allow_inf_nan=False: a NaN or infinity anywhere in a scenario is an input error at load
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class V0Path(_Section):
    """The virtual vehicle V0: a unicycle whose path the main leader tracks."""

    start: Pose
    speed: Number = Field(gt=0, description="normalised surge per sample")
    path: Literal["s_curve", "line"] = Field(
        "s_curve", description="an S (heading swings +amplitude, then -amplitude) or a line"
    )
    amplitude: Number = Field(0.0, description="heading swing of the S, rad")
    period: int = Field(121, gt=0, description="samples for one full S")
    pace: Literal["fixed", "formation"] = Field(
        "fixed", description="fixed schedule (the paper's) or slowed while the fleet lags"
    )
    wait_lag: Number = Field(
        1.0, gt=0, description="paced: the fleet's lag (formation units) at which V0 is slowest"
    )
    slowest: Number = Field(
        0.5, ge=0, le=1, description="paced: V0's slowest speed, as a fraction of its nominal one"
    )


class GeoOrigin(_Section):
    """Where on Earth the local frame's origin (x east, y north, metres) lies (WGS 84)."""

    lat: Number = Field(36.8, ge=-90, le=90, description="latitude, degrees north")
    lon: Number = Field(-121.9, ge=-180, le=180, description="longitude, degrees east")


class Mission(_Section):
    """Length of the run, the conversion of formation units to SI, and where and when it flies."""

    samples: int = Field(gt=0, description="formation samples of the run")
    sample_time: Number = Field(1.0, gt=0, description="Ts, seconds per sample")
    length_unit: Number = Field(1.0, gt=0, description="metres per formation unit")
    v0: V0Path = Field(description="the virtual leader's path")
    origin: GeoOrigin = Field(
        default_factory=GeoOrigin,
        description="latitude and longitude of x = y = 0 (default: Monterey Bay)",
    )
    start_time: AwareDatetime = Field(
        datetime(2025, 6, 1, tzinfo=UTC),
        description='UTC date and time of sample 0, ISO 8601 (e.g. "2025-06-01T00:00:00Z")',
    )

    def epoch(self) -> datetime:
        """The start time as a naive UTC datetime (what gridded files' times count from)."""
        return self.start_time.astimezone(UTC).replace(tzinfo=None)


class SlotSpec(_Section):
    """A slot of the formation tree."""

    id: int = Field(gt=0, description="slot number; slot 1 is usually the main leader's")
    parent: int = Field(ge=0, description="parent slot; 0 is the virtual vehicle V0")
    offset: tuple[Number, Number] | tuple[Number, Number, Number] = Field(
        description="x (ahead), y (left)[, theta] in the parent's frame, formation units"
    )


class Formation(_Section):
    """The formation shape."""

    tolerance: Number = Field(0.1, gt=0, description="settling tolerance, formation units")
    slots: list[SlotSpec] = Field(
        min_length=1, description="the tree; or formation.pattern (uuvsim/patterns.py)"
    )

    def tree(self) -> FormationTree:
        """The slots as a :class:`~uuvsim.formation.FormationTree`."""
        return FormationTree(
            Slot(s.id, s.parent, tuple(s.offset) + (0.0,) * (3 - len(s.offset))) for s in self.slots
        )


class Vehicle(_Section):
    """One vehicle of the fleet; its position in the list is its sequence number."""

    name: str = Field(min_length=1, description="shown in logs and figures")
    initial: Pose = Field(description="x, y, theta at k = 0, formation units and rad")
    slot: int | None = Field(None, gt=0, description="initial slot; default: its sequence number")
    model: str = Field("slocum", description="vehicle model, a folder of models/")
    depth_m: Number | None = Field(None, ge=0, description="cruise depth; default the plant's")


class MPC(_Section):
    """FORMCTRL's ND-MPC settings: the paper's Table 1 and the solver."""

    horizon: int = Field(gt=0, description="p, prediction horizon in samples")
    v_min: Number = Field(description="slowest surge per sample (1a), normalised")
    v_max: Number = Field(description="fastest surge per sample (1a), normalised")
    s_min: Number = Field(0.0, description="sway bounds (1a); 0 for vehicles without sway")
    s_max: Number = Field(0.0, description="upper sway bound (1a)")
    w_max: Number = Field(gt=0, description="largest heading change per sample (1a), rad")
    dv_max: Number = Field(gt=0, description="largest change of v per sample (1b)")
    dv_brake: Number | None = Field(
        None, gt=0, description="largest decrease of v per sample, if below dv_max (a glider)"
    )
    ds_max: Number = Field(0.0, ge=0, description="largest change of s per sample (1b)")
    dw_max: Number = Field(gt=0, description="largest change of w per sample (1b), rad")
    rho_x: Number = Field(ge=0, description="weight of the along-track error (18)")
    rho_y: Number = Field(ge=0, description="weight of the cross-track error (18)")
    rho_theta: Number = Field(ge=0, description="weight of the heading error (18)")
    mu: Number = Field(ge=0, description="weight of the controls in (19)")
    effort: Literal["absolute", "slot"] = Field(
        "slot",
        description="mu weighs the controls themselves ((19) as printed: absolute) or their "
        "departure from the control that holds the slot (slot)",
    )
    sigma: Number = Field(ge=0, description="weight of the control increments in (19)")
    eta: Number = Field(ge=0, description="weight of keeping the broadcast plan in (19)")
    collision_distance: Number = Field(gt=0, description="d, minimum separation")
    stability: Literal["soft", "hard", "off"] = Field(
        "hard", description="(20)-(21): where feasible, as an exact penalty, or left out"
    )
    stability_penalty: Number = Field(1e3, gt=0, description="the penalty's weight (soft)")
    neighbours: int = Field(4, ge=0, description="nearest vehicles in the collision constraint")
    solver: Literal["ipopt", "sqp"] = Field(
        "sqp", description="compiled SQP with an IPOPT rescue, or IPOPT alone (the reference)"
    )
    max_iter: int = Field(100, gt=0, description="solver iterations per solve")
    collision: Literal["reachable", "paper"] = Field(
        "reachable",
        description="the first move keeps 1.02 d + collision_margin from where each neighbour "
        "can be (reachable), or d + sqrt(2) max speed from where it is ((22) as printed: paper)",
    )
    collision_margin: Number = Field(
        0.0, ge=0, description="distance kept beyond d for the plant's and the navigation's error"
    )
    clearance_penalty: Number | None = Field(
        None,
        gt=0,
        description="weight of the clearance kept beyond the first move, softly; default 1e4 "
        "(reachable) or 1e2 (paper)",
    )

    @model_validator(mode="after")
    def _limits_ordered(self):
        if self.v_min > self.v_max:
            raise ValueError(f"expected v_min <= v_max, got {self.v_min} > {self.v_max}")
        if self.s_min > self.s_max:
            raise ValueError(f"expected s_min <= s_max, got {self.s_min} > {self.s_max}")
        return self


class LAN(_Section):
    """LANCOM: the local network between agents.

    ``kind = "ideal"`` delivers every message ``delay_samples`` later. ``kind = "acoustic"`` models
    an acoustic modem: TDMA slots of Ts/N per vehicle, transmission time from the message size and
    the bit rate, propagation at the speed of sound, loss growing with range, and the slot as the
    bandwidth budget; the delay in samples follows from that (at least one).
    """

    kind: Literal["ideal", "acoustic"] = Field(
        "ideal", description="loss-free with a fixed delay, or an acoustic modem"
    )
    delay_samples: int = Field(1, ge=1, description="tau of the ideal LAN, samples")
    bytes_per_float: int = Field(4, gt=0, description="message encoding, for the byte count")
    # Acoustic modem: defaults are the WHOI Micro-Modem's PSK rate 5 (5400 bit/s).
    bit_rate_bps: Number = Field(5400.0, gt=0, description="acoustic modem's bit rate")
    packet_overhead_s: Number = Field(0.25, ge=0, description="preamble and guard per packet")
    sound_speed_m_s: Number = Field(1500.0, gt=0, description="for the propagation delay")
    loss_probability: Number = Field(0.0, ge=0, le=1, description="loss at zero range")
    loss_range_m: Number = Field(3000.0, gt=0, description="range at which loss is certain")
    loss_exponent: Number = Field(2.0, gt=0, description="shape of the loss growth with range")
    seed_offset: int = Field(
        1, ge=0, description="added to the scenario seed for the channel's RNG"
    )


class Fault(_Section):
    """A fault injected into one vehicle."""

    kind: Literal["communication", "vehicle", "altimeter"] = Field(
        description="a silent modem, a failed low-level control (the vehicle stops), or an "
        "altimeter that finds no bottom (MuJoCo plant; nothing tells the agent)"
    )
    vehicle: str = Field(description="name of the faulty vehicle")
    start: int = Field(ge=0, description="first sample in fault")
    duration: int | None = Field(None, gt=0, description="samples; omit for the rest of the run")
    recoverable: bool = Field(True, description="false: the vehicle executes ESCAPE")
    enabled: bool = Field(True, description="false: the fault is not injected")


class Escape(_Section):
    """ESCAPE: how an unrecoverably faulty vehicle leaves the formation."""

    clear_distance: Number = Field(3.0, gt=0, description="formation units from every vehicle")
    speed: Number | None = Field(None, gt=0, description="normalised; default mpc.v_max")


class Plant(_Section):
    """Which plant the fleet flies in."""

    kind: Literal["kinematic", "mujoco"] = Field(
        "kinematic", description="eq. (2) exactly, or MuJoCo gliders under LOWCTRL"
    )
    cruise_depth_m: Number = Field(5.0, ge=0, description="depth of the formation")
    vertical_speed_m_s: Number = Field(0.5, gt=0, description="kinematic climb and dive rate")
    # MuJoCo plant only (uuvsim.plant.mujoco_fleet):
    timestep_s: Number = Field(0.05, gt=0, description="MuJoCo physics step")
    lowctrl_dt_s: Number = Field(0.5, gt=0, description="LOWCTRL sample time; divides Ts")
    depth_band_m: tuple[Number, Number] = Field(
        (10.0, 50.0), description="upper and lower depth of the gliders' dive cycle"
    )
    seabed_depth_m: Number = Field(
        200.0, gt=0, description="depth of the MuJoCo seabed under the mission's origin"
    )
    seabed_slope: tuple[Number, Number] = Field(
        (0.0, 0.0),
        description="change of the seabed's depth per metre east and north (negative: rising)",
    )
    min_altitude_m: Number = Field(
        0.0,
        ge=0,
        lt=100,
        description="altitude above the bottom at which a dive inflects, as the altimeter reads "
        "it (below sensors.altimeter_range_m); 0: LOWCTRL does not use the altimeter",
    )
    gains: str | None = Field(
        None, description="LOWCTRL gains file from 'uuvsim tune'; default the committed one"
    )
    track: Literal["heading", "course"] = Field(
        "heading", description="what LOWCTRL steers FORMCTRL's theta as: hull heading or course"
    )

    @model_validator(mode="after")
    def _band_ordered(self):
        upper, lower = self.depth_band_m
        if not 0 <= upper < lower < self.seabed_depth_m:
            raise ValueError(
                f"expected 0 <= depth_band_m[0] < depth_band_m[1] < seabed_depth_m, got "
                f"{list(self.depth_band_m)} and {self.seabed_depth_m}"
            )
        return self


class Sensors(_Section):
    """The vehicles' own sensors: noise (1 sigma), bias and dropout probability."""

    heading_sigma_deg: Number = Field(1.0, ge=0, description="AHRS heading noise")
    heading_bias_deg: Number = Field(0.0, description="AHRS heading bias")
    heading_dropout: Number = Field(0.0, ge=0, le=1, description="probability of no heading")
    depth_sigma_m: Number = Field(0.05, ge=0, description="pressure sensor's depth noise")
    range_sigma_m: Number = Field(0.3, ge=0, description="acoustic slant range to the leader")
    range_bias_m: Number = Field(0.0, description="acoustic range bias")
    range_dropout: Number = Field(0.05, ge=0, le=1, description="probability of no range")
    range_to: Literal["leader", "all"] = Field(
        "leader",
        description="ranges to the leader only (the paper), or one-way travel-time ranges to "
        "every vehicle heard",
    )
    gps_sigma_m: Number = Field(3.0, ge=0, description="GPS fix noise at the surface")
    gps_depth_m: Number = Field(0.5, gt=0, description="GPS fixes only shallower than this")
    water_track_sigma_m_s: Number = Field(
        0.0, ge=0, description="dead reckoning: speed-through-water noise, averaged over Ts"
    )
    turn_sigma_deg: Number = Field(
        0.0, ge=0, description="dead reckoning: noise of the gyro's turn over one sample"
    )
    altimeter_range_m: Number = Field(
        100.0, gt=0, le=1000, description="MuJoCo gliders' altimeter: farthest bottom it sees"
    )
    altimeter_sigma_m: Number = Field(
        0.0, ge=0, description="MuJoCo gliders' altimeter: range noise (a reading per tick)"
    )


class Localization(_Section):
    """LOC: which estimate the controllers see, and the A-EKF's settings (§4.1)."""

    filter: Literal["aekf", "ekf", "truth"] = Field(
        "truth", description="the A-EKF, a plain EKF, or the truth (the paper's assumption)"
    )
    l_eta: int = Field(10, ge=0, description="samples smoothing the process-noise gain (16)")
    l_v: int = Field(10, ge=0, description="samples smoothing each measurement variance (17)")
    process_sigma: Number = Field(
        0.02, gt=0, description="assumed movement noise per sample, formation units"
    )
    current_sigma_m_s: Number = Field(
        0.0, ge=0, description="unknown current the filter allows for, as a common drift"
    )
    current_from_fixes: bool = Field(
        False, description="estimate the depth-averaged current from GPS fixes at the surface"
    )
    assumed_range_sigma_m: Number | None = Field(None, gt=0, description="default: the sensor's")
    assumed_heading_sigma_deg: Number | None = Field(
        None, gt=0, description="default: the sensor's"
    )
    assumed_gps_sigma_m: Number | None = Field(None, gt=0, description="default: the sensor's")
    initial_sigma_m: Number = Field(3.0, gt=0, description="GPS fix before the dive")
    variance_floor: Number = Field(
        0.5, gt=0, le=1, description="adapted variances stay above this fraction of nominal"
    )
    guard_threshold: Number = Field(
        0.5, gt=0, description="divergence guard: |measured - desired| range, formation units"
    )
    guard_samples: int = Field(5, gt=0, description="samples the gap must last to surface")


class Surface(_Section):
    """SURFACE / EMERGE: the main leader's periodic climb for a GPS fix and the WAN."""

    emerge_interval: int | None = Field(None, gt=0, description="samples between emersions")
    surface_samples: int = Field(2, ge=1, description="samples spent at the surface")


class Task(_Section):
    """A TASK change the Supervisor sends over the WAN (takes effect once received)."""

    at: int = Field(ge=0, description="sample at which the operator issues it")
    v0_speed: Number | None = Field(None, gt=0, description="new speed of V0")
    formation_scale: Number | None = Field(None, gt=0, description="scale of every slot offset")


class Reward(_Section):
    """The reward of the dm_control environment (uuvsim.envs): a cost per step, negated."""

    formation_error: Number = Field(
        1.0, ge=0, description="per formation unit a controlled vehicle is off its slot"
    )
    collision: Number = Field(
        100.0, ge=0, description="per controlled vehicle inside the collision distance (3-D)"
    )
    effort: Number = Field(
        0.1, ge=0, description="per unit of squared action change, each entry over its range"
    )


class Metadata(_Section):
    """Who made a run and how it may be used: the log's ACDD attributes (output.log_metadata)."""

    title: str = Field("", description="the log's title; default 'uuvsim run of NAME'")
    summary: str = Field("", description="a paragraph on the data; default from the scenario")
    keywords: list[str] = Field(
        [
            "EARTH SCIENCE > OCEANS > OCEAN CIRCULATION",
            "underwater glider",
            "formation control",
            "simulation",
        ],
        description="GCMD keywords and free words",
    )
    creator_name: str = Field("uuvsim user", description="who ran the simulation")
    creator_email: str = Field("", description="their address")
    creator_url: str = Field("", description="their web page")
    creator_type: Literal["person", "group", "institution", "position"] = Field("person")
    institution: str = Field("unknown", description="their institution")
    project: str = Field("uuvsim simulation", description="the project the run belongs to")
    naming_authority: str = Field("", description="reverse-DNS namespace of the id")
    license: str = Field("CC-BY-4.0", description="terms of use of the data")
    acknowledgement: str = Field("Simulated with uuvsim.", description="credits")
    metadata_link: str = Field("", description="where more is said")
    sea_name: str = Field(
        "",
        description="NCEI sea name of the area, for the glider DAC (Coastal Waters of California)",
    )
    wmo_id: str = Field("", description="the gliders' WMO id, for the glider DAC")


class Scenario(_Section):
    """A whole scenario, validated."""

    name: str = Field(description="the scenario's name, in logs and outputs")
    description: str = Field("", description="one line on what it is")
    seed: int = Field(0, ge=0, description="seeds every random draw of the run")
    mission: Mission
    formation: Formation
    vehicles: list[Vehicle] = Field(min_length=1)
    metadata: Metadata = Field(default_factory=Metadata)
    mpc: MPC
    lan: LAN = LAN()
    faults: dict[str, Fault] = {}
    escape: Escape = Escape()
    plant: Plant = Plant()
    sensors: Sensors = Sensors()
    localization: Localization = Localization()
    surface: Surface = Surface()
    tasks: list[Task] = []
    current: CurrentConfig | None = None
    ocean: OceanConfig | None = None
    seabed: SeabedConfig | None = None
    reward: Reward = Reward()
    allow: list[Literal["close_start", "close_slots", "fast_v0"]] = Field(
        [],
        description="checks to waive on purpose: vehicles starting closer than the collision "
        "distance, slots closer than the safety distance, a V0 faster than mpc.v_max",
    )
    source: str = Field("<memory>", exclude=True)

    @model_validator(mode="before")
    @classmethod
    def _expand_patterns(cls, data):
        # formation.pattern -> slots and [fleet] -> vehicles (uuvsim.patterns), before validation
        if not isinstance(data, dict):
            return data
        try:
            return expand_scenario_data(data, safety_distance_of(data.get("mpc") or {}))
        except PatternError as err:
            raise _FieldError(err.loc, err.message) from None

    @model_validator(mode="after")
    def _consistent(self):
        altimeter = [n for n, f in self.faults.items() if f.kind == "altimeter"]
        if altimeter and self.plant.kind != "mujoco":
            raise _FieldError(
                ("faults", altimeter[0], "kind"),
                'expected plant.kind = "mujoco" for an altimeter fault (none on the kinematic)',
            )
        if self.ocean is not None and self.plant.kind != "mujoco":
            raise _FieldError(
                ("ocean",), 'expected plant.kind = "mujoco": the kinematic plant has no buoyancy'
            )
        if self.plant.min_altitude_m >= self.sensors.altimeter_range_m:
            raise _FieldError(
                ("plant", "min_altitude_m"),
                f"expected less than sensors.altimeter_range_m = {self.sensors.altimeter_range_m}"
                f" (the altimeter sees no nearer bottom), got {self.plant.min_altitude_m}",
            )
        if self.seabed is not None and self.plant.kind != "mujoco":
            raise _FieldError(
                ("seabed",), 'expected plant.kind = "mujoco": the kinematic plant has no seabed'
            )
        try:
            self.formation.tree()
        except ValueError as err:
            raise _FieldError(("formation", "slots"), f"expected a rooted tree: {err}") from None
        slot_ids = {s.id for s in self.formation.slots}
        if len(slot_ids) != len(self.formation.slots):
            raise _FieldError(("formation", "slots"), "expected unique slot ids")
        names = [v.name for v in self.vehicles]
        if len(set(names)) != len(names):
            raise _FieldError(("vehicles",), f"expected unique vehicle names, got {names}")
        used, models = set(), vehicle_models()
        for i, v in enumerate(self.vehicles):
            if v.model not in models:  # on any plant: a kinematic run must not accept a typo
                raise _FieldError(
                    ("vehicles", i, "model"), f"one of {', '.join(models)}, got {v.model!r}"
                )
            slot = v.slot if v.slot is not None else i + 1
            if slot not in slot_ids:
                raise _FieldError(("vehicles", i, "slot"), f"expected one of the slots, got {slot}")
            if slot in used:
                raise _FieldError(("vehicles", i, "slot"), f"slot {slot} is already taken")
            used.add(slot)
        for fname, fault in self.faults.items():
            if fault.vehicle not in names:
                raise _FieldError(
                    ("faults", fname, "vehicle"),
                    f"expected one of {names}, got unknown vehicle {fault.vehicle!r}",
                )
        return self

    def warnings(self) -> list[str]:
        """What is valid but probably not meant: faults that start after the mission's end.

        Not errors, because shortening a mission with ``--set mission.samples=N`` is how one
        looks at its start; the commands print them.
        """
        return [
            f"faults.{name}.start: {f.start} is not before the mission's end (mission.samples = "
            f"{self.mission.samples}): the fault is never injected"
            for name, f in self.faults.items()
            if f.enabled and f.start >= self.mission.samples
        ]

    @model_validator(mode="after")
    def _flyable(self):
        # what a run would accept and then fly into the ground: waived with `allow` on purpose
        d = self.mpc.collision_distance
        if "close_start" not in self.allow:
            for i, j, gap in _close_pairs([v.initial[:2] for v in self.vehicles], d):
                raise _FieldError(
                    ("vehicles", j, "initial"),
                    f"expected at least the collision distance {d:g} from {self.vehicles[i].name}, "
                    f'got {gap:.3f} (allow = ["close_start"] to start so on purpose)',
                )
        if "close_slots" not in self.allow:
            safety = safety_distance_of(self.mpc.model_dump())
            poses = self.formation.tree().positions()
            ids = sorted(poses)
            for i, j, gap in _close_pairs([poses[s][:2] for s in ids], safety):
                index = [s.id for s in self.formation.slots].index(ids[j])
                raise _FieldError(
                    ("formation", "slots", index, "offset"),
                    f"expected slot {ids[j]} at least the safety distance {safety:.3f} of (22) "
                    f'from slot {ids[i]}, got {gap:.3f} (allow = ["close_slots"] to fly it '
                    "on purpose)",
                )
        if "fast_v0" not in self.allow and self.mission.v0.speed > self.mpc.v_max:
            raise _FieldError(
                ("mission", "v0", "speed"),
                f"expected at most mpc.v_max = {self.mpc.v_max:g}, which the vehicles can fly, "
                f'got {self.mission.v0.speed:g} (allow = ["fast_v0"] on purpose)',
            )
        return self

    @property
    def vehicle_names(self) -> list[str]:
        """Vehicle names in sequence order."""
        return [v.name for v in self.vehicles]

    def vehicle_index(self, name: str) -> int:
        """1-based sequence number of the vehicle called ``name``."""
        return self.vehicle_names.index(name) + 1

    def initial_assignment(self) -> dict[int, int | None]:
        """Slot -> vehicle index at the start (None for empty slots)."""
        out: dict[int, int | None] = {s.id: None for s in self.formation.slots}
        for i, v in enumerate(self.vehicles):
            out[v.slot if v.slot is not None else i + 1] = i + 1
        return out


def _close_pairs(points, limit: float):
    """(i, j, distance) of every pair of ``points`` closer than ``limit``, i < j."""
    for j in range(len(points)):
        for i in range(j):
            gap = math.dist(points[i], points[j])
            if gap < limit - 1e-9:
                yield i, j, gap


class _FieldError(ValueError):
    """A cross-field error that knows its location in the file."""

    def __init__(self, loc: tuple, message: str):
        super().__init__(message)
        self.loc = loc
        self.message = message


def _dotted(loc) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def _describe(error: dict) -> tuple[str, str]:
    """(field, expected) from one pydantic error."""
    loc = tuple(p for p in error["loc"] if not str(p).startswith("function-"))
    # pydantic lists the variants of a union in the location; they add nothing for a reader
    loc = tuple(p for p in loc if not (isinstance(p, str) and p.startswith("tuple[")))
    kind = error["type"]
    if kind == "missing":
        return _dotted(loc), "required field is missing"
    if kind == "extra_forbidden":
        return _dotted(loc), "unknown field"
    ctx_err = (error.get("ctx") or {}).get("error")
    if isinstance(ctx_err, _FieldError):
        return _dotted(ctx_err.loc), ctx_err.message
    msg = error["msg"].removeprefix("Value error, ")
    got = error.get("input")
    if kind not in ("value_error",) and not isinstance(got, dict | list):
        msg += f", got {got!r}"
    return _dotted(loc), msg


def _set_dotted(data: dict, key: str, value: Any, source: str) -> None:
    parts = key.split(".")
    node: Any = data
    for depth, part in enumerate(parts[:-1]):
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise ScenarioError(source, ".".join(parts[: depth + 1]), "no such list index")
            node = node[int(part)]
        elif isinstance(node, dict):
            node = node.setdefault(part, {})
        else:
            raise ScenarioError(source, ".".join(parts[: depth + 1]), "is not a table")
    last = parts[-1]
    if isinstance(node, list):
        if not last.isdigit() or int(last) >= len(node):
            raise ScenarioError(source, key, "no such list index")
        node[int(last)] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise ScenarioError(source, key, "is not a table")


def parse_override(text: str) -> tuple[str, Any]:
    """Split ``KEY=VALUE``; VALUE is read as a TOML value, or kept as a string."""
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise ScenarioError("--set", text, "expected KEY=VALUE with a dotted KEY")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return key.strip(), value


def scenario_from_dict(data: dict, source: str = "<memory>") -> Scenario:
    """Validate a scenario given as a dict (as read from TOML)."""
    try:
        return Scenario.model_validate({**data, "source": source})
    except ValidationError as err:
        field, expected = _describe(err.errors()[0])
        raise ScenarioError(source, field, expected) from None


def scenario_path(name_or_path: str | Path | None) -> Path:
    """Resolve a scenario argument: a file path, or the name of one in ``scenarios/``."""
    if name_or_path is None:
        name_or_path = DEFAULT_SCENARIO
    path = Path(name_or_path)
    if path.suffix != ".toml" and not path.exists():
        path = data_dir("scenarios") / f"{name_or_path}.toml"
    return path


def _merge(base: dict, over: dict) -> dict:
    """``over`` laid on ``base``: tables merge key by key, everything else is replaced."""
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


#: Scenario fields that name a file; a relative name is relative to the file that gives it.
FILE_FIELDS = ("current.file", "plant.gains", "ocean.profile", "ocean.file", "seabed.file")


def _anchor_files(data: dict, folder: Path) -> dict:
    """Make the relative file names in ``data`` (read from a file in ``folder``) absolute.

    Done as each file is read, so that a ``base`` file's gridded current is found beside the base
    file, and a scenario run from another working directory (or shipped to a campaign worker)
    still names the same files.
    """
    for dotted in FILE_FIELDS:
        section, key = dotted.split(".")
        table = data.get(section)
        if isinstance(table, dict) and isinstance(table.get(key), str):
            name = Path(table[key])
            if not name.is_absolute():
                table[key] = str((folder / name).resolve())
    return data


def _with_base(data: dict, path: Path, source: str, seen: tuple) -> dict:
    """Resolve ``base = "other.toml"``: this file's values laid over the base file's."""
    _anchor_files(data, path.parent)
    base = data.pop("base", None)
    if base is None:
        return data
    if not isinstance(base, str):
        raise ScenarioError(source, "base", f"expected a file name, got {base!r}")
    base_path = (path.parent / base).resolve()
    if base_path in seen:
        raise ScenarioError(source, "base", f"expected no cycle of base files, got {base}")
    try:
        base_data = tomllib.loads(base_path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ScenarioError(source, "base", f"base file {base_path} not found") from None
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(str(base_path), "", f"expected valid TOML: {err}") from None
    base_data = _with_base(base_data, base_path, str(base_path), seen + (base_path,))
    return _merge(_without_replaced(base_data, data), data)


#: Alternatives of which a file gives one: (table or None for the top level, one, the other).
ALTERNATIVES = (
    ("formation", ("slots",), ("pattern", "spacing")),
    (None, ("vehicles",), ("fleet",)),
)


def _without_replaced(base: dict, over: dict) -> dict:
    """``base`` without what ``over`` replaces by its alternative (``pattern`` for ``slots``...).

    So a scenario can base on one with explicit slots and give a pattern, or the other way round.
    """
    base = dict(base)
    for table, one, other in ALTERNATIVES:
        b = base.get(table) if table else base
        o = over.get(table) if table else over
        if not isinstance(b, dict) or not isinstance(o, dict):
            continue
        b = dict(b)
        for given, dropped in ((one, other), (other, one)):
            if any(k in o for k in given):
                for k in dropped:
                    b.pop(k, None)
        if table:
            base[table] = b
        else:
            base = b
    return base


def load_scenario(path: str | Path, overrides: list[str] = ()) -> Scenario:
    """Read, override and validate a scenario file.

    Parameters
    ----------
    path : str or Path
        The TOML file.
    overrides : list of str
        ``KEY=VALUE`` strings applied by dotted path before validation, as ``--set`` does.

    Raises
    ------
    ScenarioError
        If the file is not valid TOML or does not validate; the message names the file and field.
    """
    path = Path(path)
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UserError(f"{source}: scenario file not found") from None
    except (OSError, UnicodeDecodeError) as err:
        raise UserError(f"{source}: cannot read the scenario file: {err}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(source, "", f"expected valid TOML: {err}") from None
    data = _with_base(data, path, source, seen=(path.resolve(),))
    for item in overrides:
        key, value = parse_override(item)
        _set_dotted(data, key, value, f"{source} (--set {item})")
    suffix = f" (with --set {' '.join(overrides)})" if overrides else ""
    return scenario_from_dict(data, source + suffix)
