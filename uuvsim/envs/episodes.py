"""The episodes behind the Gymnasium and PettingZoo views: one dm_env environment, reset by seed.

:class:`Episodes` holds the environment of :func:`uuvsim.envs.make` and turns its specs and
timesteps into the per-vehicle spaces and dictionaries the two adapters
(:mod:`uuvsim.envs.gym_adapter`, :mod:`uuvsim.envs.zoo_adapter`) hand out.
"""

from __future__ import annotations

import numpy as np

from uuvsim.envs.environment import make, resolve_scenario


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


class Episodes:
    """The dm_env environment behind an adapter, rebuilt when a reset asks for another seed.

    With ``one=True`` ``vehicles`` is one name (default the scenario's first vehicle).
    """

    def __init__(self, scenario, control, vehicles, observe, seed, overrides, one=False):
        scenario = resolve_scenario(scenario, overrides)  # loaded once, for every seed
        if one:
            vehicles = [vehicles if vehicles is not None else scenario.vehicle_names[0]]
        self._args = dict(scenario=scenario, control=control, vehicles=vehicles, observe=observe)
        self.seed = seed
        self.env = make(seed=seed, **self._args)
        self.names = list(self.env.action_spec())
        self.done = True  # until the first reset

    def reset(self, seed: int | None):
        """The first step of the episode of ``seed`` (None: the last seed again)."""
        if seed is not None and seed != self.seed:
            self.env.close()
            self.seed = seed
            self.env = make(seed=seed, **self._args)
        self.done = False
        return self.env.reset()

    def step(self, actions: dict):
        """One step; the episode's end is remembered, so that the next step asks for a reset."""
        if self.done:
            raise RuntimeError("the episode has ended (or not begun): call reset()")
        step = self.env.step(actions)
        self.done = step.last()
        return step

    def fields(self, name: str, observation) -> dict[str, np.ndarray]:
        """Vehicle ``name``'s entries of a dm_env observation, keyed by field, as arrays."""
        return {key: np.asarray(value) for key, value in _own(name, observation).items()}

    def spaces(self, name: str, gym_spaces):
        """Vehicle ``name``'s observation (Dict of Box) and action (Box) spaces."""
        env = self.env
        specs = _own(name, env.observation_spec())
        observation = gym_spaces.Dict({key: _box(s, gym_spaces) for key, s in specs.items()})
        return observation, _box(env.action_spec()[name], gym_spaces)


def _own(name: str, entries: dict) -> dict:
    """The entries of vehicle ``name``, keyed by field alone."""
    prefix = f"{name}/"
    return {k[len(prefix) :]: v for k, v in entries.items() if k.startswith(prefix)}
