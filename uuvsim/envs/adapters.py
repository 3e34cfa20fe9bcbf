"""Gymnasium and PettingZoo views of the fleet environment (the optional ``rl`` extra).

Both wrap the dm_env environment of :func:`uuvsim.envs.make`: the same steps, actions and
rewards, with each vehicle's observation keyed by its field alone (``"pose"``, not
``"V1/pose"``). A collision of a controlled vehicle terminates the episode; the mission's end
truncates it. ``reset(seed=s)`` starts the episode of seed ``s`` (the scenario's seed replaced),
``reset()`` the last one again.
"""

from __future__ import annotations

from uuvsim.envs.episodes import Episodes


def gymnasium_env(
    scenario, vehicle: str | None = None, control: str = "formctrl", observe: str = "agent",
    seed: int | None = None, overrides: list[str] = (),
):  # fmt: skip
    """One controlled vehicle as a :class:`gymnasium.Env` (Box action, Dict of Box observations).

    Parameters are those of :func:`uuvsim.envs.make`; ``vehicle`` is the controlled one (default
    the scenario's first). Returns a :class:`uuvsim.envs.gym_adapter.FleetGymEnv`.
    """
    from uuvsim.envs.gym_adapter import FleetGymEnv

    return FleetGymEnv(Episodes(scenario, control, vehicle, observe, seed, overrides, one=True))


def pettingzoo_env(
    scenario, vehicles: list[str] | None = None, control: str = "formctrl",
    observe: str = "agent", seed: int | None = None, overrides: list[str] = (),
):  # fmt: skip
    """The controlled vehicles as a PettingZoo :class:`~pettingzoo.ParallelEnv`, one agent each.

    Parameters are those of :func:`uuvsim.envs.make`. Each agent's reward is its own
    (:meth:`uuvsim.envs.task.FleetTask.rewards`); all end together. Returns a
    :class:`uuvsim.envs.zoo_adapter.FleetParallelEnv`.
    """
    from uuvsim.envs.zoo_adapter import FleetParallelEnv

    return FleetParallelEnv(Episodes(scenario, control, vehicles, observe, seed, overrides))
