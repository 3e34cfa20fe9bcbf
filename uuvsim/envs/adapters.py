"""Gymnasium and PettingZoo views of the fleet environment (the optional ``rl`` extra).

Both wrap the dm_env environment of :func:`uuvsim.envs.make`: the same steps, actions and
rewards, with each vehicle's observation keyed by its field alone (``"pose"``, not
``"V1/pose"``). A collision of a controlled vehicle terminates the episode; the mission's end
truncates it. ``reset(seed=s)`` starts the episode of seed ``s`` (the scenario's seed replaced),
``reset()`` the last one again.
"""

from __future__ import annotations

import numpy as np

from uuvsim.envs.environment import make


def _box(spec, gym_spaces):
    """A gymnasium Box for a dm_env spec (unbounded for an unbounded one)."""
    dtype = np.dtype(spec.dtype)
    if hasattr(spec, "minimum"):
        low = np.broadcast_to(spec.minimum, spec.shape).astype(dtype)
        high = np.broadcast_to(spec.maximum, spec.shape).astype(dtype)
        return gym_spaces.Box(low, high, spec.shape, dtype)
    if dtype.kind == "f":
        return gym_spaces.Box(-np.inf, np.inf, spec.shape, dtype)
    info = np.iinfo(dtype)
    return gym_spaces.Box(info.min, info.max, spec.shape, dtype)


class _Episodes:
    """The dm_env environment, rebuilt when a reset asks for another seed."""

    def __init__(self, scenario, control, vehicles, observe, seed, overrides):
        self._args = dict(
            scenario=scenario, control=control, vehicles=vehicles, observe=observe,
            overrides=overrides,
        )  # fmt: skip
        self.seed = seed
        self.env = make(seed=seed, **self._args)

    def reset(self, seed: int | None):
        if seed is not None and seed != self.seed:
            self.env.close()
            self.seed = seed
            self.env = make(seed=seed, **self._args)
        return self.env.reset()

    def fields(self, name: str, observation) -> dict[str, np.ndarray]:
        return {key: np.asarray(value) for key, value in _own(name, observation).items()}

    def spaces(self, name: str, gym_spaces):
        env = self.env
        specs = _own(name, env.observation_spec())
        observation = gym_spaces.Dict({key: _box(s, gym_spaces) for key, s in specs.items()})
        return observation, _box(env.action_spec()[name], gym_spaces)


def _own(name: str, entries: dict) -> dict:
    """The entries of vehicle ``name``, keyed by field alone."""
    prefix = f"{name}/"
    return {k[len(prefix) :]: v for k, v in entries.items() if k.startswith(prefix)}


def gymnasium_env(
    scenario, vehicle: str | None = None, control: str = "formctrl", observe: str = "agent",
    seed: int | None = None, overrides: list[str] = (),
):  # fmt: skip
    """One controlled vehicle as a :class:`gymnasium.Env` (Box action, Dict of Box observations).

    Parameters are those of :func:`uuvsim.envs.make`; ``vehicle`` is the controlled one (default
    the scenario's first).
    """
    import gymnasium

    from uuvsim.scenario import Scenario, load_scenario, scenario_path

    if vehicle is None:
        sc = scenario if isinstance(scenario, Scenario) else load_scenario(
            scenario_path(scenario), list(overrides)
        )  # fmt: skip
        vehicle = sc.vehicle_names[0]

    class FleetGymEnv(gymnasium.Env):
        """``vehicle`` of the fleet, the paper's agents flying the others."""

        metadata = {"render_modes": []}

        def __init__(self):
            self.episodes = _Episodes(scenario, control, [vehicle], observe, seed, overrides)
            self.observation_space, self.action_space = self.episodes.spaces(
                vehicle, gymnasium.spaces
            )

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            step = self.episodes.reset(seed)
            return self.episodes.fields(vehicle, step.observation), {}

        def step(self, action):
            step = self.episodes.env.step({vehicle: action})
            terminated = step.last() and step.discount == 0.0
            truncated = step.last() and not terminated
            observation = self.episodes.fields(vehicle, step.observation)
            return observation, float(step.reward or 0.0), terminated, truncated, {}

        def close(self):
            self.episodes.env.close()

    return FleetGymEnv()


def pettingzoo_env(
    scenario, vehicles: list[str] | None = None, control: str = "formctrl",
    observe: str = "agent", seed: int | None = None, overrides: list[str] = (),
):  # fmt: skip
    """The controlled vehicles as a PettingZoo :class:`~pettingzoo.ParallelEnv`, one agent each.

    Parameters are those of :func:`uuvsim.envs.make`. Each agent's reward is its own
    (:meth:`uuvsim.envs.task.FleetTask.rewards`); all end together.
    """
    import gymnasium
    from pettingzoo import ParallelEnv

    class FleetParallelEnv(ParallelEnv):
        """The controlled vehicles of the fleet, the paper's agents flying the others."""

        metadata = {"name": "uuvsim_fleet_v0", "render_modes": []}

        def __init__(self):
            self.episodes = _Episodes(scenario, control, vehicles, observe, seed, overrides)
            self.possible_agents = list(self.episodes.env.action_spec())
            self.agents = []
            self._spaces = {
                name: self.episodes.spaces(name, gymnasium.spaces) for name in self.possible_agents
            }

        def observation_space(self, agent):
            return self._spaces[agent][0]

        def action_space(self, agent):
            return self._spaces[agent][1]

        def reset(self, seed=None, options=None):
            step = self.episodes.reset(seed)
            self.agents = list(self.possible_agents)
            return self._observations(step), {a: {} for a in self.agents}

        def step(self, actions):
            step = self.episodes.env.step({a: actions[a] for a in self.possible_agents})
            rewards = self.episodes.env.task.rewards()
            terminated = step.last() and step.discount == 0.0
            truncated = step.last() and not terminated
            agents = self.agents
            out = (
                self._observations(step),
                {a: float(rewards[a]) for a in agents},
                {a: terminated for a in agents},
                {a: truncated for a in agents},
                {a: {} for a in agents},
            )
            if step.last():
                self.agents = []
            return out

        def _observations(self, step):
            return {a: self.episodes.fields(a, step.observation) for a in self.possible_agents}

        def close(self):
            self.episodes.env.close()

    return FleetParallelEnv()
