"""A glider's yo through a water column: one MuJoCo glider flown by its LOWCTRL, logged finely.

What ``uuvsim yo`` flies and draws: the glider holds a heading and a horizontal speed through
the water and cycles between the two depths of a band, inflecting as its LOWCTRL does in a
mission; every LOWCTRL tick (0.5 s) logs the depth, the water's density and pressure, the pump,
the pitch and the speed through the water. These are the inputs of the published flight models
(gliderflight's ``DynamicGliderModel`` takes time, pressure, pitch, buoyancy change and density;
``tests/test_flight_model.py`` compares them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uuvsim.errors import UserError

LOWCTRL_DT_S = 0.5  # s, as the gliders' missions fly it
START_DEPTH_M = 1.0  # m below the band's top: the glider starts diving


@dataclass(frozen=True)
class YoRecord:
    """Arrays of one yo, one entry per LOWCTRL tick (SI units; pump in cc)."""

    time: np.ndarray
    depth: np.ndarray
    pressure: np.ndarray  # Pa, sea pressure
    density: np.ndarray  # kg/m^3, in situ
    pump: np.ndarray  # cc, the buoyancy engine's volume
    pitch: np.ndarray  # rad, positive nose up
    speed: np.ndarray  # m/s, through the water

    def summary(self) -> dict:
        """The yo's figures: its depths, the water's density range, the pump's, the speed."""
        flying = self.time > 120.0  # past the start from rest
        return {
            "duration_s": float(self.time[-1]),
            "depth_m": [float(self.depth.min()), float(self.depth.max())],
            "density_kg_m3": [float(self.density.min()), float(self.density.max())],
            "pump_cc": [float(self.pump.min()), float(self.pump.max())],
            "mean_speed_m_s": float(self.speed[flying].mean()) if flying.any() else 0.0,
            "inflections": int(np.count_nonzero(np.diff(np.sign(np.diff(self.depth))) != 0)),
        }


def fly_yo(
    ocean, band: tuple[float, float], seconds: float, speed: float = 0.3, model: str = "slocum",
    timestep: float = 0.05,
) -> YoRecord:  # fmt: skip
    """Fly one glider through yo's in ``ocean`` between the depths of ``band``.

    Parameters
    ----------
    ocean : Ocean or None
        The water (:mod:`uuvsim.plant.ocean`); None: the constant-density tank.
    band : (float, float)
        Upper and lower depth [m] to inflect at.
    seconds : float
        How long to fly [s].
    speed : float
        Horizontal speed through the water LOWCTRL holds [m/s] (as FORMCTRL commands it).
    model : str
        Vehicle model.
    timestep : float
        Physics step [s].

    Returns
    -------
    YoRecord
    """
    from controllers.lowctrl import GliderLowctrl
    from uuvsim.plant.hydrodynamics import GRAVITY, RHO_SEAWATER
    from uuvsim.plant.mujoco import MODELS, MujocoPlant
    from uuvsim.plant.ocean import Water
    from uuvsim.units import FormationUnits

    upper, lower = (float(b) for b in band)
    if not 0 <= upper < lower:
        raise UserError(f"depth band {band}: expected 0 <= upper < lower [m]")
    if model not in MODELS:
        raise UserError(f"--model {model!r}: expected one of {', '.join(sorted(MODELS))}")
    if not 0 < seconds <= 7 * 86400:
        raise UserError(f"duration {seconds} s: expected more than 0, at most a week")
    plant = MujocoPlant(
        [("glider", model, 0.0, 0.0, 0.0, upper + START_DEPTH_M)], timestep=timestep,
        seabed_depth=lower + 500.0, water=None if ocean is None else Water(ocean),
    )  # fmt: skip
    units = FormationUnits(1.0, 1.0)  # metres and seconds: speeds pass through unchanged
    ctrl = GliderLowctrl(plant, 0, units, depth_band=(upper, lower))
    ctrl.set_reference(0.0, speed)
    rows = []
    for _ in range(int(round(seconds / LOWCTRL_DT_S))):
        plant.set_command(0, ctrl.tick())
        plant.advance(LOWCTRL_DT_S)
        s = plant.vehicle_state(0)
        rho, _ = plant.water_at(0)
        pressure = RHO_SEAWATER * GRAVITY * s.depth if ocean is None else ocean.pressure(s.depth)
        rows.append(
            (s.time, s.depth, float(pressure), rho, s.pump_cc, s.pitch, s.speed_through_water)
        )
    return YoRecord(*(np.array(c) for c in zip(*rows, strict=True)))
