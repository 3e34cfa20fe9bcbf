"""uuvsim: a physics-based simulator of underwater glider fleets.

The package implements the coordination architecture of "A coordination architecture for UUV
fleets": a Supervisor module and one Agent module per vehicle, with localisation (LOC),
formation control (FORMCTRL) and fault tolerance (FTC) as its key functions.
"""

__version__ = "0.1.0"
