"""The PettingZoo view of the controlled vehicles (:func:`uuvsim.envs.pettingzoo_env`)."""

from __future__ import annotations

import gymnasium
from pettingzoo import ParallelEnv

from uuvsim.envs.episodes import Episodes


class FleetParallelEnv(ParallelEnv):
    """The controlled vehicles of the fleet as a ``ParallelEnv``, one agent each.

    Parameters
    ----------
    episodes : uuvsim.envs.episodes.Episodes
        The dm_env environment of the controlled vehicles, and its seed.
    """

    metadata = {"name": "uuvsim_fleet_v0", "render_modes": []}

    def __init__(self, episodes: Episodes):
        self.episodes = episodes
        self.possible_agents = list(episodes.names)
        self.agents = []
        self._spaces = {name: episodes.spaces(name, gymnasium.spaces) for name in episodes.names}

    def observation_space(self, agent):
        """The Dict of Box observations of ``agent``."""
        return self._spaces[agent][0]

    def action_space(self, agent):
        """The Box action of ``agent``."""
        return self._spaces[agent][1]

    def reset(self, seed=None, options=None):
        """Start the episode of ``seed`` (default the last one's seed) from its beginning."""
        step = self.episodes.reset(seed)
        self.agents = list(self.possible_agents)
        return self._observations(step), {a: {} for a in self.agents}

    def step(self, actions):
        """One step for every agent; each its own reward, all end together."""
        step = self.episodes.step({a: actions[a] for a in self.possible_agents})
        rewards = self.episodes.env.task.rewards()
        terminated = bool(step.last() and step.discount == 0.0)
        truncated = bool(step.last() and not terminated)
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
        """End the environment."""
        self.episodes.env.close()
