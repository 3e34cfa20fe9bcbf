"""Fields on a grid read from NetCDF: the reader the gridded current, ocean and seabed share.

An ocean model's output, a gridded current or a GEBCO-style bathymetry is a set of variables over
some of the coordinates time, depth and two horizontal ones: either ``x``/``y`` (metres east and
north of the mission's origin) or ``lat``/``lon`` (degrees, WGS 84; the plant's positions are
then projected about the mission's origin). :class:`GriddedField` reads them with xarray, checks
each variable's dimensions and units (a file in the wrong units is refused, naming the file and
the variable), and interpolates linearly, holding the edge values outside the grid.

Examples
--------
>>> import xarray as xr, numpy as np, tempfile, os
>>> path = os.path.join(tempfile.mkdtemp(), "t.nc")
>>> xr.Dataset({"temperature": (("z",), [15.0, 5.0], {"units": "degC"})},
...            coords={"z": ("z", [0.0, 100.0], {"units": "m"})}).to_netcdf(path)
>>> field = GriddedField(path, {"temperature": ("temperature", TEMPERATURE_UNITS)},
...                      GridNames(), "ocean", "mission.toml")
>>> field.at([0.0], [0.0], [50.0], 0.0)[:, 0].tolist()
[10.0]
"""

from __future__ import annotations

import copy
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from uuvsim.errors import ScenarioError

#: Accepted spellings of units (compared lower-case); a variable without units is taken as is.
METRES = {"m", "meter", "meters", "metre", "metres"}
SPEED_UNITS = {"m/s", "m s-1", "m s**-1", "m.s-1", "meter second-1", "meters/second"}
TEMPERATURE_UNITS = {
    "degc", "deg_c", "degree_c", "degrees_c", "deg c", "degree c", "degrees c", "celsius",
    "degree_celsius", "degrees_celsius", "degree celsius", "degrees celsius", "°c",
}  # fmt: skip
SALINITY_UNITS = {"1", "psu", "pss-78", "pss78", "0.001", "1e-3", "practical_salinity"}
LATITUDE_UNITS = {"degrees_north", "degree_north", "degree_n", "degrees_n", "degn"}
LONGITUDE_UNITS = {"degrees_east", "degree_east", "degree_e", "degrees_e", "dege"}
SECONDS = {"s", "sec", "second", "seconds"}


class HorizontalNames(BaseModel):
    """The names a NetCDF file gives its horizontal coordinates (fields of a scenario section)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    x: str = Field("x", description="the file's east coordinate, m")
    y: str = Field("y", description="the file's north coordinate, m")
    lat: str = Field("lat", description="the file's latitude coordinate (instead of y), degrees")
    lon: str = Field("lon", description="the file's longitude coordinate (instead of x), degrees")

    def grid_names(self) -> GridNames:
        """The names as the reader takes them (a horizontal grid's z and t: the defaults)."""
        return GridNames(self.x, self.y, self.lat, self.lon)


class GridCoordinates(HorizontalNames):
    """The names of a NetCDF file's coordinates, the vertical and time ones too."""

    z: str = Field("z", description="the file's depth coordinate, m")
    t: str = Field("t", description="the file's time coordinate, s or datetimes")
    z_positive: Literal["down", "up"] = Field("down", description="the sign of the file's z")

    def grid_names(self) -> GridNames:
        """The names as the reader takes them."""
        return GridNames(self.x, self.y, self.lat, self.lon, self.z, self.t, self.z_positive)


@dataclass(frozen=True)
class GridNames:
    """The file's names of the coordinates, and which way its vertical one points.

    ``x``/``y`` [m] or ``lat``/``lon`` [degrees] horizontally; ``z`` [m] positive down unless
    ``z_positive = "up"``; ``t`` [s, or datetimes counted from the first one].
    """

    x: str = "x"
    y: str = "y"
    lat: str = "lat"
    lon: str = "lon"
    z: str = "z"
    t: str = "t"
    z_positive: str = "down"


class GriddedField:
    """Variables of one NetCDF file on a common grid, interpolated linearly.

    Parameters
    ----------
    path : str or Path
        The NetCDF file.
    variables : dict
        ``{config_key: (name_in_file, accepted_units)}``; ``config_key`` is the scenario field
        that named the variable (for messages), ``accepted_units`` a set of lower-case spellings.
    names : GridNames
        The file's coordinate names.
    section : str
        The scenario section (``current``, ``ocean``, ``seabed``), for messages.
    source : str
        The scenario file, for messages.
    origin : (float, float)
        Latitude and longitude of the mission's x = y = 0, for a lat/lon grid.
    land : {"zero", "fill", "forbid"}
        What a NaN (land, below the bottom) becomes: 0 (still water), or the value above it in
        the same column and else the mean of its level (``"fill"``, for temperature and
        salinity); ``"forbid"`` refuses any NaN (a bathymetry).

    Attributes
    ----------
    axes : list of str
        Which of ``t``, ``z``, ``y``, ``x`` the variables vary along (``y``/``x`` also for a
        lat/lon grid), in that order.
    coords : list of ndarray
        The grid's coordinates along them (depth positive down, time in seconds, degrees for
        lat/lon).
    values : ndarray
        The variables on the grid, the last axis in the order of ``variables``.
    """

    def __init__(
        self, path, variables, names: GridNames, section: str, source: str,
        origin=(36.8, -121.9), land: str = "zero", epoch=None,
    ):  # fmt: skip
        self.path, self.section, self.source = Path(path), section, source
        self.origin = (float(origin[0]), float(origin[1]))
        self.epoch = None if epoch is None else np.datetime64(epoch, "ns")
        if not self.path.is_file():
            raise ScenarioError(source, f"{section}.file", f"NetCDF file not found: {self.path}")
        ds = open_netcdf(self.path, source, f"{section}.file")
        with ds:
            grids = [self._read(ds, key, var, units, names, land) for key, (var, units) in
                     variables.items()]  # fmt: skip
        self.values = np.stack([g[0] for g in grids], axis=-1)
        self.axes, self.coords = grids[0][1]
        for (_, (axes, _), _), key in zip(grids[1:], list(variables)[1:], strict=True):
            if axes != self.axes:
                raise ScenarioError(
                    source, f"{section}.{key}",
                    f"'{variables[key][0]}' in {self.path} is not on the grid of the first "
                    f"variable ({self.axes}); expected one grid for all",
                )  # fmt: skip
        self.latlon = grids[0][2]
        # a longitude axis of 0-360 degrees: the queries' longitudes are wrapped to it
        self.lon_360 = self.latlon and "x" in self.axes and self.coords[-1][-1] > 180.0
        self._interpolate()

    def _interpolate(self):
        if self.coords:
            from scipy.interpolate import RegularGridInterpolator

            self.lo = np.array([c[0] for c in self.coords])
            self.hi = np.array([c[-1] for c in self.coords])
            self.f = RegularGridInterpolator(
                self.coords, self.values, bounds_error=False, fill_value=None
            )

    def with_values(self, values) -> GriddedField:
        """Other variables on this field's grid (``values``: the grid's shape + one axis)."""
        other = copy.copy(self)
        other.values = np.asarray(values, float)
        other._interpolate()
        return other

    def time_span(self) -> tuple[float, float] | None:
        """First and last time of the grid [s, as :meth:`at` counts them]; None without time."""
        if "t" not in self.axes:
            return None
        t = self.coords[self.axes.index("t")]
        return float(t[0]), float(t[-1])

    def covers(self, x, y) -> bool:
        """Whether every point (x, y) [m] lies over the grid (True for a grid without x, y)."""
        if "x" not in self.axes and "y" not in self.axes:
            return True
        x, y = np.asarray(x, float), np.asarray(y, float)
        if self.latlon:
            from uuvsim.output.geo import to_lat_lon

            y, x = to_lat_lon(x, y, self.origin)
            x = np.mod(x, 360.0) if self.lon_360 else x
        inside = np.ones(np.broadcast(x, y).shape, bool)
        for axis, values in (("x", x), ("y", y)):
            if axis in self.axes:
                c = self.coords[self.axes.index(axis)]
                inside &= (c[0] <= values) & (values <= c[-1])
        return bool(inside.all())

    def _read(self, ds, key, var, units, names: GridNames, land):
        where = f"{self.section}.{key}"
        if var not in ds.variables:
            found = ", ".join(sorted(map(str, ds.data_vars))) or "none"
            raise ScenarioError(
                self.source, where, f"variable '{var}' not in {self.path} (found: {found})"
            )
        da = ds[var]
        _check_units(da, units, f"'{var}' in {self.path}", self.source, where)
        order = [(names.t, "t"), (names.z, "z"), (names.y, "y"), (names.lat, "y"),
                 (names.x, "x"), (names.lon, "x")]  # fmt: skip
        allowed = [name for name, _ in order]
        unknown = [d for d in da.dims if d not in allowed]
        latlon = [d for d in da.dims if d in (names.lat, names.lon)]
        metric = [d for d in da.dims if d in (names.x, names.y)]
        if unknown or (latlon and metric):
            raise ScenarioError(
                self.source, where,
                f"'{var}' in {self.path} has dimensions {list(da.dims)}; expected some of "
                f"{[names.t, names.z, names.y, names.x]} or of "
                f"{[names.t, names.z, names.lat, names.lon]} "
                f"(set {self.section}.x/y/lat/lon/z/t to the file's names)",
            )  # fmt: skip
        da = da.squeeze(drop=True)  # a single-point axis carries no variation
        present = [(name, axis) for name, axis in order if name in da.dims]
        for name, axis in present:
            _check_coordinate(da[name], axis, name in latlon, name, self.path, self.source,
                              f"{self.section}.{axis}")  # fmt: skip
        if names.z in da.dims:
            da = self._as_depth(da, names)
        da = da.sortby([name for name, _ in present]).transpose(*[name for name, _ in present])
        for name, axis in present:
            values = da[name].values
            if np.issubdtype(values.dtype, np.datetime64):
                values = (values - values[0]) / np.timedelta64(1, "s")
            if len(values) > 1 and not np.all(np.diff(np.asarray(values, float)) > 0):
                raise ScenarioError(
                    self.source, f"{self.section}.{axis}",
                    f"coordinate '{name}' of {self.path} repeats a value; expected distinct ones",
                )  # fmt: skip
        values = np.asarray(da.values, float)
        axes = [axis for _, axis in present]
        values = _fill_land(values, axes, land, f"'{var}' in {self.path}", self.source, where)
        coords = [_coordinate(da[name].values, self.epoch) for name, _ in present]
        return values, (axes, coords), bool(latlon)

    def _as_depth(self, da, names: GridNames):
        """``da`` with its vertical coordinate as depth, positive down (CF's ``positive``)."""
        z = da[names.z]
        up = names.z_positive == "up" or str(z.attrs.get("positive", "")).lower() == "up"
        if up:
            da = da.assign_coords({names.z: -z})
        shallowest = float(np.min(da[names.z].values))
        if shallowest < -0.5:  # heights above the sea: the sign is wrong
            raise ScenarioError(
                self.source, f"{self.section}.z", f"coordinate '{names.z}' of {self.path} "
                f"reaches {-shallowest:g} m above the sea; expected depths, positive down (or "
                f'{self.section}.z_positive = "up", or the CF attribute positive = "up")',
            )  # fmt: skip
        return da

    def at(self, x, y, depth, t):
        """The variables at points, shape ``(npoints, nvariables)``.

        Parameters
        ----------
        x, y : array_like
            Metres east and north of the origin.
        depth : array_like
            Metres, positive down.
        t : float or array_like
            Seconds since the ``epoch`` (the mission's start) for a grid of datetimes, else since
            the grid's first time or as the file counts them.
        """
        shape = np.broadcast(x, y, depth, t).shape
        count = int(np.prod(shape))
        if not self.coords:
            return np.broadcast_to(self.values.reshape(1, -1), (count, self.values.shape[-1]))
        x, y = (np.broadcast_to(np.asarray(a, float), shape) for a in (x, y))
        if self.latlon:
            from uuvsim.output.geo import to_lat_lon

            y, x = to_lat_lon(x, y, self.origin)
            if self.lon_360:
                x = np.mod(x, 360.0)
        vals = {"x": x, "y": y, "z": depth, "t": t}
        pts = np.stack([np.broadcast_to(np.asarray(vals[k], float), shape) for k in self.axes], -1)
        return self.f(np.clip(pts.reshape(-1, len(self.axes)), self.lo, self.hi))


def open_netcdf(path: Path, source: str, field: str):
    """``xarray.open_dataset(path)``, or a :class:`ScenarioError` on ``field`` naming the file."""
    import xarray as xr

    try:
        return xr.open_dataset(path)
    except Exception as err:  # xarray raises many types for a file it cannot read
        first = (str(err).splitlines() or [type(err).__name__])[0].rstrip(" [")
        raise ScenarioError(source, field, f"cannot read {path} as NetCDF: {first}") from err


def _check_units(da, accepted, what, source, field):
    units = da.attrs.get("units")
    if accepted is None or units is None:
        return
    if str(units).strip().lower() not in accepted:
        raise ScenarioError(
            source, field, f"{what} is in '{units}'; expected one of {sorted(accepted)}"
        )


def _check_coordinate(coord, axis, latlon, name, path, source, field):
    if np.issubdtype(coord.dtype, np.datetime64):
        return
    accepted = {"z": METRES, "t": SECONDS}.get(axis, METRES)
    if latlon:
        accepted = LATITUDE_UNITS if axis == "y" else LONGITUDE_UNITS
    _check_units(coord, accepted, f"coordinate '{name}' of {path}", source, field)
    values = np.asarray(coord.values, float)
    if values.size > 1 and not np.all(np.isfinite(values)):
        raise ScenarioError(source, field, f"coordinate '{name}' of {path} has NaNs")


def _coordinate(values, epoch=None):
    """A coordinate as floats: datetimes as seconds since ``epoch`` (else since the first)."""
    values = np.asarray(values)
    if np.issubdtype(values.dtype, np.datetime64):
        start = values[0] if epoch is None else epoch
        values = (values - start) / np.timedelta64(1, "s")
    return values.astype(float)


def _fill_land(values, axes, land, what, source, field):
    """NaN cells made usable: still water, or water like the nearest above / the level's mean."""
    if land == "zero":
        return np.nan_to_num(values)
    if not np.isnan(values).any():
        return values
    if land == "forbid":
        raise ScenarioError(source, field, f"{what} has NaNs; expected a value at every node")
    if "z" in axes:  # below the bottom: the deepest water above it in the column
        values = np.moveaxis(
            _fill_down(np.moveaxis(values, axes.index("z"), 0)), 0, axes.index("z")
        )
    level_axes = tuple(i for i, a in enumerate(axes) if a in ("x", "y"))
    if np.isnan(values).any() and level_axes:  # land columns: the level's mean water
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-land levels: refused below
            mean = np.nanmean(values, axis=level_axes, keepdims=True)
        values = np.where(np.isnan(values), mean, values)
    if np.isnan(values).any():
        raise ScenarioError(source, field, f"{what} has no water value at some level or time")
    return values


def _fill_down(values):
    """Each NaN along the first axis takes the last value above it (forward fill)."""
    out = values.copy()
    for k in range(1, out.shape[0]):
        out[k] = np.where(np.isnan(out[k]), out[k - 1], out[k])
    return out
