"""The mission's place on Earth: its local easting/northing as latitude and longitude.

The plants fly in local metres, x east and y north of a mission origin. The log and the glider
exports give every position as latitude and longitude too, through an azimuthal equidistant
projection centred on the origin (WGS 84), computed by pyproj; the projection is written into the
log as its CF grid mapping, so that x and y are well-defined projection coordinates.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np


@lru_cache(maxsize=8)
def _projection(lat: float, lon: float):
    import pyproj

    crs = pyproj.CRS.from_proj4(
        f"+proj=aeqd +lat_0={lat} +lon_0={lon} +x_0=0 +y_0=0 +datum=WGS84 +units=m +no_defs"
    )
    return crs, pyproj.Transformer.from_crs(crs, "EPSG:4326", always_xy=True)


def to_lat_lon(x_m, y_m, origin: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Latitude and longitude (degrees) of positions ``x_m`` east and ``y_m`` north of ``origin``.

    Parameters
    ----------
    x_m, y_m : array_like
        Metres east and north of the origin (NaN stays NaN).
    origin : (float, float)
        Latitude and longitude of the origin, degrees.

    Examples
    --------
    >>> lat, lon = to_lat_lon(0.0, 1000.0, (36.8, -121.9))
    >>> round(float(lat), 5), round(float(lon), 5)
    (36.80901, -121.9)
    """
    _, transformer = _projection(float(origin[0]), float(origin[1]))
    lon, lat = transformer.transform(np.asarray(x_m, float), np.asarray(y_m, float))
    return np.asarray(lat, float), np.asarray(lon, float)


def to_local(lat, lon, origin: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Metres east and north of ``origin`` of points at latitude ``lat``, longitude ``lon``.

    The inverse of :func:`to_lat_lon`.

    Examples
    --------
    >>> x, y = to_local(36.80901, -121.9, (36.8, -121.9))
    >>> round(float(x), 3), round(float(y) / 1000, 2)
    (0.0, 1.0)
    """
    _, transformer = _projection(float(origin[0]), float(origin[1]))
    x, y = transformer.transform(
        np.asarray(lon, float), np.asarray(lat, float), direction="INVERSE"
    )
    return np.asarray(x, float), np.asarray(y, float)


def grid_mapping(origin: tuple[float, float]) -> dict:
    """The CF grid-mapping attributes of the mission's projection (with its WKT)."""
    crs, _ = _projection(float(origin[0]), float(origin[1]))
    keep = (
        "crs_wkt",
        "grid_mapping_name",
        "latitude_of_projection_origin",
        "longitude_of_projection_origin",
        "false_easting",
        "false_northing",
        "semi_major_axis",
        "inverse_flattening",
        "longitude_of_prime_meridian",
    )
    cf = crs.to_cf()
    return {k: cf[k] for k in keep if k in cf}
