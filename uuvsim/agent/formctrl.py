"""FORMCTRL: faultless formation control by the ND-MPC (paper §4.2).

Sample time: one formation sample. Inputs: the displacement of the own leader (from the sensors),
the leader's predicted controls (from LANCOM, one sample old; for the main leader, V0's controls
from the mission), the positions of the neighbours, the own previous plan. Outputs: the control
u_k to apply and the plan to broadcast to the followers.

A vehicle that cannot stop (a glider) cannot always meet the collision constraint (22): with a
neighbour ahead inside the safety distance every admissible move comes closer. When its solve
fails it solves the evasive problem instead (:class:`controllers.ndmpc.NdmpcProblem` with
``evasive=True``): the least approach the bounds allow on the first move, and the collision
distance kept, hard, from every neighbour with a known plan over the horizon; if no such plan
exists, the least approach on the first move alone, which always has one. Evasions are counted.

A solve can fail (IPOPT gives up, or no plan meets the collision constraints). The agent then
applies the next control of its previous plan, shifted by one sample: that plan met every bound and
increment bound when it was computed, so the fallback stays within them. With no previous plan it
brakes at the increment bounds. Failures and fallbacks are counted.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from controllers.ndmpc import NO_STABILITY_BOUND, NdmpcProblem, NdmpcSettings, NdmpcSolution

STABILITY_SLACK_TOL = 1e-6  # slack above which the soft stability constraint counts as relaxed
STUCK_SPEED = 0.05  # fraction of v_max below which a vehicle far from its slot counts as stuck
STUCK_ERROR = 0.5  # formation units from the slot beyond which a stopped vehicle is stuck
MULTISTART_GAIN = 0.9  # another start replaces the first only if it costs 10 % less


@dataclass
class FormctrlStats:
    """Counters of one agent's FORMCTRL."""

    solves: int = 0
    failures: int = 0
    fallbacks: int = 0
    stability_relaxed: int = 0
    evasions: int = 0  #: samples (22) could not hold, solved with the evasive problem
    solve_ms: list[float] = field(default_factory=list)


def ndmpc_problems(settings: NdmpcSettings) -> tuple:
    """The ND-MPC problems FORMCTRL solves, built once and shared by a fleet (they hold no state).

    Returns
    -------
    relaxed, constrained, evasive : NdmpcProblem, NdmpcProblem or None, NdmpcProblem or None
        Without the stability constraint (20); with it (None when ``settings.stability`` is
        "off"); the evasive problem (None for a vehicle that can stop).
    """
    off = dataclasses.replace(settings, stability="off")
    return (
        NdmpcProblem(off),
        NdmpcProblem(settings) if settings.stability != "off" else None,
        None if settings.can_stop else NdmpcProblem(off, evasive=True),
    )


class FormationController:
    """FORMCTRL of one agent: the ND-MPC with its memory and its fallback.

    Parameters
    ----------
    settings : NdmpcSettings
        The ND-MPC settings; ``settings.stability`` chooses how (20) is treated:
        ``"hard"`` enforces it whenever it can be met and otherwise solves without it (counted as
        ``stability_relaxed``), ``"soft"`` penalises its violation, ``"off"`` leaves it out.
    problems : tuple, optional
        The problems of :func:`ndmpc_problems` for ``settings`` (built here if not given).
    """

    def __init__(
        self,
        settings: NdmpcSettings,
        problems: tuple[NdmpcProblem, NdmpcProblem | None, NdmpcProblem | None] | None = None,
    ):
        self.settings = settings
        self.mode = settings.stability
        self.relaxed, self.constrained, self.evasive = problems or ndmpc_problems(settings)
        self.p = settings.horizon
        self.stats = FormctrlStats()
        self.plan: np.ndarray | None = None  # last plan, for k-1 ... k+p-2 at the next sample
        self._prediction: np.ndarray | None = None
        self._context = None  # (leader, d_ref) the plan was made for
        self._stable_ok = False
        self.u_last = np.zeros(3)
        self.u_before_last = np.zeros(3)
        self._duals: dict[int, tuple] = {}  # last multipliers of each problem, a warm start

    def note_applied(self, u: np.ndarray) -> None:
        """Record the control actually applied this sample (it may differ when LOWCTRL failed)."""
        self.u_before_last, self.u_last = self.u_last, np.asarray(u, float)

    def forget_plan(self) -> None:
        """Drop the plan (after a fault stopped the vehicle the plan no longer describes it)."""
        self.plan, self._prediction, self._stable_ok = None, None, False
        self._duals.clear()

    def step(
        self,
        leader: int,
        d: np.ndarray,
        d_ref: np.ndarray,
        leader_plan: np.ndarray,
        neighbours: np.ndarray,
        neighbour_plans: np.ndarray | None = None,
        neighbour_trust: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Compute the control for this sample.

        Returns
        -------
        u : ndarray (3,)
            The control to apply now.
        plan : ndarray (p, 3)
            The predicted controls to broadcast (u first).
        """
        context = (leader, tuple(np.round(d_ref, 9)))
        r_k = NO_STABILITY_BOUND
        if (
            self.constrained is not None
            and self._stable_ok
            and self.plan is not None
            and context == self._context
        ):
            r_k = self.constrained.stability_bound(
                d, d_ref, self.u_last, self.u_before_last, self.plan, self._prediction, leader_plan
            )
        self._context = context
        sol = self._solve(d, d_ref, leader_plan, r_k, neighbours, neighbour_plans, neighbour_trust)
        self.stats.solves += 1
        if self.evasive is not None and not sol.success:
            sol = self._evade(d, d_ref, leader_plan, neighbours, neighbour_plans, neighbour_trust)
        if sol.success and np.all(np.isfinite(sol.plan)):
            self.plan, self._prediction, self._stable_ok = sol.plan, sol.prediction, True
            return sol.plan[0].copy(), sol.plan.copy()
        self.stats.failures += 1
        self.stats.fallbacks += 1
        self._stable_ok = False
        if self.plan is not None:
            self.plan = np.vstack([self.plan[1:], self.plan[-1:]])
        else:
            self.plan = np.tile(self._brake(), (self.p, 1))
        self._prediction = None
        return self.plan[0].copy(), self.plan.copy()

    def _known(self, neighbours, neighbour_plans, neighbour_trust) -> dict:
        """What every solve of this sample is given besides the displacements."""
        return dict(
            prev_plan=self.plan,
            u_last=self.u_last,
            neighbours=neighbours,
            neighbour_plans=neighbour_plans,
            neighbour_trust=neighbour_trust,
        )

    def _solve(
        self, d, d_ref, leader_plan, r_k, neighbours, neighbour_plans, neighbour_trust
    ) -> NdmpcSolution:
        kwargs = self._known(neighbours, neighbour_plans, neighbour_trust)
        if self.mode == "soft" and r_k != NO_STABILITY_BOUND:
            sol = self._warm_solve(self.constrained, d, d_ref, leader_plan, r_k=r_k, **kwargs)
            if sol.stability_violation > STABILITY_SLACK_TOL:
                self.stats.stability_relaxed += 1
            self.stats.solve_ms.append(sol.solve_ms)
            return sol
        # The relaxed optimum first: if it already meets (20) it is the constrained optimum too.
        sol = self._warm_solve(self.relaxed, d, d_ref, leader_plan, **kwargs)
        elapsed = sol.solve_ms
        if self._stuck(d, d_ref):
            sol, extra = self._multistart(sol, d, d_ref, leader_plan, kwargs)
            self._duals[id(self.relaxed)] = sol.multipliers  # those of the plan kept
            elapsed += extra
        if self.mode == "hard" and r_k != NO_STABILITY_BOUND and sol.success:
            prev = self.plan
            if self.constrained.terminal_stage(sol.plan, d, d_ref, leader_plan, prev) > r_k:
                t0 = time.perf_counter()
                feasible = self.constrained.min_terminal_stage(d, d_ref, leader_plan, prev) <= r_k
                elapsed += 1e3 * (time.perf_counter() - t0)
                hard = None
                if feasible:
                    hard = self.constrained.solve(
                        d, d_ref, leader_plan, r_k=r_k, warm_start=sol.plan, **kwargs
                    )
                    elapsed += hard.solve_ms
                if hard is not None and hard.success:
                    sol = hard
                else:
                    self.stats.stability_relaxed += 1
        self.stats.solve_ms.append(elapsed)
        return sol

    def _evade(self, d, d_ref, leader_plan, neighbours, neighbour_plans, neighbour_trust):
        """Solve the evasive problem, for a sample where the ND-MPC found no plan.

        From the shifted plan first; if that fails, from plans that turn away to either side
        (with a neighbour dead ahead, a straight start is a saddle the solver does not leave);
        if that fails too (a neighbour with a known plan too close to keep d from), with no
        neighbour's plan trusted: the least approach on the first move alone.
        """
        kwargs = self._known(neighbours, neighbour_plans, neighbour_trust)
        sol = self.evasive.solve(d, d_ref, leader_plan, **kwargs)
        if sol.status.startswith("infeasible"):  # from the bounds: no first move to look for
            return sol
        self.stats.evasions += 1
        elapsed = sol.solve_ms
        untrusted = None if neighbours is None else np.zeros(len(neighbours))
        for side, trust in ((-1.0, neighbour_trust), (1.0, neighbour_trust), (1.0, untrusted)):
            if sol.success:
                break
            start = {"warm_start": self._turning_guess(side), "neighbour_trust": trust}
            sol = self.evasive.solve(d, d_ref, leader_plan, **{**kwargs, **start})
            elapsed += sol.solve_ms
        self.stats.solve_ms[-1] += elapsed
        return sol

    def _warm_solve(self, problem: NdmpcProblem, *args, **kwargs) -> NdmpcSolution:
        """Solve from the shifted plan and this problem's multipliers of the last sample."""
        sol = problem.solve(*args, multipliers=self._duals.get(id(problem)), **kwargs)
        self._duals[id(problem)] = sol.multipliers
        return sol

    def _stuck(self, d, d_ref) -> bool:
        """Stopped far from the slot: the collision constraints may hold it in a local minimum."""
        s = self.settings
        slow = self.u_last[0] <= s.v_min + STUCK_SPEED * (s.v_max - s.v_min)
        return bool(slow and np.hypot(*(d[:2] - d_ref[:2])) > STUCK_ERROR)

    def _multistart(self, sol, d, d_ref, leader_plan, kwargs):
        """Solve again from plans that turn away to either side first; keep the cheapest.

        Two vehicles that block each other are a local minimum of the non-convex collision
        constraints that a warm start from the (stopped) previous plan does not leave.
        """
        elapsed = 0.0
        for side in (-1.0, 1.0):
            guess = self._turning_guess(side)
            other = self.relaxed.solve(d, d_ref, leader_plan, warm_start=guess, **kwargs)
            elapsed += other.solve_ms
            # a clear improvement only: near-equal local minima must not flip on rounding
            if other.success and (not sol.success or other.cost < MULTISTART_GAIN * sol.cost):
                sol = other
        return sol, elapsed

    def _turning_guess(self, side: float) -> np.ndarray:
        """A plan turning to ``side`` (+1 left) as hard as the bounds allow, then going on.

        Two samples at the slowest speed, turning; then the middle speed, straight.
        """
        s, p = self.settings, self.p
        guess = np.tile([0.5 * (s.v_min + s.v_max), 0.0, 0.0], (p, 1))
        w = self.u_last[2]
        for h in range(min(2, p)):
            w = np.clip(w + side * s.dw_max, -s.w_max, s.w_max)
            guess[h] = [s.v_min, 0.0, w]
        return guess

    def _brake(self) -> np.ndarray:
        """Slow down and stop turning as fast as the increment bounds allow."""
        s = self.settings
        target = np.clip(np.zeros(3), s.lower, s.upper)
        step = np.clip(target - self.u_last, -s.max_increment, s.max_increment)
        return np.clip(self.u_last + step, s.lower, s.upper)
