"""The Agent module: one per vehicle, built from the paper's functions.

FORMCTRL (ND-MPC), LOWCTRL, CFAULT, VFAULT, FTC and ESCAPE each live in their own module here and
are composed by :class:`~uuvsim.agent.module.Agent`. An agent knows only its own sensors and what
LANCOM delivered to it.
"""

from uuvsim.agent.module import Agent, AgentStatus

__all__ = ["Agent", "AgentStatus"]
