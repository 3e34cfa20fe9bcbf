"""The shipped example ocean: an ocean-model grid and a sloping bathymetry, made here.

``scenarios/ocean_model.nc`` and ``scenarios/bathymetry_slope.nc`` are written by
:func:`write_example_ocean` (a test checks that the shipped files are what it writes). Both are
laid out as their real counterparts are: temperature and salinity over time, depth, latitude and
longitude with CF units, as an ocean model's output after selecting the variables; GEBCO's
``elevation`` [m, positive up] over ``lat``, ``lon``. They cover the paper's mission flown by
gliders (``paper_sect5_mujoco``) off Monterey Bay, the default mission origin.

The water is the cast of ``scenarios/ocean_profile.csv`` with its thermocline 6 m shallower at
the north edge than at the south (a front) and its surface layer 0.4 °C warmer after six hours.
The seabed rises to the north, 0.12 m per metre, from about 190 m at the grid's south-east
corner and 125 m under the mission's start to a flat 36 m from the mission's northern end on,
with a slight cross-slope and 3 m ripples.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

ORIGIN = (36.8, -121.9)  # the scenarios' default mission origin (lat, lon)
LAT = (36.7955, 36.8120)  # degrees north: y from about -500 to 1330 m
LON = (-121.9060, -121.8840)  # degrees east: x from about -535 to 1430 m
CAST = "ocean_profile.csv"


def bathymetry_depth(x, y):
    """The example seabed's depth [m] at x, y [m] east and north of the origin."""
    return np.maximum(150.0 - 0.12 * (y + 300.0) + 0.01 * x + 3.0 * np.sin(x / 80.0), 36.0)


def write_example_ocean(folder: str | Path) -> tuple[Path, Path]:
    """Write ``ocean_model.nc`` and ``bathymetry_slope.nc`` into ``folder``; return the paths.

    The cast is read from ``folder / ocean_profile.csv``.
    """
    import xarray as xr

    from uuvsim.output.geo import to_local
    from uuvsim.plant.ocean import Ocean

    folder = Path(folder)
    cast = Ocean.from_csv(folder / CAST).cast
    lat, lon = np.linspace(*LAT, 9), np.linspace(*LON, 9)
    depth = np.array([0, 10, 20, 30, 40, 50, 75, 100, 150, 200, 300, 500, 1000], float)
    times = np.array(["2025-06-01T00:00", "2025-06-01T06:00"], dtype="datetime64[ns]")
    _, y = to_local(lat, np.full_like(lat, ORIGIN[1]), ORIGIN)
    north = (y - y[0]) / (y[-1] - y[0])  # 0 at the south edge, 1 at the north
    shift = 6.0 * north  # m the thermocline rises toward the north
    temp = np.empty((2, depth.size, lat.size, lon.size))
    salt = np.empty_like(temp)
    for j, s in enumerate(shift):
        t_col = np.interp(depth + s, cast[0], cast[1])
        s_col = np.interp(depth + s, cast[0], cast[2])
        for k in range(2):
            warming = 0.4 * k * np.clip(1.0 - depth / 20.0, 0.0, 1.0)  # the surface layer
            temp[k, :, j, :] = (t_col + warming)[:, None]
            salt[k, :, j, :] = s_col[:, None]
    coords = {
        "time": ("time", times, {"standard_name": "time"}),
        "depth": ("depth", depth, {"units": "m", "positive": "down", "standard_name": "depth"}),
        "lat": ("lat", lat, {"units": "degrees_north", "standard_name": "latitude"}),
        "lon": ("lon", lon, {"units": "degrees_east", "standard_name": "longitude"}),
    }
    dims = ("time", "depth", "lat", "lon")
    ocean = xr.Dataset(
        {
            "temperature": (dims, temp.round(3), {"units": "degC",
                            "standard_name": "sea_water_temperature"}),
            "salinity": (dims, salt.round(3), {"units": "1",
                         "standard_name": "sea_water_practical_salinity"}),
        },  # fmt: skip
        coords=coords,
        attrs={"title": "uuvsim example ocean: a thermocline front off Monterey Bay",
               "Conventions": "CF-1.8", "source": "made by uuvsim.tools.example_ocean"},
    )  # fmt: skip
    b_lat, b_lon = np.linspace(*LAT, 41), np.linspace(*LON, 45)
    grid_lat, grid_lon = np.meshgrid(b_lat, b_lon, indexing="ij")
    bx, by = to_local(grid_lat, grid_lon, ORIGIN)
    bathymetry = xr.Dataset(
        {"elevation": (("lat", "lon"), -bathymetry_depth(bx, by).round(2).astype(np.float32),
                       {"units": "m", "standard_name": "height_above_mean_sea_level"})},
        coords={
            "lat": ("lat", b_lat, {"units": "degrees_north", "standard_name": "latitude"}),
            "lon": ("lon", b_lon, {"units": "degrees_east", "standard_name": "longitude"}),
        },
        attrs={"title": "uuvsim example bathymetry: a slope rising to the north (GEBCO layout)",
               "Conventions": "CF-1.8", "source": "made by uuvsim.tools.example_ocean"},
    )  # fmt: skip
    paths = folder / "ocean_model.nc", folder / "bathymetry_slope.nc"
    encoding = {"time": {"units": "seconds since 2025-06-01 00:00:00"}}
    ocean.to_netcdf(paths[0], encoding=encoding)
    bathymetry.to_netcdf(paths[1])
    return paths
