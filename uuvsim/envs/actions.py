"""The actions of the controlled vehicles: their specs, their checks, their conversion.

At ``"formctrl"`` a vehicle's action is FORMCTRL's output in SI units, ``[surge m/s, yaw rate
rad/s]``, bounded by the scenario's ``mpc`` speed and turn limits (the ND-MPC's own); it becomes
the normalised setpoint ``(surge * Ts / L, 0, yaw rate * Ts)`` of eq. (2). An action equal to
the vehicle's ``formctrl_advice`` observation is FORMCTRL's own control, taken unconverted, so
that FORMCTRL as the policy is the paper's agent to the bit.

At ``"lowctrl"`` it is the actuator command the plant holds, ``[rudder rad, battery m, pump
cc]``, bounded by the vehicle's actuator travel.
"""

from __future__ import annotations

import numpy as np
from dm_env import specs

FORMCTRL_FIELDS = ("surge [m/s]", "yaw rate [rad/s]")


class ActionError(ValueError):
    """An action that is not one the environment can take: says which vehicle and field."""


class FormctrlActions:
    """FORMCTRL-level actions of the controlled vehicles.

    Parameters
    ----------
    names : list of str
        The controlled vehicles' names, in action order.
    settings : controllers.ndmpc.NdmpcSettings
        The ND-MPC settings (its bounds ``lower`` and ``upper`` on the normalised control).
    length_m, sample_s : float
        The formation unit [m] and the sample time Ts [s].
    """

    fields = FORMCTRL_FIELDS

    def __init__(self, names: list[str], settings, length_m: float, sample_s: float):
        self.names = list(names)
        self._scale = np.array([length_m / sample_s, 1.0 / sample_s])
        #: bounds per controlled vehicle (rows in ``names`` order), the same for every one
        self.low = np.tile(self.to_si(settings.lower), (len(self.names), 1))
        self.high = np.tile(self.to_si(settings.upper), (len(self.names), 1))

    @property
    def idle(self) -> np.ndarray:
        """The in-bounds action nearest to standing still: the advice of a vehicle not steered."""
        return np.clip(np.zeros(2), self.low[0], self.high[0])

    def advice(self, decision) -> np.ndarray:
        """FORMCTRL's own control in a :class:`~uuvsim.agent.module.Decision`, as an action."""
        return self.to_si(decision.advice) if decision.under_formation_control else self.idle

    def to_si(self, u: np.ndarray) -> np.ndarray:
        """A normalised control (3,) as ``[surge m/s, yaw rate rad/s]``."""
        return np.array([u[0], u[2]], float) * self._scale

    def to_setpoint(self, action: np.ndarray) -> np.ndarray:
        """``[surge m/s, yaw rate rad/s]`` as the normalised setpoint (3,) of eq. (2)."""
        a = np.asarray(action, float) / self._scale
        return np.array([a[0], 0.0, a[1]])

    def spec(self) -> dict[str, specs.BoundedArray]:
        """One bounded array per controlled vehicle."""
        return {
            name: specs.BoundedArray(
                (2,), np.float64, lo, hi, name=f"{name} [surge m/s, yaw rate rad/s]"
            )
            for name, lo, hi in zip(self.names, self.low, self.high, strict=True)
        }


class LowctrlActions:
    """LOWCTRL-level actions: each controlled vehicle's actuator command.

    Parameters
    ----------
    names : list of str
        The controlled vehicles' names, in action order.
    limits : list of (low, high)
        Each one's actuator travel in command order (:meth:`MujocoPlant.actuator_limits`).
    fields : tuple of str
        The command's entries with units (the plant's ``command_names``).
    """

    def __init__(self, names: list[str], limits: list[tuple], fields: tuple[str, ...]):
        self.names = list(names)
        self.fields = tuple(fields)
        self.low = np.array([lo for lo, _ in limits], float)
        self.high = np.array([hi for _, hi in limits], float)

    def spec(self) -> dict[str, specs.BoundedArray]:
        """One bounded array per controlled vehicle."""
        listed = ", ".join(self.fields)
        return {
            name: specs.BoundedArray(
                (len(self.fields),), np.float64, lo, hi, name=f"{name} [{listed}]"
            )
            for name, lo, hi in zip(self.names, self.low, self.high, strict=True)
        }


def checked(actions, action_space, advice: dict[str, np.ndarray] | None = None) -> dict:
    """The actions as float arrays by vehicle name, or an :class:`ActionError` saying what is wrong.

    Parameters
    ----------
    actions : mapping
        Vehicle name -> array-like, one entry for every controlled vehicle.
    action_space : FormctrlActions or LowctrlActions
        Their specs.
    advice : dict, optional
        Vehicle name -> the paper's own action this step: an entry equal to the advice's is
        accepted even where it lies a hair outside the bounds (FORMCTRL's soft constraints).
    """
    if not hasattr(actions, "keys"):
        raise ActionError(
            f"expected a mapping of vehicle name to action for {', '.join(action_space.names)}, "
            f"got {type(actions).__name__}"
        )
    missing = [n for n in action_space.names if n not in actions]
    extra = [n for n in actions if n not in action_space.names]
    if missing or extra:
        raise ActionError(
            f"expected actions for exactly {', '.join(action_space.names)}; "
            f"missing {missing or 'none'}, not controlled {extra or 'none'}"
        )
    out = {}
    fields = action_space.fields
    for row, name in enumerate(action_space.names):
        try:
            a = np.asarray(actions[name], dtype=float)
        except (TypeError, ValueError):
            raise ActionError(f"{name}: action must be numbers, got {actions[name]!r}") from None
        if a.shape != (len(fields),):
            raise ActionError(
                f"{name}: action must have shape ({len(fields)},) [{', '.join(fields)}], "
                f"got shape {a.shape}"
            )
        low, high = action_space.low[row], action_space.high[row]
        advised = np.zeros(len(fields), bool) if advice is None else a == advice[name]
        for j, field in enumerate(fields):
            if advised[j]:
                continue
            if not np.isfinite(a[j]):
                raise ActionError(f"{name}: action {field} is {a[j]}; expected a finite number")
            if not low[j] <= a[j] <= high[j]:
                raise ActionError(
                    f"{name}: action {field} = {a[j]:.6g} is outside [{low[j]:.6g}, {high[j]:.6g}]"
                )
        out[name] = a
    return out
