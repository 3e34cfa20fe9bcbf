"""The Supervisor module: TASK and COM (paper §3.1).

TASK holds what the operator decided: the leader trajectory (V0's path), the formation (its slots
and the initial assignment) and the limits of the formation control. COM hands that mission to the
fleet; here the fleet is briefed at the surface before the dive, so every agent starts with it.
"""

from __future__ import annotations

from dataclasses import dataclass

from controllers.ndmpc import NdmpcSettings
from uuvsim.formation import FormationTree
from uuvsim.supervisor.mission import VirtualLeader


@dataclass(frozen=True)
class MissionPlan:
    """What TASK decides and COM sends: path, formation and limits."""

    virtual_leader: VirtualLeader
    tree: FormationTree
    assignment: dict[int, int | None]
    mpc: NdmpcSettings


class Supervisor:
    """The Supervisor module of a scenario."""

    def __init__(self, scenario):
        self.scenario = scenario

    def task(self) -> MissionPlan:
        """TASK: the mission as the operator set it in the scenario."""
        sc = self.scenario
        settings = NdmpcSettings.from_scenario(sc.mpc)
        return MissionPlan(
            virtual_leader=VirtualLeader.from_scenario(sc.mission, settings.horizon),
            tree=sc.formation.tree(),
            assignment=sc.initial_assignment(),
            mpc=settings,
        )


def apply_mission_update(update, k: int, v0: VirtualLeader, tree: FormationTree) -> FormationTree:
    """Carry out a TASK change at sample ``k``: V0's new speed (in place), the scaled formation.

    Every agent and the truth-side record apply TASK changes through this one function.
    """
    if update.v0_speed is not None:
        v0.change_speed(k, update.v0_speed)
    if update.formation_scale is not None:
        tree = tree.scaled(update.formation_scale)
    return tree
