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

A solve can fail (IPOPT gives up, or no plan meets the collision constraints). A vehicle that can
stop then brakes at its increment bounds: every neighbour keeps clear of all its next move can be,
stopping included, so braking is safe without a plan. With (22) as printed (``collision =
"paper"``), or for a vehicle that cannot stop, it applies the next control of its previous plan,
shifted by one sample: that plan met every bound and increment bound when it was computed, so the
fallback stays within them; with no previous plan it brakes. Failures and fallbacks are counted.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from controllers.ndmpc import (
    NO_STABILITY_BOUND,
    NdmpcProblem,
    NdmpcSettings,
    NdmpcSolution,
    Situation,
)

STABILITY_SLACK_TOL = 1e-6  # slack above which the soft stability constraint counts as relaxed
CLEARANCE_TOL = 1e-6  # a plan falling this short of the keep distance (squared) runs into one
STUCK_SPEED = 0.05  # fraction of v_max below which a vehicle far from its slot counts as stuck
STUCK_ERROR = 0.5  # formation units from the slot beyond which a stopped vehicle is stuck

MULTISTART_GAIN = 0.98  # another start replaces the first only if it costs 2 % less


@dataclass
class FormctrlStats:
    """Counters of one agent's FORMCTRL."""

    solves: int = 0
    failures: int = 0
    fallbacks: int = 0
    stability_relaxed: int = 0
    evasions: int = 0  #: samples (22) could not hold, solved with the evasive problem
    deadlock_breaks: int = 0  #: samples a vehicle found boxed in was given way to
    solve_ms: list[float] = field(default_factory=list)


def ndmpc_problems(settings: NdmpcSettings) -> tuple:
    """The ND-MPC problems FORMCTRL solves, built once and shared by a fleet.

    A problem keeps no agent's data, only its solver's hot start (qpOASES starts each QP from
    the last working set), so every agent may use it; see ``NdmpcProblem.clear_memory``.

    Returns
    -------
    relaxed, constrained, evasive : NdmpcProblem, NdmpcProblem or None, NdmpcProblem or None
        Without the stability constraint (20); with it (None when ``settings.stability`` is
        "off"); the evasive problem (with (22) as printed, None for a vehicle that can stop:
        (22) can always be kept by stopping).
    """
    off = dataclasses.replace(settings, stability="off")
    evades = settings.collision == "reachable" or not settings.can_stop
    return (
        NdmpcProblem(off),
        NdmpcProblem(settings) if settings.stability != "off" else None,
        NdmpcProblem(off, evasive=True) if evades else None,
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
        neighbour_moves: np.ndarray | None = None,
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
        situation = Situation(
            d,
            d_ref,
            leader_plan,
            prev_plan=self.plan,
            u_last=self.u_last,
            neighbours=neighbours,
            neighbour_plans=neighbour_plans,
            neighbour_trust=neighbour_trust,
            neighbour_moves=neighbour_moves,
        )
        sol = self._solve(situation, r_k)
        self.stats.solves += 1
        if self.evasive is not None and not sol.success:
            sol = self._evade(situation)
        if sol.success and np.all(np.isfinite(sol.plan)):
            self.plan, self._prediction, self._stable_ok = sol.plan, sol.prediction, True
            return sol.plan[0].copy(), sol.plan.copy()
        self.stats.failures += 1
        self.stats.fallbacks += 1
        self._stable_ok = False
        s = self.settings
        if self.plan is not None and not (s.can_stop and s.collision == "reachable"):
            self.plan = np.vstack([self.plan[1:], self.plan[-1:]])
        else:
            # every neighbour keeps clear of all this vehicle's next move can be, stopping
            # included: braking is the move that needs no plan to be safe
            self.plan = self._braking_plan()
        self._prediction = None
        return self.plan[0].copy(), self.plan.copy()

    def _solve(self, situation: Situation, r_k: float) -> NdmpcSolution:
        # soft (20): the problem with its penalty; otherwise the relaxed optimum first (if it
        # already meets a hard (20) it is the constrained optimum too)
        soft = self.mode == "soft" and r_k != NO_STABILITY_BOUND
        problem = self.constrained if soft else self.relaxed
        posed = dataclasses.replace(situation, r_k=r_k) if soft else situation
        sol = self._warm_solve(problem, posed)
        elapsed = sol.solve_ms
        d, d_ref, leader_plan = situation.d, situation.d_ref, situation.leader_plan
        starts = self._plain_starts(d, d_ref)
        stuck = self._stuck(d, d_ref)
        if stuck or sol.clearance_violation > CLEARANCE_TOL:
            # held still, or a plan that runs into a neighbour: the other ways round it too
            starts += [self._turning_guess(-1.0), self._turning_guess(1.0)]
        sol, extra = self._multistart(problem, sol, starts, posed, stuck)
        if extra:
            self._duals[id(problem)] = sol.multipliers  # those of the plan kept
            elapsed += extra
        if soft:
            if sol.stability_violation > STABILITY_SLACK_TOL:
                self.stats.stability_relaxed += 1
            self.stats.solve_ms.append(elapsed)
            return sol
        if self.mode == "hard" and r_k != NO_STABILITY_BOUND and sol.success:
            prev = self.plan
            if self.constrained.terminal_stage(sol.plan, d, d_ref, leader_plan, prev) > r_k:
                t0 = time.perf_counter()
                feasible = self.constrained.min_terminal_stage(d, d_ref, leader_plan, prev) <= r_k
                elapsed += 1e3 * (time.perf_counter() - t0)
                hard = None
                if feasible:
                    hard = self.constrained.solve(
                        dataclasses.replace(situation, r_k=r_k), warm_start=sol.plan
                    )
                    elapsed += hard.solve_ms
                if hard is not None and hard.success:
                    sol = hard
                else:
                    self.stats.stability_relaxed += 1
        self.stats.solve_ms.append(elapsed)
        return sol

    def _evade(self, situation: Situation):
        """Solve the evasive problem, for a sample where the ND-MPC found no plan.

        From the shifted plan first; if that fails, from plans that turn away to either side
        (with a neighbour dead ahead, a straight start is a saddle the solver does not leave);
        if that fails too (a neighbour with a known plan too close to keep d from), with no
        neighbour's plan trusted: the least approach on the first move alone.
        """
        sol = self.evasive.solve(situation)
        if sol.status.startswith("infeasible"):  # from the bounds: no first move to look for
            return sol
        self.stats.evasions += 1
        elapsed = sol.solve_ms
        neighbours, trusted = situation.neighbours, situation.neighbour_trust
        untrusted = None if neighbours is None else np.zeros(len(neighbours))
        for side, trust in ((-1.0, trusted), (1.0, trusted), (1.0, untrusted)):
            if sol.success:
                break
            sol = self.evasive.solve(
                dataclasses.replace(situation, neighbour_trust=trust),
                warm_start=self._turning_guess(side),
            )
            elapsed += sol.solve_ms
        self.stats.solve_ms[-1] += elapsed
        return sol

    def _warm_solve(self, problem: NdmpcProblem, situation: Situation) -> NdmpcSolution:
        """Solve from the shifted plan and this problem's multipliers of the last sample."""
        sol = problem.solve(situation, multipliers=self._duals.get(id(problem)))
        self._duals[id(problem)] = sol.multipliers
        return sol

    def _stuck(self, d, d_ref) -> bool:
        """Stopped far from the slot: the collision constraints may hold it in a local minimum."""
        s = self.settings
        slow = self.u_last[0] <= s.v_min + STUCK_SPEED * (s.v_max - s.v_min)
        return bool(slow and np.hypot(*(d[:2] - d_ref[:2])) > STUCK_ERROR)

    def _plain_starts(self, d, d_ref) -> list[np.ndarray]:
        """Plans to judge a solution by: braking (if the vehicle can stop), going to its slot."""
        starts = [self._slot_guess(d, d_ref)]
        if self.settings.can_stop:
            starts.insert(0, self._braking_plan())
        return starts

    def _multistart(self, problem, sol, starts, situation: Situation, every=False):
        """Solve again from other starts where they promise a clearly cheaper plan.

        From ``every`` start for a vehicle stopped far from its slot.
        A warm start from the previous plan can sit in the wrong basin of the non-convex
        problem: a plan made before a neighbour stopped, two vehicles that block each other,
        a slot abeam or astern, which a unicycle reaches only by turning first. Each start's
        merit (its cost, its slacks at their least, its violations weighted) is evaluated
        without a solve; the problem is solved again only from starts whose merit beats the
        solution (a start that turns first is a poor plan and may still lead to the best
        one: a stopped vehicle tries them all), and a plan replaces it only if it costs clearly
        less (near-equal local minima must not flip on rounding).
        """
        elapsed = 0.0
        t0 = time.perf_counter()
        merit = problem.merits(starts, situation)
        elapsed += 1e3 * (time.perf_counter() - t0)
        for i in np.argsort(merit):
            if sol.success and merit[i] >= MULTISTART_GAIN * sol.cost and not every:
                break
            other = problem.solve(situation, warm_start=starts[i])
            elapsed += other.solve_ms
            if other.success and (not sol.success or other.cost < MULTISTART_GAIN * sol.cost):
                sol = other
        return sol, elapsed

    def _slot_guess(self, d: np.ndarray, d_ref: np.ndarray) -> np.ndarray:
        """A plan that turns toward the slot as fast as the bounds allow, then goes to it.

        The slot is where the leader, seen at ``d``, would be seen at ``d_ref``: the leader's
        position less the desired displacement turned into the leader's heading.
        """
        s, p = self.settings, self.p
        c, sn = np.cos(d[2] - d_ref[2]), np.sin(d[2] - d_ref[2])
        target = d[:2] - np.array([c * d_ref[0] - sn * d_ref[1], sn * d_ref[0] + c * d_ref[1]])
        bearing, distance = float(np.arctan2(target[1], target[0])), float(np.hypot(*target))
        guess, heading = [], 0.0
        v, w = float(self.u_last[0]), float(self.u_last[2])
        for _ in range(p):
            turn = min(max(bearing - heading, -s.w_max), s.w_max)
            w = min(max(turn, w - s.dw_max), w + s.dw_max)
            aligned = abs(bearing - heading) < np.pi / 6
            goal = min(s.v_max, distance) if aligned else s.v_min
            v = min(max(goal, s.v_min, v - s.max_decrement[0]), s.v_max, v + s.dv_max)
            guess.append([v, 0.0, w])
            distance -= v if aligned else 0.0
            heading += w
        return np.array(guess)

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

    def _braking_plan(self) -> np.ndarray:
        """Slow down and stop turning as fast as the increment bounds allow, over the horizon."""
        s = self.settings
        lower, upper = s.lower.tolist(), s.upper.tolist()
        up, down = s.max_increment.tolist(), s.max_decrement.tolist()
        target = [min(max(0.0, a), b) for a, b in zip(lower, upper, strict=True)]
        plan, u = [], self.u_last.tolist()
        for _ in range(self.p):
            u = [
                min(max(x + min(max(t - x, -dn), d), a), b)
                for x, t, d, dn, a, b in zip(u, target, up, down, lower, upper, strict=True)
            ]
            plan.append(u)
        return np.array(plan)
