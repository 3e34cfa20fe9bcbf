"""Stratified water from an ocean model: temperature and salinity gridded in a NetCDF file.

The ``[ocean]`` section's ``file`` names a NetCDF of in-situ temperature [°C] and practical
salinity over depth and, optionally, x/y [m] or lat/lon [degrees] and time — the layout of an
ocean model's output (ROMS, HYCOM, Copernicus after selecting the variables). It is read by the
reader the gridded current uses (:mod:`uuvsim.plant.gridded`); cells below the bottom take the
water above them, land columns the mean of their level.

The file's temperature is in-situ, potential (what ROMS, HYCOM and Copernicus give) or
conservative (NEMO 4), as ``temperature_kind`` says. The density is computed once, on the file's
own grid, by TEOS-10 (``gsw``) at each node's pressure, and then interpolated linearly with the
in-situ temperature; between the grid's depths this is
within 0.01 kg/m³ of TEOS-10 applied to the interpolated temperature and salinity for the
shipped example (``tests/test_ocean_grid.py``). Sea pressure is that of the depth at the
mission's latitude, as for a cast.

The plant reads the water where each vehicle is once per stretch of held current (a few tenths
of a second of flight: a glider moves a few centimetres), in Python: a gridded ocean is not
flown by the compiled whole-sample flight, as a gridded current is not.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uuvsim.errors import ScenarioError
from uuvsim.plant.gridded import (
    SALINITY_UNITS,
    TEMPERATURE_UNITS,
    GriddedField,
    open_netcdf,
)
from uuvsim.plant.ocean import FULL_DEPTH_M, GRID_STEP_M, Ocean, OceanConfig


class GriddedOcean:
    """Temperature, salinity and TEOS-10 density over an ocean model's grid.

    Parameters
    ----------
    config : OceanConfig
        The ``[ocean]`` section, with ``file`` set (an absolute path once the scenario is loaded).
    source : str
        The scenario, for messages.
    origin : (float, float)
        Latitude and longitude of the mission's x = y = 0.
    epoch : datetime, optional
        The mission's start (UTC): the file's datetimes count from it (else from their first).
    """

    def __init__(self, config: OceanConfig, source: str, origin=(36.8, -121.9), epoch=None):
        import gsw

        c = config
        names = c.grid_names()
        variables = {
            "temperature_var": (c.temperature_var, TEMPERATURE_UNITS),
            "salinity_var": (c.salinity_var, SALINITY_UNITS),
        }
        self.source = str(c.file)
        self.grid = GriddedField(
            c.file, variables, names, "ocean", source, origin, land="fill", epoch=epoch
        )
        if "z" not in self.grid.axes:
            raise ScenarioError(
                source, "ocean.z", f"temperature and salinity in {c.file} have no depth "
                f"coordinate '{c.z}'; expected them over depth",
            )  # fmt: skip
        temp, salt = self.grid.values[..., 0], self.grid.values[..., 1]
        for key, values, lo, hi in (("temperature_var", temp, -2.5, 40), ("salinity_var", salt,
                                    0, 42)):  # fmt: skip
            if values.min() < lo or values.max() > hi:
                raise ScenarioError(
                    source, f"ocean.{key}", f"'{variables[key][0]}' in {c.file} spans "
                    f"{values.min():g} to {values.max():g}; expected {lo} to {hi}",
                )  # fmt: skip
        self.latitude, self.longitude = (float(a) for a in origin)
        depth = self._along("z")
        p_dbar = gsw.p_from_z(-depth, self.latitude)
        absolute = gsw.SA_from_SP(salt, p_dbar, self.longitude, self.latitude)
        if c.temperature_kind == "in-situ":
            conservative, in_situ = gsw.CT_from_t(absolute, temp, p_dbar), temp
        else:  # an ocean model's potential (ROMS, HYCOM, CMEMS) or conservative (NEMO 4) one
            conservative = (
                gsw.CT_from_pt(absolute, temp) if c.temperature_kind == "potential" else temp
            )
            in_situ = np.asarray(gsw.t_from_CT(absolute, conservative, p_dbar), float)
        rho = np.asarray(gsw.rho(absolute, conservative, p_dbar), float)
        self._density = self.grid.with_values(np.stack([rho, in_situ], axis=-1))
        self._in_situ = self.grid.with_values(np.stack([in_situ, salt], axis=-1))
        column = np.arange(0.0, FULL_DEPTH_M + GRID_STEP_M, GRID_STEP_M)
        self._pressure = (column, np.asarray(gsw.p_from_z(-column, self.latitude)) * 1.0e4)

    def _along(self, axis: str) -> np.ndarray:
        """The grid's coordinate ``axis`` broadcast to the shape of its values."""
        k = self.grid.axes.index(axis)
        shape = [1] * len(self.grid.axes)
        shape[k] = -1
        return np.broadcast_to(self.grid.coords[k].reshape(shape), self.grid.values.shape[:-1])

    def water(self, x, y, depth_m, t):
        """(density [kg/m³], temperature [°C], sea pressure [Pa]) at points (metres, seconds)."""
        shape = np.broadcast(x, y, depth_m, t).shape
        rho_t = self._density.at(x, y, depth_m, t)
        pressure = np.interp(np.broadcast_to(np.asarray(depth_m, float), shape), *self._pressure)
        return rho_t[:, 0].reshape(shape), rho_t[:, 1].reshape(shape), pressure

    def column(self, x: float = 0.0, y: float = 0.0, t: float = 0.0) -> Ocean:
        """The cast at (x, y) [m] at time t [s]: the file's depths with their T and S there.

        What a pilot ballasts for (``uuvsim ballast``) and what ``uuvsim glide`` flies in.
        """
        depths = self.grid.coords[self.grid.axes.index("z")]
        depths = depths[depths >= 0]
        values = self._in_situ.at(np.full(depths.shape, x), y, depths, t)
        if depths[0] > 0:  # the surface layer as the file's shallowest
            depths, values = np.r_[0.0, depths], np.vstack([values[:1], values])
        return Ocean(depths, values[:, 0], values[:, 1], self.latitude, self.longitude,
                     source=self.source)  # fmt: skip

    def tables(self) -> None:
        """None: the water varies in the horizontal and in time (no table by depth alone)."""
        return None


def load_ocean(config: OceanConfig, source: str, origin=(36.8, -121.9), epoch=None):
    """The water of a scenario's ``[ocean]``: a cast (:class:`Ocean`) or a :class:`GriddedOcean`."""
    if config.file is not None:
        return GriddedOcean(config, source, origin, epoch)
    return Ocean.from_config(config, source, *origin)


def ocean_from_file(path: str | Path, at: tuple[float, float] | None = None):
    """The cast in a file, for ``uuvsim glide``, ``yo`` and ``ballast --ocean``.

    A CSV cast; or an ocean NetCDF's column at its first time, at ``at`` (latitude, longitude)
    or, by default, the centre of a lat/lon grid (the origin of an x/y one). The variables and
    coordinates are found by their CF standard names or usual names (``thetao``, ``so``,
    ``depth``, ``latitude`` ...).
    """
    if Path(path).suffix.lower() not in (".nc", ".nc4", ".cdf"):
        return Ocean.from_csv(path)
    if not Path(path).is_file():
        raise ScenarioError(str(path), "file", "NetCDF file not found")
    with open_netcdf(Path(path), str(path), "file") as ds:
        names, centre = _guess_names(ds, str(path))
    origin = at if at is not None else centre or (36.8, -121.9)
    ocean = GriddedOcean(OceanConfig(file=str(path), **names), str(path), origin)
    if not ocean.grid.covers(0.0, 0.0):
        raise ScenarioError(
            str(path), "--at", f"{origin[0]:g},{origin[1]:g} is outside the grid; expected a "
            f"latitude and longitude over it",
        )  # fmt: skip
    return ocean.column()


#: CF standard names of an ocean model's temperature, and what kind of temperature each is
TEMPERATURES = {
    "sea_water_temperature": "in-situ",
    "sea_water_potential_temperature": "potential",
    "sea_water_conservative_temperature": "conservative",
}
SALINITIES = ("sea_water_practical_salinity", "sea_water_salinity")
USUAL = {  # names models give when the standard name is missing
    "temperature_var": ("temperature", "temp", "TEMP", "thetao", "votemper", "t"),
    "salinity_var": ("salinity", "salt", "SALT", "so", "vosaline", "s"),
    "z": ("z", "depth", "deptht", "lev", "level"),
    "t": ("t", "time", "time_counter", "ocean_time"),
    "lat": ("lat", "latitude", "nav_lat"),
    "lon": ("lon", "longitude", "nav_lon"),
}


def _guess_names(ds, source: str) -> tuple[dict, tuple[float, float] | None]:
    """The :class:`OceanConfig` names of a file's variables, and its lat/lon centre if any."""
    names, kinds = {}, {}
    for var in ds.data_vars:
        standard = str(ds[var].attrs.get("standard_name", ""))
        if standard in TEMPERATURES and "temperature_var" not in names:
            names["temperature_var"], kinds["temperature_kind"] = str(var), TEMPERATURES[standard]
        if standard in SALINITIES and "salinity_var" not in names:
            names["salinity_var"] = str(var)
    present = set(map(str, ds.variables))
    for key, usual in USUAL.items():
        if key not in names:
            found = next((n for n in usual if n in present), None)
            if found is not None:
                names[key] = found
    for key in ("temperature_var", "salinity_var"):
        if key not in names:
            found = ", ".join(map(str, ds.data_vars))
            raise ScenarioError(
                source, key, f"no {key.split('_')[0]} found (by standard name or the usual "
                f"names {', '.join(USUAL[key][:4])}); variables: {found}",
            )  # fmt: skip
    if names["temperature_var"] == "thetao" and not kinds:
        kinds["temperature_kind"] = "potential"  # CMIP/CMEMS: potential temperature
    centre = None
    if "lat" in names and "lon" in names:
        centre = tuple(
            float(np.mean([ds[names[k]].min(), ds[names[k]].max()])) for k in ("lat", "lon")
        )
    return {**names, **kinds}, centre
