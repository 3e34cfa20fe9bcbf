"""The gymnasium view of one controlled vehicle (:func:`uuvsim.envs.gymnasium_env`)."""

from __future__ import annotations

import gymnasium

from uuvsim.envs.episodes import Episodes


class FleetGymEnv(gymnasium.Env):
    """One vehicle of the fleet as a :class:`gymnasium.Env`, the paper's agents flying the rest.

    Parameters
    ----------
    episodes : uuvsim.envs.episodes.Episodes
        The dm_env environment of one controlled vehicle, and its seed.
    """

    metadata = {"render_modes": []}

    def __init__(self, episodes: Episodes):
        self.episodes = episodes
        (self.vehicle,) = episodes.names
        self.observation_space, self.action_space = episodes.spaces(self.vehicle, gymnasium.spaces)

    def reset(self, *, seed=None, options=None):
        """Start the episode of ``seed`` (default the last one's seed) from its beginning."""
        super().reset(seed=seed)
        step = self.episodes.reset(seed)
        return self.episodes.fields(self.vehicle, step.observation), {}

    def step(self, action):
        """One step: terminated on a collision, truncated at the mission's end."""
        step = self.episodes.step({self.vehicle: action})
        terminated = bool(step.last() and step.discount == 0.0)
        truncated = bool(step.last() and not terminated)
        observation = self.episodes.fields(self.vehicle, step.observation)
        return observation, float(step.reward), terminated, truncated, {}

    def close(self):
        """End the environment."""
        self.episodes.env.close()
