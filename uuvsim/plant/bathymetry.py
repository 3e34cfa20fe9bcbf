"""The seabed from a bathymetry grid: the ``[seabed]`` section, read as GEBCO lays it out.

A bathymetry file is one variable of heights over x/y [m] or lat/lon [degrees] — GEBCO's
``elevation`` [m, positive up, negative below the sea] by default, or depths with
``positive = "down"``. It is read by the reader the gridded current and ocean use
(:mod:`uuvsim.plant.gridded`), resampled onto a regular grid in the mission's metres (a lat/lon
grid projected about the mission's origin) and built into the MuJoCo scene as a height field
(``hfield``): the gliders' altimeters (MuJoCo rangefinders) see it and their hulls touch it.

Land (a height above the sea) is the shore: the field reaches the surface there. Beyond the grid
the seabed is the plane at ``plant.seabed_depth_m`` (which must lie below the grid's deepest
point). MuJoCo draws the height field as triangles between the nodes; between
nodes :meth:`Bathymetry.depth_at` interpolates bilinearly, which differs from the triangles by
less than the relief of one cell.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Literal

import numpy as np
from pydantic import ConfigDict, Field

from uuvsim.errors import ScenarioError
from uuvsim.plant.gridded import METRES, GriddedField, HorizontalNames

MAX_NODES = 256  # per side of the MuJoCo height field (a finer grid is resampled)


class SeabedConfig(HorizontalNames):
    """The ``[seabed]`` section: a bathymetry grid under the mission."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    file: str = Field(description="NetCDF bathymetry (a relative path is the scenario's)")
    variable: str = Field("elevation", description="the heights' name in the file, m")
    positive: Literal["up", "down"] = Field(
        "up", description='"up": elevation, negative below the sea (GEBCO); "down": depth'
    )


@dataclass(frozen=True)
class Bathymetry:
    """The seabed's depth on a regular grid of the mission's metres.

    Attributes
    ----------
    x, y : ndarray
        Node coordinates east and north of the origin [m], evenly spaced, increasing.
    depth : ndarray, shape (len(y), len(x))
        Depth of the seabed at the nodes [m, positive down].
    source : str
        The file, for messages.
    """

    x: np.ndarray
    y: np.ndarray
    depth: np.ndarray
    source: str

    @classmethod
    def from_config(cls, config: SeabedConfig, source: str, origin=(36.8, -121.9)) -> Bathymetry:
        """Read the grid of a ``[seabed]`` section (``source``: the scenario, for messages)."""
        c = config
        names = c.grid_names()
        grid = GriddedField(c.file, {"variable": (c.variable, METRES)}, names, "seabed", source,
                            origin, land="forbid")  # fmt: skip
        if grid.axes != ["y", "x"]:
            raise ScenarioError(
                source, "seabed.variable", f"'{c.variable}' in {c.file} varies along "
                f"{grid.axes}; expected both horizontal axes and nothing else",
            )  # fmt: skip
        sign = -1.0 if c.positive == "up" else 1.0
        if grid.latlon:
            from uuvsim.output.geo import to_local

            lat, lon = grid.coords
            west, _ = to_local(lat.mean(), lon[0], origin)
            east, _ = to_local(lat.mean(), lon[-1], origin)
            _, south = to_local(lat[0], lon.mean(), origin)
            _, north = to_local(lat[-1], lon.mean(), origin)
            box = (float(west), float(east), float(south), float(north))
        else:
            box = (grid.coords[1][0], grid.coords[1][-1], grid.coords[0][0], grid.coords[0][-1])
        ny, nx = (min(len(a), MAX_NODES) for a in grid.coords)
        x, y = np.linspace(box[0], box[1], nx), np.linspace(box[2], box[3], ny)
        xx, yy = np.meshgrid(x, y)
        depth = sign * grid.at(xx, yy, 0.0, 0.0)[:, 0].reshape(ny, nx)
        if depth.max() <= 0:
            raise ScenarioError(
                source, "seabed.variable", f"'{c.variable}' in {c.file} is land everywhere "
                f"(depth {depth.max():g} m at most); expected a seabed below the sea (check "
                f"seabed.positive)",
            )  # fmt: skip
        return cls(x, y, np.maximum(depth, 0.0), str(c.file))  # land: the shore, at the surface

    @cached_property
    def _interpolator(self):
        from scipy.interpolate import RegularGridInterpolator

        return RegularGridInterpolator((self.y, self.x), self.depth, bounds_error=False)

    def depth_at(self, x, y):
        """Depth of the seabed [m] at points (x, y) [m]; NaN beyond the grid."""
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        return self._interpolator(np.stack([y.ravel(), x.ravel()], -1)).reshape(x.shape)

    def covers(self, x, y) -> np.ndarray:
        """Whether the points (x, y) [m] lie over the grid."""
        x, y = np.asarray(x, float), np.asarray(y, float)
        return (self.x[0] <= x) & (x <= self.x[-1]) & (self.y[0] <= y) & (y <= self.y[-1])

    def add_to(self, spec, material: str = "seabed") -> str:
        """Add the grid to a MuJoCo spec as a height field and its geom; returns the geom's name.

        The field's lowest point is the grid's deepest, its top the shallowest; MuJoCo's data
        are the heights normalised to [0, 1], row 0 at the south edge.
        """
        import mujoco

        deepest, shallowest = float(self.depth.max()), float(self.depth.min())
        relief = max(deepest - shallowest, 1e-3)  # MuJoCo needs a positive height
        normalised = (deepest - self.depth) / relief
        rx, ry = 0.5 * (self.x[-1] - self.x[0]), 0.5 * (self.y[-1] - self.y[0])
        spec.add_hfield(
            name="bathymetry", size=[rx, ry, relief, 1.0], nrow=self.depth.shape[0],
            ncol=self.depth.shape[1], userdata=normalised.ravel().astype(np.float32).tolist(),
        )  # fmt: skip
        centre = [0.5 * (self.x[0] + self.x[-1]), 0.5 * (self.y[0] + self.y[-1]), -deepest]
        spec.worldbody.add_geom(
            name="bathymetry", type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname="bathymetry",
            pos=centre, material=material, contype=0, conaffinity=1, friction=[0.8, 0.01, 0.001],
        )  # fmt: skip
        return "bathymetry"
