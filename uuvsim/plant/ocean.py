"""Stratified water: density, temperature and pressure by depth, from a CTD cast (TEOS-10).

A glider's buoyancy is set by the water it is in. :class:`Ocean` takes a cast (depth,
in-situ temperature, practical salinity) and computes, with the ``gsw`` implementation of
TEOS-10, the in-situ density and the sea pressure on a 1 m grid down the water column; the plant
reads the three by linear interpolation at each vehicle's depth, once per stretch of held
current (0.5 s, at the stretch's middle), in Python and in its compiled flight alike: in the
example cast's steepest gradient (0.042 kg/m³ per m) a glider climbing at 0.25 m/s meets water
within 0.003 kg/m³ of the held density at the stretch's ends, and its mean to second order.
Between the cast's depths temperature and salinity are linear; below the deepest they keep its
values, while pressure and density go on growing with depth (the table reaches 11 000 m). On the
grid the interpolated density is within 1e-4 kg/m³ of TEOS-10 at the same depth
(``tests/test_ocean.py``).

The hull compresses with pressure and expands with temperature (:class:`HullElasticity`), so
that the displaced volume is ``V0 (1 - eps p + alpha_T (T - T0)) + V_pump`` as in gliderflight's
buoyancy (which has no thermal term: ``alpha_T = 0`` by default).

Without an ocean the plant flies the constant-density, incompressible "tank" of the paper's runs.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import ConfigDict, Field, model_validator

from uuvsim.errors import UserError
from uuvsim.plant.gridded import GridCoordinates

GRID_STEP_M = 1.0  # m, spacing of the tabulated water column
FULL_DEPTH_M = 11000.0  # m, the table reaches the deepest ocean: pressure grows below any cast
COLUMNS = ("depth_m", "temperature_c", "salinity_psu")


@dataclass(frozen=True)
class HullElasticity:
    """How a glider's hull volume follows the water: ``V0 (1 - eps p + alpha_T (T - T0))``.

    Parameters
    ----------
    compressibility : float
        eps [1/Pa]; gliderflight's Slocum value 5e-10 takes about 95 cc off a 62 l hull at 300 m.
    thermal_expansion : float
        alpha_T [1/K], volumetric (an aluminium hull: about 7e-5); 0 as in gliderflight.
    reference_temperature : float
        T0 [°C], the temperature at which the hull displaces V0.
    """

    compressibility: float = 5e-10
    thermal_expansion: float = 0.0
    reference_temperature: float = 10.0

    def volume_factor(self, pressure_pa, temperature_c):
        """The hull's volume relative to V0 at sea pressure ``pressure_pa`` [Pa] and ``T`` [°C]."""
        return (
            1.0
            - self.compressibility * np.asarray(pressure_pa)
            + self.thermal_expansion * (np.asarray(temperature_c) - self.reference_temperature)
        )


class OceanConfig(GridCoordinates):
    """The ``[ocean]`` section: the water (a CTD cast or an ocean model's grid) and the hulls.

    The water is a CSV cast (``profile``), the three columns inline, or temperature and
    salinity gridded in a NetCDF ``file`` (:mod:`uuvsim.plant.ocean_grid`). Without the
    section the water is the constant-density tank.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    profile: str | None = Field(
        None,
        description="CSV file with columns depth_m, temperature_c, salinity_psu (a relative "
        "path is the scenario's)",
    )
    depth_m: list[float] | None = Field(None, description="the cast inline: depths, m down")
    temperature_c: list[float] | None = Field(None, description="in-situ temperature, °C")
    salinity_psu: list[float] | None = Field(None, description="practical salinity")
    file: str | None = Field(
        None,
        description="NetCDF of temperature and salinity over depth and x/y or lat/lon (and "
        "time), an ocean model's output (a relative path is the scenario's)",
    )
    temperature_var: str = Field("temperature", description="the temperature in file, °C")
    temperature_kind: Literal["in-situ", "potential", "conservative"] = Field(
        "in-situ", description="what the file's temperature is (an ocean model's: potential)"
    )
    salinity_var: str = Field("salinity", description="practical salinity in file")
    hull_compressibility: float = Field(5e-10, ge=0, le=1e-8, description="eps, 1/Pa")
    hull_thermal_expansion: float = Field(0.0, ge=0, le=1e-3, description="alpha_T, 1/K")
    hull_reference_temperature_c: float = Field(
        10.0, ge=-2.5, le=40, description="T0: the hull displaces V0 at it, °C"
    )
    ballast_depth_m: float | None = Field(
        None,
        ge=0,
        le=11000,
        description="trim every glider neutral at this depth of this water with the pump at "
        "zero (what a pilot ballasts for); none: neutral in 1025 kg/m3 at the surface",
    )

    @model_validator(mode="after")
    def _one_cast(self):
        inline = (self.depth_m, self.temperature_c, self.salinity_psu)
        given = [self.profile is not None, any(c is not None for c in inline)]
        given.append(self.file is not None)
        if sum(given) != 1 or (given[1] and any(c is None for c in inline)):
            raise ValueError(
                "expected one of: profile = CSV FILE; depth_m, temperature_c and salinity_psu; "
                "file = NETCDF FILE"
            )
        if given[1]:
            if len(self.depth_m) < 2:
                raise ValueError("depth_m: expected at least two depths")
            for name in ("temperature_c", "salinity_psu"):
                if len(getattr(self, name)) != len(self.depth_m):
                    raise ValueError(f"{name}: expected one value per depth of depth_m")
        return self

    def hull(self) -> HullElasticity:
        """The hulls' elasticity of this section."""
        return HullElasticity(
            self.hull_compressibility,
            self.hull_thermal_expansion,
            self.hull_reference_temperature_c,
        )


@dataclass(frozen=True)
class Water:
    """The water a MuJoCo fleet flies in, and how its hulls respond to it.

    Attributes
    ----------
    ocean : Ocean or GriddedOcean
        The water: a cast, or an ocean model's grid (:mod:`uuvsim.plant.ocean_grid`).
    hull : HullElasticity
        How the hulls compress and expand (default gliderflight's Slocum).
    ballast_depth : float or None
        Trim every hull neutral at this depth of the water (at its start) with the pump at zero;
        None: neutral in 1025 kg/m³ at the surface.
    """

    ocean: object
    hull: HullElasticity = HullElasticity()
    ballast_depth: float | None = None


def neutral_volume(ocean: Ocean, hull: HullElasticity, mass: float, depth: float) -> float:
    """The surface hull volume V0 [m³] that makes a glider of ``mass`` neutral at ``depth``."""
    factor = hull.volume_factor(ocean.pressure(depth), ocean.temperature(depth))
    return float(mass / (ocean.density(depth) * factor))


class Ocean:
    """The water column of a CTD cast, tabulated for the plant.

    Parameters
    ----------
    depth_m, temperature_c, salinity_psu : array_like
        The cast: depths [m, positive down, increasing], in-situ temperature [°C] and practical
        salinity at them.
    latitude, longitude : float
        Where the cast was taken (TEOS-10's absolute salinity and pressure depend on it).
    source : str
        The file the cast came from, for error messages.
    """

    def __init__(
        self, depth_m, temperature_c, salinity_psu, latitude=36.8, longitude=-121.9, source=""
    ):
        import gsw

        depth, temp, salt = (
            np.asarray(a, float).ravel() for a in (depth_m, temperature_c, salinity_psu)
        )
        where = f"{source}: " if source else ""
        if not (len(depth) == len(temp) == len(salt)) or len(depth) < 2:
            raise UserError(
                f"{where}ocean profile: expected at least two rows of {', '.join(COLUMNS)}"
            )
        for name, values in zip(COLUMNS, (depth, temp, salt), strict=True):
            if not np.all(np.isfinite(values)):
                raise UserError(f"{where}{name}: expected finite numbers")
        if depth[0] < 0 or np.any(np.diff(depth) <= 0):
            raise UserError(f"{where}depth_m: expected depths from 0 down, increasing")
        if np.any(salt < 0) or np.any(salt > 42):
            raise UserError(f"{where}salinity_psu: expected a practical salinity in 0-42")
        if np.any(temp < -2.5) or np.any(temp > 40):
            raise UserError(f"{where}temperature_c: expected -2.5 to 40 °C")
        self.source = source
        self.cast = (depth, temp, salt)
        grid = np.arange(0.0, max(depth[-1], FULL_DEPTH_M) + GRID_STEP_M, GRID_STEP_M)
        t_grid, s_grid = np.interp(grid, depth, temp), np.interp(grid, depth, salt)
        p_dbar = gsw.p_from_z(-grid, latitude)
        absolute = gsw.SA_from_SP(s_grid, p_dbar, longitude, latitude)
        conservative = gsw.CT_from_t(absolute, t_grid, p_dbar)
        self.depth_grid = grid
        self.density_grid = np.asarray(gsw.rho(absolute, conservative, p_dbar), float)
        self.temperature_grid = t_grid
        self.pressure_grid = np.asarray(p_dbar, float) * 1.0e4  # Pa, sea pressure

    @classmethod
    def from_csv(cls, path: str | Path, latitude=36.8, longitude=-121.9) -> Ocean:
        """A cast from a CSV file with the columns ``depth_m, temperature_c, salinity_psu``."""
        path = Path(path)
        try:
            with path.open(newline="") as f:
                rows = list(csv.DictReader(f))
        except OSError as err:
            raise UserError(f"{path}: cannot read the ocean profile ({err.strerror})") from None
        if not rows:
            raise UserError(f"{path}: expected a header {','.join(COLUMNS)} and rows below it")
        missing = [c for c in COLUMNS if c not in rows[0]]
        if missing:
            raise UserError(f"{path}: {missing[0]}: expected a column of that name")
        columns = [[], [], []]
        for row_number, row in enumerate(rows, start=2):  # the header is line 1
            for values, name in zip(columns, COLUMNS, strict=True):
                try:
                    values.append(float(row[name]))
                except (TypeError, ValueError):
                    got = row.get(name)
                    raise UserError(
                        f"{path}: {name}: expected a number on line {row_number}, got {got!r}"
                    ) from None
        return cls(*columns, latitude=latitude, longitude=longitude, source=str(path))

    @classmethod
    def from_config(cls, config: OceanConfig, source: str, latitude=36.8, longitude=-121.9):
        """The ocean of a scenario's ``[ocean]`` (``source``: the scenario, for messages)."""
        if config.profile is not None:
            return cls.from_csv(config.profile, latitude, longitude)
        cast = (config.depth_m, config.temperature_c, config.salinity_psu)
        return cls(*cast, latitude=latitude, longitude=longitude, source=f"{source}: ocean")

    def density(self, depth_m):
        """In-situ density [kg/m³] at ``depth_m`` (array or float)."""
        return np.interp(depth_m, self.depth_grid, self.density_grid)

    def temperature(self, depth_m):
        """In-situ temperature [°C] at ``depth_m``."""
        return np.interp(depth_m, self.depth_grid, self.temperature_grid)

    def pressure(self, depth_m):
        """Sea pressure [Pa] at ``depth_m`` (0 at the surface)."""
        return np.interp(depth_m, self.depth_grid, self.pressure_grid)

    def water(self, x, y, depth_m, t):
        """(density [kg/m³], temperature [°C], sea pressure [Pa]) at points; a cast: by depth."""
        return self.density(depth_m), self.temperature(depth_m), self.pressure(depth_m)

    def column(self, x: float = 0.0, y: float = 0.0, t: float = 0.0) -> Ocean:
        """The water column at (x, y) at time t: a cast is the same everywhere, always."""
        return self

    def tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(depth, density, temperature, pressure) on the grid, for compiled readers."""
        return self.depth_grid, self.density_grid, self.temperature_grid, self.pressure_grid


def ballast(ocean: Ocean, band: tuple[float, float], mass: float, volume0: float, hull) -> dict:
    """What a pilot trims for before a deployment: neutral buoyancy in ``ocean`` over ``band``.

    Parameters
    ----------
    ocean : Ocean
        The water the glider will fly in.
    band : (float, float)
        The depth band it will fly [m], upper and lower.
    mass : float
        The glider's mass [kg].
    volume0 : float
        Its hull volume at zero pump [m³] at the surface and the hull's reference temperature.
    hull : HullElasticity
        How the hull compresses and expands.

    Returns
    -------
    dict
        Per depth (the band's top, middle and bottom): the density, the hull volume [l], the
        pump volume that makes the glider neutral there [cc], and the trim mass to add [kg] to be
        neutral there at zero pump; ``trim_kg`` and ``neutral_pump_cc`` at the middle.
    """
    upper, lower = (float(b) for b in band)
    if not 0 <= upper < lower:
        raise UserError(f"depth band {band}: expected 0 <= upper < lower [m]")
    depths = np.array([upper, 0.5 * (upper + lower), lower])
    rho = ocean.density(depths)
    volume = volume0 * hull.volume_factor(ocean.pressure(depths), ocean.temperature(depths))
    neutral = mass / rho - volume  # m^3 of pump
    trim = rho * volume - mass
    rows = [
        {
            "depth_m": float(z),
            "density_kg_m3": float(r),
            "hull_volume_l": float(1e3 * v),
            "neutral_pump_cc": float(1e6 * n),
            "trim_kg": float(t),
        }
        for z, r, v, n, t in zip(depths, rho, volume, neutral, trim, strict=True)
    ]
    return {
        "band_m": [upper, lower],
        "trim_kg": rows[1]["trim_kg"],
        "neutral_pump_cc": rows[1]["neutral_pump_cc"],
        "depths": rows,
    }
