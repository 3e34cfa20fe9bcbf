"""Ocean currents: the ``[current]`` section of a scenario and the field it describes.

Kinds (``kind = ...``):

``none``
    Still water.
``uniform``
    One velocity ``u`` (east), ``v`` (north) [m/s] everywhere, at all times.
``profile``
    A depth profile (shear): ``depth`` [m, positive down, increasing] with ``u`` and ``v`` at
    each depth, linearly interpolated and held constant beyond the ends.
``tidal``
    A mean ``u``, ``v`` plus tidal constituents (``[[current.constituents]]`` with ``u_amp``,
    ``v_amp`` [m/s], ``period`` [s], ``phase_deg``) plus an optional first-order Gauss-Markov
    component (``[current.gauss_markov]`` with ``sigma`` [m/s], ``tau`` [s], ``dt`` [s] and
    ``seed``), uniform in space. The same seed gives the same current.
``grid``
    A gridded field read from a NetCDF ``file`` with variables ``u_var``, ``v_var`` [m/s] over
    any of the coordinates ``x``, ``y`` [m] (or ``lat``, ``lon``), ``z`` [m, positive down unless
    ``z_positive = "up"``] and ``t`` [s since the mission's start, or datetimes]; interpolated
    linearly, held at the edge values outside the grid, NaN (land) read as still water
    (:mod:`uuvsim.plant.gridded`).

Examples
--------
>>> field = CurrentField.from_config({"kind": "uniform", "u": 0.2, "v": -0.1})
>>> u, v = field.velocity([0.0, 10.0], [0.0, 5.0], [20.0, 50.0], 0.0)
>>> u.tolist(), v.tolist()
([0.2, 0.2], [-0.1, -0.1])
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, RootModel, ValidationError, model_validator
from scipy.signal import lfilter

from uuvsim.errors import ScenarioError
from uuvsim.plant.gridded import SPEED_UNITS, GridCoordinates, GriddedField

M2_PERIOD = 44712.0  # s, principal lunar semi-diurnal tide
_GM_BLOCK = 4096  # samples generated at a time, fixed so the stream never depends on queries


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class NoCurrent(_Strict):
    """Still water."""

    kind: Literal["none"] = "none"


class UniformCurrent(_Strict):
    """One current everywhere [m/s]."""

    kind: Literal["uniform"]
    u: float = Field(0.0, description="m/s, east")
    v: float = Field(0.0, description="m/s, north")


class ProfileCurrent(_Strict):
    """A current that varies with depth only (shear)."""

    kind: Literal["profile"]
    depth: list[float] = Field(min_length=1, description="m, positive down, strictly increasing")
    u: list[float] = Field(description="m/s, east, one per depth")
    v: list[float] = Field(description="m/s, north, one per depth")

    @model_validator(mode="after")
    def _check(self):
        if len(self.u) != len(self.depth) or len(self.v) != len(self.depth):
            raise ValueError("'depth', 'u' and 'v' need the same number of entries")
        if np.any(np.diff(self.depth) <= 0):
            raise ValueError("'depth' must increase strictly")
        return self


class TidalConstituent(_Strict):
    """One harmonic of the tidal current."""

    u_amp: float = Field(0.0, description="m/s")
    v_amp: float = Field(0.0, description="m/s")
    period: float = Field(default=M2_PERIOD, gt=0, description="s")
    phase_deg: float = Field(0.0, description="deg, phase at t = 0")


class GaussMarkov(_Strict):
    """First-order Gauss-Markov (Ornstein-Uhlenbeck) component, each axis independent."""

    sigma: float = Field(ge=0, description="m/s, stationary standard deviation")
    tau: float = Field(gt=0, description="s, correlation time")
    dt: float = Field(default=60.0, gt=0, description="s, sample spacing (linear in between)")
    seed: int = Field(0, description="seed of its random draws")


class TidalCurrent(_Strict):
    """Mean + tides + Gauss-Markov, uniform in space, varying in time."""

    kind: Literal["tidal"]
    u: float = Field(0.0, description="m/s, mean east")
    v: float = Field(0.0, description="m/s, mean north")
    constituents: list[TidalConstituent] = Field([], description="tidal harmonics")
    gauss_markov: GaussMarkov | None = Field(None, description="a random component")


class GridCurrent(GridCoordinates):
    """A gridded current read from a NetCDF file (the coordinates' names as in the file)."""

    kind: Literal["grid"]
    file: str = Field(description="NetCDF file of u, v; a relative path is the scenario's")
    u_var: str = Field("u", description="name of the east component in the file, m/s")
    v_var: str = Field("v", description="name of the north component, m/s")


class CurrentConfig(RootModel):
    """The ``[current]`` section of a scenario; ``.root`` is the kind's own model.

    Examples
    --------
    >>> CurrentConfig.model_validate({"kind": "uniform", "u": 0.1}).root.u
    0.1
    """

    root: Annotated[
        NoCurrent | UniformCurrent | ProfileCurrent | TidalCurrent | GridCurrent,
        Field(discriminator="kind"),
    ] = NoCurrent()

    @classmethod
    def parse(cls, data, source: str = "scenario") -> CurrentConfig:
        """Validate ``data`` (a mapping), raising :class:`ScenarioError` naming the field."""
        try:
            return cls.model_validate(data)
        except ValidationError as err:
            first = err.errors()[0]
            kinds = ("none", "uniform", "profile", "tidal", "grid")
            if first["type"] in ("union_tag_not_found", "union_tag_invalid"):
                got = data.get("kind") if isinstance(data, dict) else data
                msg = f"expected one of {', '.join(kinds)} (got {got!r})"
                raise ScenarioError(source, "current.kind", msg) from None
            loc = [str(p) for p in first["loc"]]
            if loc and loc[0] in kinds:
                loc = loc[1:]  # drop the union tag pydantic puts first
            field = ".".join(["current", *loc])
            msg = f"{first['msg']} (got {first.get('input')!r})"
            raise ScenarioError(source, field, msg) from None


class CurrentField:
    """Current velocity as a function of position and time.

    Build one with :meth:`from_config`; the base class is still water.
    """

    def velocity(self, x, y, depth, t):
        """Horizontal current at points, vectorised.

        Parameters
        ----------
        x, y : array_like
            Position east and north [m].
        depth : array_like
            Depth [m, positive down].
        t : float or array_like
            Time [s].

        Returns
        -------
        u, v : ndarray
            East and north velocity [m/s], shaped like the broadcast inputs.
        """
        shape = np.broadcast(x, y, depth, t).shape
        return np.zeros(shape), np.zeros(shape)

    def depth_profile(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The field as a table over depth, if it is steady and varies with depth only.

        Returns
        -------
        (depth, u, v) or None
            Nodes [m, positive down, increasing] and the velocities there [m/s], read as
            :func:`numpy.interp` reads them (held beyond the ends); None for a field that
            changes in time or horizontally. Compiled code evaluates a table without calling
            back into Python (the MuJoCo plant flies a whole formation sample in one call).
            A subclass that defines its own :meth:`velocity` and not this is taken as None.
        """
        if type(self).velocity is not CurrentField.velocity:
            return None
        return np.zeros(1), np.zeros(1), np.zeros(1)

    @staticmethod
    def from_config(
        config, source: str = "scenario", base_dir: Path | None = None, origin=(36.8, -121.9),
        epoch=None,
    ):  # fmt: skip
        """Build the field of a :class:`CurrentConfig` (or a plain mapping, or None).

        Parameters
        ----------
        config : CurrentConfig, mapping or None
            The ``[current]`` section.
        source : str
            The scenario file, for error messages.
        base_dir : Path, optional
            Folder that a relative ``file`` is resolved against (the scenario's folder).
        origin : (float, float)
            Latitude and longitude of the mission's x = y = 0 (for a grid over lat/lon).
        epoch : datetime, optional
            The mission's start (UTC): a grid's datetimes count from it (else from their first).
        """
        if config is None:
            return CurrentField()
        if not isinstance(config, CurrentConfig):
            config = CurrentConfig.parse(config, source)
        c = config.root
        if isinstance(c, UniformCurrent):
            return _Uniform(c.u, c.v)
        if isinstance(c, ProfileCurrent):
            return _Profile(c)
        if isinstance(c, TidalCurrent):
            return _Tidal(c)
        if isinstance(c, GridCurrent):
            return _Grid(c, source, base_dir, origin, epoch)
        return CurrentField()


class _Uniform(CurrentField):
    def __init__(self, u, v):
        self.uv = (float(u), float(v))

    def velocity(self, x, y, depth, t):
        shape = np.broadcast(x, y, depth, t).shape
        return np.full(shape, self.uv[0]), np.full(shape, self.uv[1])

    def depth_profile(self):
        return np.zeros(1), np.array([self.uv[0]]), np.array([self.uv[1]])


class _Profile(CurrentField):
    def __init__(self, c: ProfileCurrent):
        self.z, self.u, self.v = (np.asarray(a, float) for a in (c.depth, c.u, c.v))

    def velocity(self, x, y, depth, t):
        d = np.broadcast_to(np.asarray(depth, float), np.broadcast(x, y, depth, t).shape)
        return np.interp(d, self.z, self.u), np.interp(d, self.z, self.v)

    def depth_profile(self):
        return self.z, self.u, self.v


class _Tidal(CurrentField):
    def __init__(self, c: TidalCurrent):
        self.c = c
        gm = c.gauss_markov
        if gm is not None:
            self._rng = np.random.default_rng(gm.seed)
            self._phi = np.exp(-gm.dt / gm.tau)
            self._gm = gm.sigma * self._rng.standard_normal((1, 2))  # stationary start

    def _extend(self, n):
        gm = self.c.gauss_markov
        while len(self._gm) < n:
            noise = self._rng.standard_normal((_GM_BLOCK, 2))
            gain = gm.sigma * np.sqrt(1 - self._phi**2)
            zi = self._phi * self._gm[-1][None, :]
            block, _ = lfilter([gain], [1.0, -self._phi], noise, axis=0, zi=zi)
            self._gm = np.vstack([self._gm, block])

    def velocity(self, x, y, depth, t):
        shape = np.broadcast(x, y, depth, t).shape
        tt = np.broadcast_to(np.asarray(t, float), shape)
        u = np.full(shape, self.c.u)
        v = np.full(shape, self.c.v)
        for k in self.c.constituents:
            phase = 2 * np.pi * tt / k.period + np.radians(k.phase_deg)
            u = u + k.u_amp * np.cos(phase)
            v = v + k.v_amp * np.cos(phase)
        if self.c.gauss_markov is not None:
            s = np.maximum(tt, 0.0) / self.c.gauss_markov.dt
            i = np.floor(s).astype(int)
            self._extend(int(i.max(initial=0)) + 2)
            w = (s - i)[..., None]
            gm = (1 - w) * self._gm[i] + w * self._gm[i + 1]
            u = u + gm[..., 0]
            v = v + gm[..., 1]
        return u, v


class _Grid(CurrentField):
    def __init__(self, c: GridCurrent, source: str, base_dir: Path | None, origin, epoch):
        path = Path(c.file)
        if not path.is_absolute() and base_dir is not None:
            path = Path(base_dir) / path
        names = c.grid_names()
        variables = {"u_var": (c.u_var, SPEED_UNITS), "v_var": (c.v_var, SPEED_UNITS)}
        self.grid = GriddedField(
            path, variables, names, "current", source, origin, land="zero", epoch=epoch
        )

    def velocity(self, x, y, depth, t):
        shape = np.broadcast(x, y, depth, t).shape
        uv = self.grid.at(x, y, depth, t)
        return uv[:, 0].reshape(shape), uv[:, 1].reshape(shape)
