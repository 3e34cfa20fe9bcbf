"""A scenario's fleet on the MuJoCo plant, each glider with its LOWCTRL.

:func:`build_mujoco` is what the mission loop calls when ``scenario.plant.kind == "mujoco"``.
Formation-unit poses become metres here through :class:`~uuvsim.units.FormationUnits`; the
gliders start at the top of the depth band, at rest relative to the water.
"""

from __future__ import annotations

from pathlib import Path

from controllers.lowctrl import GainsError, GliderLowctrl, load_gains
from uuvsim.errors import ScenarioError, UserError
from uuvsim.plant.bathymetry import Bathymetry
from uuvsim.plant.currents import CurrentField
from uuvsim.plant.mujoco import MODELS, Altimeter, MujocoPlant, VehicleSpec
from uuvsim.plant.ocean import Water
from uuvsim.plant.ocean_grid import load_ocean
from uuvsim.units import FormationUnits


def build_mujoco(scenario, units: FormationUnits):
    """The MuJoCo plant of ``scenario``, one LOWCTRL per vehicle, and LOWCTRL's sample time.

    Parameters
    ----------
    scenario : uuvsim.scenario.Scenario
        Validated scenario with ``plant.kind = "mujoco"``.
    units : FormationUnits
        The scenario's length unit and sample time.

    Returns
    -------
    plant : MujocoPlant
    lowctrl : list of GliderLowctrl
        In vehicle order.
    lowctrl_dt : float
        LOWCTRL sample time [s]; the sample time Ts is an integer multiple of it.

    Raises
    ------
    ScenarioError
        Ts is not a multiple of ``plant.lowctrl_dt_s``, or of ``plant.timestep_s``; a vehicle
        names an unknown model.
    """
    sc, p = scenario, scenario.plant
    _check_clock_and_models(sc, units)
    # file names are absolute once loaded (uuvsim.scenario.FILE_FIELDS)
    upper, _ = p.depth_band_m
    specs = []
    for v in sc.vehicles:
        x, y, heading = units.pose_to_si(v.initial)
        specs.append(VehicleSpec(v.name, v.model, float(x), float(y), float(heading), upper))
    current, water, bathymetry = _environment(sc, specs)
    plant = MujocoPlant(
        specs,
        current,
        timestep=p.timestep_s,
        seabed_depth=p.seabed_depth_m,
        seabed_slope=tuple(p.seabed_slope),
        water=water,
        bathymetry=bathymetry,
        altimeter=Altimeter(sc.sensors.altimeter_range_m, sc.sensors.altimeter_sigma_m, sc.seed),
    )
    gains = {}
    if p.gains is not None:
        shared = _checked_gains(Path(p.gains))
    lowctrl = []
    for i, v in enumerate(sc.vehicles):
        if p.gains is not None:
            g = shared
        else:
            g = gains.setdefault(v.model, _checked_gains(vehicle=v.model))
        lowctrl.append(
            GliderLowctrl(
                plant,
                i,
                units,
                gains=g,
                depth_band=tuple(p.depth_band_m),
                dt=p.lowctrl_dt_s,
                track=p.track,
                min_altitude=p.min_altitude_m,
            )
        )
    return plant, lowctrl, float(p.lowctrl_dt_s)


def _check_clock_and_models(sc, units: FormationUnits) -> None:
    """Ts a multiple of LOWCTRL's sample time, that a multiple of the physics step; known models."""
    p = sc.plant
    for field, whole, part, of in (
        (
            "plant.lowctrl_dt_s",
            units.sample_s,
            p.lowctrl_dt_s,
            f"the sample time {units.sample_s} s",
        ),
        (
            "plant.timestep_s",
            p.lowctrl_dt_s,
            p.timestep_s,
            f"plant.lowctrl_dt_s = {p.lowctrl_dt_s} s",
        ),
    ):
        ratio = whole / part
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ScenarioError(sc.source, field, f"expected a divisor of {of}, got {part}")
    for i, v in enumerate(sc.vehicles):
        if v.model not in MODELS:
            raise ScenarioError(
                sc.source,
                f"vehicles[{i}].model",
                f"one of {', '.join(sorted(MODELS))}, got {v.model!r}",
            )


def _checked_gains(path: Path | None = None, vehicle: str = "slocum"):
    """:func:`controllers.lowctrl.load_gains`, a bad file reported as the user's error."""
    try:
        return load_gains(path, vehicle)
    except GainsError as err:
        raise UserError(str(err)) from None


def _checked_bathymetry(sc, specs, origin) -> Bathymetry:
    """The ``[seabed]`` grid, under the plane and under every vehicle's start."""
    bathymetry = Bathymetry.from_config(sc.seabed, sc.source, origin)
    deepest = float(bathymetry.depth.max())
    if sc.plant.seabed_depth_m < deepest:
        raise ScenarioError(
            sc.source, "plant.seabed_depth_m", f"expected the plane beyond the grid below its "
            f"deepest point, {deepest:g} m; got {sc.plant.seabed_depth_m:g}",
        )  # fmt: skip
    for v in specs:
        over = bathymetry.covers(v.x, v.y)
        bed = float(bathymetry.depth_at(v.x, v.y)) if over else sc.plant.seabed_depth_m
        if bed <= v.depth:
            raise ScenarioError(
                sc.source, "seabed.file", f"{v.name} starts at {v.depth:g} m where the seabed "
                f"of {bathymetry.source} is {bed:.1f} m deep; expected it above the bottom",
            )  # fmt: skip
    return bathymetry


def _environment(sc, specs) -> tuple:
    """The scenario's current, water and seabed grid (files resolved, checked against the start).

    Gridded fields are read in the mission's frame: lat/lon projected about ``mission.origin``,
    datetimes counted from ``mission.start_time``.
    """
    origin, epoch = (sc.mission.origin.lat, sc.mission.origin.lon), sc.mission.epoch()
    current = None
    if sc.current is not None:
        current = CurrentField.from_config(sc.current, sc.source, origin=origin, epoch=epoch)
    water = None
    if sc.ocean is not None:
        ocean = load_ocean(sc.ocean, sc.source, origin, epoch)
        _check_ocean_covers(sc, ocean, specs)
        water = Water(ocean, sc.ocean.hull(), sc.ocean.ballast_depth_m)
    bathymetry = None if sc.seabed is None else _checked_bathymetry(sc, specs, origin)
    return current, water, bathymetry


def _check_ocean_covers(sc, ocean, specs) -> None:
    """A gridded ocean must hold the vehicles' starts and the mission's start time."""
    grid = getattr(ocean, "grid", None)
    if grid is None:
        return
    outside = [v.name for v in specs if not grid.covers(v.x, v.y)]
    if outside:
        raise ScenarioError(
            sc.source, "ocean.file", f"{outside[0]} starts outside the grid of {grid.path}; "
            f"expected every vehicle over it (check mission.origin and the file's coordinates)",
        )  # fmt: skip
    span = grid.time_span()
    if span is not None and not span[0] <= 0.0 <= span[1]:
        raise ScenarioError(
            sc.source, "mission.start_time", f"{sc.mission.start_time.isoformat()} is outside "
            f"the times of {grid.path} ({span[0]:+.0f} to {span[1]:+.0f} s from it); expected "
            f"the mission to start within them",
        )  # fmt: skip
