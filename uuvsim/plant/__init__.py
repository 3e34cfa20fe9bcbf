"""Plants: the physical world the agents act on (kinematic or MuJoCo)."""

from uuvsim.plant.base import Plant

__all__ = ["Plant"]
