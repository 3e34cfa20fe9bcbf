"""WANCOM: the main leader's radio exchange with the Supervisor while it is at the surface.

With a GPS fix at the surface the main leader reports its position over the radio link and
receives the TASK changes issued since its last contact; it relays each to the fleet over the
LAN as a :class:`~uuvsim.network.messages.MissionUpdate` that takes effect
``TASK_LEAD_SAMPLES`` later, so that every agent applies it at the same sample.
"""

from __future__ import annotations

from uuvsim.network.messages import MissionUpdate
from uuvsim.sensors import Readings

TASK_LEAD_SAMPLES = 3  # a TASK change relayed at k takes effect at k + this, on every vehicle


class Wancom:
    """The WANCOM function of one agent.

    Parameters
    ----------
    radio : uuvsim.network.wan.Wan or None
        The radio link to the Supervisor (``exchange(k, vehicle, position)``); None: no WAN.
    at_surface_depth : float
        Depth [m] shallower than which the antenna is out of the water.
    """

    def __init__(self, radio, at_surface_depth: float):
        self.radio = radio
        self.at_surface_depth = at_surface_depth

    def exchange(self, k: int, vehicle: int, readings: Readings) -> list[MissionUpdate]:
        """The main leader's contact at ``k``, if it can make one: the TASK changes to relay."""
        at_surface = readings.depth_m <= self.at_surface_depth
        if self.radio is None or not at_surface or readings.gps is None:
            return []
        return [
            MissionUpdate(
                vehicle, k, k + TASK_LEAD_SAMPLES, task_id, task.v0_speed, task.formation_scale
            )
            for task_id, task in self.radio.exchange(k, vehicle, readings.gps)
        ]
