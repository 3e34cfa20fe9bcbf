"""The fleet as a dm_control environment: drive some vehicles, the paper's agents fly the rest.

:func:`make` returns a :class:`dm_env.Environment` (dm_control's ``rl.control.Environment`` over
:class:`~uuvsim.envs.physics.FleetPhysics` and :class:`~uuvsim.envs.task.FleetTask`) in which the
chosen vehicles take their actions from outside, at FORMCTRL's level (surge and yaw rate, one
step per formation sample) or at LOWCTRL's (the actuators, one step per LOWCTRL tick), while
LOC, LANCOM, FTC and every other vehicle's ND-MPC run as in ``uuvsim run``. With the paper's
own choices as the actions (the ``formctrl_advice`` or ``lowctrl_advice`` observations) an
episode is the scenario's run.

:func:`gymnasium_env` and :func:`pettingzoo_env` adapt it (the optional ``rl`` extra).

Examples
--------
>>> from uuvsim import envs
>>> env = envs.make("paper_sect5", vehicles=["V3"])  # doctest: +SKIP
>>> step = env.reset()  # doctest: +SKIP
>>> while not step.last():  # doctest: +SKIP
...     step = env.step({"V3": step.observation["V3/formctrl_advice"]})
"""

from __future__ import annotations

from uuvsim.envs.adapters import gymnasium_env, pettingzoo_env
from uuvsim.envs.environment import make

__all__ = ["gymnasium_env", "make", "pettingzoo_env"]
