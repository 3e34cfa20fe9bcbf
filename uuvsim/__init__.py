"""uuvsim: a physics-based simulator of underwater glider fleets.

The package implements the coordination architecture of "A coordination architecture for UUV
fleets": a Supervisor module and one Agent module per vehicle, with localisation (LOC),
formation control (FORMCTRL) and fault tolerance (FTC) as its key functions.

The names a script needs, imported on first use (so that ``uuvsim --help`` stays fast)::

    import uuvsim
    scenario = uuvsim.load_scenario(uuvsim.scenario_path("paper_sect5"), ["mission.samples=60"])
    result = uuvsim.Simulation(scenario).run()
    metrics = uuvsim.compute_metrics(result)
"""

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "load_scenario": "uuvsim.scenario",
    "scenario_path": "uuvsim.scenario",
    "Scenario": "uuvsim.scenario",
    "Simulation": "uuvsim.simulation",
    "RunResult": "uuvsim.simulation",
    "compute_metrics": "uuvsim.output.metrics",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'uuvsim' has no attribute {name!r}")
