"""A scenario's fleet on the MuJoCo plant, each glider with its LOWCTRL.

:func:`build_mujoco` is what the mission loop calls when ``scenario.plant.kind == "mujoco"``.
Formation-unit poses become metres here through :class:`~uuvsim.units.FormationUnits`; the
gliders start at the top of the depth band, at rest relative to the water.
"""

from __future__ import annotations

from pathlib import Path

from controllers.lowctrl import GainsError, GliderLowctrl, load_gains
from uuvsim.errors import ScenarioError, UserError
from uuvsim.plant.currents import CurrentField
from uuvsim.plant.mujoco import MODELS, MujocoPlant, VehicleSpec
from uuvsim.plant.ocean import Ocean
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
    current = CurrentField.from_config(sc.current, sc.source) if sc.current else None
    upper, _ = p.depth_band_m
    specs = []
    for v in sc.vehicles:
        x, y, heading = units.pose_to_si(v.initial)
        specs.append(VehicleSpec(v.name, v.model, float(x), float(y), float(heading), upper))
    ocean, origin = None, sc.mission.origin
    if sc.ocean is not None:
        ocean = Ocean.from_config(sc.ocean, sc.source, origin.lat, origin.lon)
    plant = MujocoPlant(
        specs,
        current,
        timestep=p.timestep_s,
        seabed_depth=p.seabed_depth_m,
        seabed_slope=tuple(p.seabed_slope),
        ocean=ocean,
        hull=None if sc.ocean is None else sc.ocean.hull(),
        ballast_depth=None if sc.ocean is None else sc.ocean.ballast_depth_m,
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
