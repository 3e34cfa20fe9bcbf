"""WANCOM and COM: the radio link between the main leader and the Supervisor (paper §3.1-3.2).

The link is up only while the main leader is at the surface. Then COM sends the TASK changes the
operator has issued and not yet delivered, and receives the leader's position report (the global
position of the formation).
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Wan:
    """The surface radio link, held by the Supervisor's side.

    Parameters
    ----------
    tasks : list
        The scenario's TASK changes (``at``, ``v0_speed``, ``formation_scale``), by issue time.
    """

    tasks: list
    delivered: dict[int, int] = field(default_factory=dict)  # task id -> sample received
    position_reports: list[tuple[int, int, tuple[float, float]]] = field(default_factory=list)

    def exchange(self, k: int, vehicle: int, position: tuple[float, float]) -> list[tuple]:
        """One contact at sample ``k``: report ``position``, receive pending tasks.

        Returns
        -------
        list of (task_id, task)
            The tasks issued by ``k`` and not yet delivered.
        """
        self.position_reports.append((k, vehicle, position))
        pending = [
            (i, t) for i, t in enumerate(self.tasks) if t.at <= k and i not in self.delivered
        ]
        for i, _ in pending:
            self.delivered[i] = k
        return pending
