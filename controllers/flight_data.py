"""What LOWCTRL flies on: the layout of a glider's flight data, which the plant fills.

The controllers own their input: a plant hands LOWCTRL one row of :data:`FLIGHT_FIELDS` per
vehicle and sample (SI units, angles in rad, depth positive down; velocities in the world frame,
"water" through the water, "ground" over the ground), and the compiled loops read it by the
indices below; ``altitude`` is the altimeter's range to the bottom [m], -1 when it finds none
(out of range, or failed). What the vehicle's instruments and flight model give: the current
is not among them (a glider knows it only from its GPS fixes:
:meth:`controllers.lowctrl.GliderLowctrl.set_current`).
"""

from __future__ import annotations

#: Entries of a vehicle's flight data, in order.
FLIGHT_FIELDS = (
    "depth", "pitch", "heading", "yaw_rate", "speed_through_water",
    "water_x", "water_y", "water_z", "ground_x", "ground_y",
    "rudder", "battery", "pump_cc", "altitude",
)  # fmt: skip

# Where the flight data has each entry.
(DEPTH, PITCH, HEADING, YAW_RATE, SPEED, WATER_X, WATER_Y, WATER_Z, GROUND_X, GROUND_Y,
 RUDDER, BATTERY, PUMP_CC, ALTITUDE) = range(len(FLIGHT_FIELDS))  # fmt: skip
