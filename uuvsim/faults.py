"""Fault injection: the scenario's faults switched on and off in the vehicles.

This is the simulator's hand, not part of the architecture: it breaks a vehicle's LOWCTRL
(a vehicle fault) or silences its modem (a communication fault). The agents must find out by
themselves, through VFAULT's built-in test and CFAULT's silence count.
"""

from __future__ import annotations

from dataclasses import dataclass

from uuvsim.agent.lowctrl import LowLevelFault


@dataclass(frozen=True)
class FaultSpec:
    """One fault of the scenario, resolved to a vehicle index."""

    name: str
    kind: str
    vehicle: int  # 1-based
    start: int
    duration: int | None
    recoverable: bool

    def active(self, k: int) -> bool:
        """Whether the fault is on at sample ``k``."""
        return k >= self.start and (self.duration is None or k < self.start + self.duration)

    def as_dict(self, names: list[str]) -> dict:
        """For metrics.json."""
        return {
            "name": self.name,
            "kind": self.kind,
            "vehicle": names[self.vehicle - 1],
            "start": self.start,
            "duration": self.duration,
            "recoverable": self.recoverable,
        }


class FaultInjector:
    """Switches the scenario's faults on and off at their samples."""

    def __init__(self, specs: list[FaultSpec]):
        self.specs = specs

    @classmethod
    def from_scenario(cls, scenario) -> FaultInjector:
        """The enabled faults of ``scenario``."""
        specs = [
            FaultSpec(
                name, f.kind, scenario.vehicle_index(f.vehicle), f.start, f.duration, f.recoverable
            )
            for name, f in sorted(scenario.faults.items())
            if f.enabled
        ]
        return cls(specs)

    def apply(self, k: int, lowctrls: list, lan, plant=None) -> None:
        """Set every vehicle's LOWCTRL, modem and (on the MuJoCo plant) actuators for ``k``.

        The faults act on the vehicles (``lowctrls[i]`` is vehicle i + 1's), never on their
        agents: an agent learns of them from its LOWCTRL's health and its modem's self-test.
        """
        freeze = getattr(plant, "set_actuator_freeze", None)
        altimeter = getattr(plant, "set_altimeter_failed", None)
        for i, lowctrl in enumerate(lowctrls):
            vehicle = i + 1
            vehicle_faults = [
                f
                for f in self.specs
                if f.vehicle == vehicle and f.kind == "vehicle" and f.active(k)
            ]
            comm = any(
                f.vehicle == vehicle and f.kind == "communication" and f.active(k)
                for f in self.specs
            )
            lowctrl.fault = (
                LowLevelFault(all(f.recoverable for f in vehicle_faults))
                if vehicle_faults
                else None
            )
            lan.set_transmitter_failed(vehicle, comm)
            if freeze is not None:
                freeze(i, bool(vehicle_faults))
            if altimeter is not None:
                altimeter(i, self._active(vehicle, "altimeter", k))

    def _active(self, vehicle: int, kind: str, k: int) -> bool:
        return any(f.vehicle == vehicle and f.kind == kind and f.active(k) for f in self.specs)

    def fault_for(self, vehicle: int, k: int, kind: str) -> FaultSpec | None:
        """The fault of ``kind`` on ``vehicle`` that was active most recently at or before ``k``."""
        started = [
            f for f in self.specs if f.vehicle == vehicle and f.kind == kind and f.start <= k
        ]
        return max(started, key=lambda f: f.start) if started else None

    def truth_state(self, vehicle: int, k: int) -> str | None:
        """'vehicle' or 'communication' if such a fault is on, else None (vehicle fault first)."""
        # a sensor fault (the altimeter) leaves the vehicle flying: not a fault state
        kinds = {
            f.kind
            for f in self.specs
            if f.vehicle == vehicle and f.active(k) and f.kind in ("vehicle", "communication")
        }
        if "vehicle" in kinds:
            return "vehicle"
        return "communication" if kinds else None
