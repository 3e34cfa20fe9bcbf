"""The ND-MPC problem of one control agent (paper §4.2, eqs. 18-22), built once with CasADi.

Agent i with leader j predicts its displacement d = d^{ji} (the leader seen from i's frame) over
p samples with the formation vector model (3)-(4), driven by its own controls and the leader's
predicted controls (received over the LAN one sample late), and minimises

    J = sum_h <d_{k+h} - d̄>² + mu |u_{k+h-1} - ū_{k+h-1}|² + sigma |Δu_{k+h-1}|²
        + eta sum_{h<p} |u_{k+h-1|k} - u_{k+h-1|k-1}|²                        (19)

with <e>² = rho_x e_x² + rho_y e_y² + rho_theta sin²(e_theta / 2)                (18)

and ū the control the effort is measured from (``settings.effort``): zero in the paper's (19)
(``"absolute"``), or the control that holds the slot, d_{k+h} = d̄, given the leader's predicted
control (``"slot"``). The paper's zero brakes every vehicle a little: a follower that must fly
faster than V0 (outside a turn, or beside a leader that is itself beside its own) settles behind
its slot by an amount that grows with its speed and adds up down the tree; measured from the
slot's own control, the effort still damps the manoeuvres but no longer biases the steady state.

subject to the bounds (1a) and increment bounds (1b), a collision constraint on the first move
against the nearest vehicles, and the stability constraint (20)-(21) on the last control of the
shifted previous plan (hard, soft as an exact L1 penalty, or off).

**Collision.** ``settings.collision`` chooses the first move's constraint:

- ``"paper"``: (22) as printed. The first move keeps d + √2·max speed from where each neighbour
  is now: the neighbour is assumed still and the margin covers any move it makes.
- ``"reachable"`` (default): the first move keeps d + ``collision_margin`` from every position
  the neighbour can reach in its own move, all along both moves. A neighbour's move runs along
  its heading (eq. 2) at a speed within its increment bound of the last control it applied
  (from its broadcast plan) or, if it may stop, as low as zero; that set is sampled and the
  distance inflated by the samples' spacing, so it holds between them too. (22)'s disk of
  radius √2·v̄ is the same set when nothing is known of the neighbour: it is safe for the same
  reason and lets a follower sit a spacing of d + v̄ behind its leader instead of
  d + √2·v̄ + its leader's move.

Either way, a neighbour already closer may not come closer on the first move. Beyond the first
move, neighbours whose plans are fresh are predicted with them and the same distance is kept
softly (an exact L1 penalty), so that a plan steers round a vehicle in time instead of running
into the first-move constraint again at every sample.

A vehicle that cannot stop (a glider: v_min > 0) cannot always keep the first-move constraint:
a neighbour ahead comes closer whatever it does. The *evasive* variant (``evasive=True``) is for
those samples. Its first move keeps from each neighbour, all along the move, what the best
admissible move keeps (at most the constraint's distance; at most d + margin from a neighbour
whose plan is known), and every neighbour whose plan is known is kept at that distance, hard,
along its predicted path over the whole horizon. With no neighbour's plan trusted it has only
the first-move constraints, which the best move meets: it is then always feasible.

The problem is a CasADi ``nlpsol`` with every changing quantity a parameter, so each sample costs
one call and no rebuild. ``settings.solver`` picks the backend: ``"ipopt"`` (IPOPT, the reference)
or ``"sqp"`` (an SQP method with qpOASES and compiled functions, with an IPOPT rescue; see
:mod:`controllers.compiled_sqp`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import casadi as ca
import numpy as np

from controllers.compiled_sqp import Bounds, CompiledSqp, bind_buffers

NO_NEIGHBOUR = 1.0e3  # formation units: where unused collision-constraint slots are parked
NO_STABILITY_BOUND = 1.0e9  # r_k when the stability constraint does not apply this sample
OUT_OF_RANGE = "the last control is farther from the bounds than one increment"
EVASIVE_GRID = 21  # first moves tried per admissible control range by the evasive problem
#: Fractions of the first move at which the evasive problem checks the clearance: a move that
#: ends clear may pass through a neighbour close ahead on its way.
EVASIVE_ALONG = (0.25, 0.5, 0.75, 1.0)
#: The same for the "reachable" constraint of the ordinary problem.
REACHABLE_ALONG = (1.0 / 3.0, 2.0 / 3.0, 1.0)
REACH_SAMPLES = 3  # speeds sampled over the range a neighbour's next move can take
#: A neighbour already closer may come this fraction closer on the first move ("reachable"),
#: down to CREEP_FLOOR times the collision distance: a vehicle that can stop then keeps a first
#: move of some length, not a single point, which the solvers do not find reliably.
CREEP = 1e-3
CREEP_FLOOR = 1.01
#: With "reachable" the plans keep this times the collision distance (plus the margin): a
#: plan that keeps d exactly ends a hair inside it once rounded.
KEEP_FACTOR = 1.02
COMFORT = 2.0  #: the plans beyond the first move keep this times the keep distance, lightly
COMFORT_PENALTY = 1.0e2  #: the weight of that (formation units squared)
COLLISIONS = ("reachable", "paper")
EFFORTS = ("absolute", "slot")
MERIT_VIOLATION = 1.0e4  #: weight of a start's constraint violations in its merit
EVASIVE_PENALTY = 1.0e4  #: weight of the evasive problem's clearance beyond the first move


def safety_distance(collision_distance, v_min, v_max, s_min, s_max) -> float:
    """Right-hand side of (22): d + sqrt(2) max(|v_min|, |s_min|, |v_max|, |s_max|).

    Two vehicles that keep it apart cannot meet within d in one move, whatever each does.
    """
    speed = max(abs(v_min), abs(s_min), abs(v_max), abs(s_max))
    return float(collision_distance + np.sqrt(2.0) * speed)


def _frozen(values) -> np.ndarray:
    out = np.array(values, dtype=float)
    out.flags.writeable = False
    return out


@dataclass(frozen=True)
class NdmpcSettings:
    """Settings of one agent's ND-MPC problem (the paper's Table 1 and the solver).

    All speeds are normalised (a movement per sample) and lengths in formation units.
    """

    horizon: int
    v_min: float
    v_max: float
    s_min: float
    s_max: float
    w_max: float
    dv_max: float
    ds_max: float
    dw_max: float
    rho_x: float
    rho_y: float
    rho_theta: float
    mu: float
    sigma: float
    eta: float
    collision_distance: float
    stability: str = "soft"
    stability_penalty: float = 1.0e3
    neighbours: int = 4
    max_iter: int = 100
    solver: str = "ipopt"  #: "ipopt", or "sqp" (fast SQP, see controllers/compiled_sqp.py)
    collision: str = "reachable"  #: the first move's constraint: "reachable" or "paper" (22)
    #: distance the plans keep beyond the collision distance ("reachable" only), for the plant's
    #: and the navigation's departure from eq. (2) over a sample
    collision_margin: float = 0.0
    #: the largest decrease of v per sample, when slower than the increase (a glider's speed
    #: through the water decays after its pump has moved); None: dv_max
    dv_brake: float | None = None
    #: weight of the later-step clearance's exact L1 penalty (formation units squared); None:
    #: 1e4 with "reachable", where a plan must not run through what its next first move will
    #: have to keep clear of, 1e2 with "paper"
    clearance_penalty: float | None = None
    #: what mu's effort is measured from: zero ("absolute", (19) as printed) or the control that
    #: holds the slot given the leader's ("slot")
    effort: str = "slot"

    @classmethod
    def from_scenario(cls, mpc) -> NdmpcSettings:
        """Build from a scenario's ``[mpc]`` section (:class:`uuvsim.scenario.MPC`)."""
        fields = cls.__dataclass_fields__
        return cls(**{k: getattr(mpc, k) for k in fields})

    @cached_property
    def lower(self) -> np.ndarray:
        """Lower bounds of (v, s, w) (read-only)."""
        return _frozen([self.v_min, self.s_min, -self.w_max])

    @cached_property
    def upper(self) -> np.ndarray:
        """Upper bounds of (v, s, w) (read-only)."""
        return _frozen([self.v_max, self.s_max, self.w_max])

    @cached_property
    def max_increment(self) -> np.ndarray:
        """Increment bounds of (v, s, w) per sample (read-only)."""
        return _frozen([self.dv_max, self.ds_max, self.dw_max])

    @cached_property
    def max_decrement(self) -> np.ndarray:
        """The largest decrease of (v, s, w) per sample, (1b) with the braking bound."""
        brake = self.dv_max if self.dv_brake is None else self.dv_brake
        return _frozen([brake, self.ds_max, self.dw_max])

    @cached_property
    def can_stop(self) -> bool:
        """Whether the bounds admit no movement at all (a glider's v_min > 0 does not)."""
        return bool(np.all(self.lower[:2] <= 0.0) and np.all(self.upper[:2] >= 0.0))

    @cached_property
    def clearance_weight(self) -> float:
        """The weight of the later-step clearance's penalty (see ``clearance_penalty``)."""
        if self.clearance_penalty is not None:
            return self.clearance_penalty
        return 1.0e4 if self.collision == "reachable" else 1.0e2

    @cached_property
    def max_speed(self) -> float:
        """max(|v_min|, |s_min|, |v_max|, |s_max|), as in (22)."""
        return max(abs(self.v_min), abs(self.s_min), abs(self.v_max), abs(self.s_max))

    @cached_property
    def safety_distance(self) -> float:
        """Right-hand side of (22), :func:`safety_distance` of these settings."""
        return safety_distance(
            self.collision_distance, self.v_min, self.v_max, self.s_min, self.s_max
        )

    @cached_property
    def keep_distance(self) -> float:
        """The distance the plans keep from every position a neighbour can reach.

        (22)'s safety distance for ``collision = "paper"``; d + the margin otherwise.
        """
        if self.collision == "paper":
            return self.safety_distance
        return KEEP_FACTOR * self.collision_distance + self.collision_margin

    @cached_property
    def plan_clearances(self) -> list[tuple[float, float]]:
        """The distances the plans keep beyond the first move, softly, with their weights.

        With "reachable": the keep distance, weighted so that a plan does not run through what
        its next first moves will have to keep clear of, and COMFORT times it, weighted
        lightly: a fleet whose plans aim at the keep distance ends in clusters of vehicles that
        block one another, but one that may not pass closer than the comfort distance cannot
        change places. With (22) as printed, its safety distance.
        """
        if self.collision == "paper":
            return [(self.safety_distance, self.clearance_weight)]
        import os

        if os.environ.get("UUV_NOCOMFORT"):
            return [(self.keep_distance, self.clearance_weight)]
        return [
            (self.keep_distance, self.clearance_weight),
            (COMFORT * self.keep_distance, COMFORT_PENALTY),
        ]

    @cached_property
    def slot_spacing(self) -> float:
        """The closest two slots of a formation may be and still be held.

        The formation moves at up to v_max; a follower behind a leader keeps d + margin from
        where the leader's move can take it. With (22) as printed, the safety distance.
        """
        if self.collision == "paper":
            return self.safety_distance
        return self.keep_distance + self.v_max

    def next_move_range(self, last: np.ndarray | None, age: int) -> tuple[np.ndarray, np.ndarray]:
        """The (v, s, w) a vehicle with these bounds can apply ``age`` samples after ``last``.

        Within ``age`` increments of ``last`` (the bounds if it is unknown), and no movement at
        all if the vehicle can stop: a fault stops it at once. ``age = 0`` is a movement known
        exactly (a vehicle in fault says what it does).
        """
        if last is not None and age == 0:
            return np.array(last, dtype=float), np.array(last, dtype=float)
        lower, upper = self.lower.tolist(), self.upper.tolist()
        if last is None:
            lo, hi = lower, upper
        else:
            step = [max(age, 1) * x for x in self.max_increment.tolist()]
            down = [max(age, 1) * x for x in self.max_decrement.tolist()]
            last = [float(u) for u in last]
            bounds = zip(last, down, lower, upper, strict=True)
            lo = [min(max(u - d, a), b) for u, d, a, b in bounds]
            hi = [min(max(u + d, a), b) for u, d, a, b in zip(last, step, lo, upper, strict=True)]
        if self.can_stop:
            lo = [min(lo[0], 0.0), min(lo[1], 0.0), lo[2]]
            hi = [max(hi[0], 0.0), max(hi[1], 0.0), hi[2]]
        lo, hi = np.array(lo), np.array(hi)
        return lo, hi


@dataclass
class NdmpcSolution:
    """The result of one solve."""

    plan: np.ndarray  #: (p, 3) controls u_{k|k} ... u_{k+p-1|k}
    prediction: np.ndarray  #: (p+1, 3) displacements d_k ... d_{k+p}
    cost: float
    success: bool
    status: str
    stability_violation: float  #: slack of the soft stability constraint (0 when it holds)
    solve_ms: float
    #: how far the plan falls short of the keep distance beyond the first move (squared
    #: formation units, summed over the neighbours; 0 when it keeps it)
    clearance_violation: float = 0.0
    #: (lam_x, lam_g) at the solution; pass them to the next sample's solve as a warm start
    multipliers: tuple[np.ndarray, np.ndarray] | None = None


@dataclass(frozen=True, eq=False)
class Situation:
    """What an agent knows when it poses its ND-MPC problem at sample k (formation units).

    Attributes
    ----------
    d : ndarray (3,)
        Current displacement d^{ji}_k (leader seen from this vehicle).
    d_ref : ndarray (3,)
        Desired displacement d̄^{ji}.
    leader_plan : ndarray (p, 3)
        Leader's predicted controls for k ... k+p-1.
    prev_plan : ndarray (p, 3), optional
        Own plan from k-1 (for k-1 ... k+p-2); default: all ``u_last``.
    u_last : ndarray (3,), optional
        Control applied at k-1; default zeros.
    neighbours : ndarray (q, 3), optional
        Other vehicles' configurations in this vehicle's frame; the nearest
        ``settings.neighbours`` enter the collision constraint.
    neighbour_plans : ndarray (q, p, 3), optional
        Their predicted controls for k ... k+p-1; default: they stay where they are.
    neighbour_trust : ndarray (q,), optional
        The weight of the clearance kept from each neighbour's predicted path beyond the
        first move: 1 where its predicted controls are fresh, less where they are a guess (a
        stale plan), 0 for none (only the first-move constraint holds for it); default all
        1. The evasive problem keeps the neighbours of weight 1 clear, hard.
    r_k : float
        The stability bound (21); the default switches the constraint off for this sample.
    neighbour_moves : ndarray (q, 2, 3), optional
        Per neighbour the lowest and highest (v, s, w) its next move can take
        (:meth:`NdmpcSettings.next_move_range`); default any within the bounds.
    """

    d: np.ndarray
    d_ref: np.ndarray
    leader_plan: np.ndarray
    prev_plan: np.ndarray | None = None
    u_last: np.ndarray | None = None
    neighbours: np.ndarray | None = None
    neighbour_plans: np.ndarray | None = None
    neighbour_trust: np.ndarray | None = None
    r_k: float = NO_STABILITY_BOUND
    neighbour_moves: np.ndarray | None = None

    def own_past(self, p: int) -> tuple[np.ndarray, np.ndarray]:
        """``(prev_plan, u_last)`` with their defaults filled in, for a horizon of ``p``."""
        u_last = np.zeros(3) if self.u_last is None else np.asarray(self.u_last, float)
        prev_plan = np.tile(u_last, (p, 1)) if self.prev_plan is None else self.prev_plan
        return prev_plan, u_last


def nearest(neighbours: np.ndarray, m: int) -> np.ndarray:
    """Indices of the ``m`` nearest of ``neighbours`` (rows starting x, y), nearest first.

    The ones the collision constraint takes; ties keep their order.
    """
    xy = np.asarray(neighbours, float)[:, :2]
    return np.argsort(np.einsum("ij,ij->i", xy, xy), kind="stable")[:m]


class _InPlace:
    """A CasADi function of dense inputs evaluated on its own arrays, for the hot path.

    A plain call converts every argument to and from CasADi's matrices (some 30 µs for the
    slacks below); this evaluates the same function on NumPy arrays in place. The inputs are
    taken flat, in CasADi's column-major order.
    """

    def __init__(self, function: ca.Function):
        dense = [function.sparsity_in(i).is_dense() for i in range(function.n_in())]
        if not all(dense) or not function.sparsity_out(0).is_dense():
            raise ValueError(f"{function.name()}: dense inputs and output expected")
        self._in = [np.zeros(function.nnz_in(i)) for i in range(function.n_in())]
        self._out = np.zeros(function.nnz_out(0))
        self._buffer, self._eval = bind_buffers(function, self._in, [self._out])

    def __call__(self, *args: np.ndarray) -> np.ndarray:
        for a, value in zip(self._in, args, strict=True):
            if np.size(value) != a.size:  # a[:] = value would broadcast a scalar silently
                raise ValueError(f"expected {a.size} values, got {np.size(value)}")
            a[:] = value
        self._eval()
        return self._out.copy()


def _rot(a):
    c, s = ca.cos(a), ca.sin(a)
    return c, s


def slot_control(ul, d_ref):
    """The control that keeps d = d_ref over a step while the leader applies ``ul``.

    Solves (3)-(4) for d_{k+1} = d_k = d_ref: the heading rate is the leader's, and the
    translation is the leader's seen from the slot plus what the slot's offset sweeps as the
    pair turns (a slot beside its leader flies faster on the outside of a turn). Works on CasADi
    symbols and on numpy arrays alike.
    """
    lib = ca if isinstance(ul, (ca.SX, ca.MX)) else np
    ct, st = lib.cos(d_ref[2]), lib.sin(d_ref[2])
    cw, sw = lib.cos(ul[2]), lib.sin(ul[2])
    dx, dy = d_ref[0], d_ref[1]
    vx = ct * ul[0] - st * ul[1] + dx - (cw * dx - sw * dy)
    vy = st * ul[0] + ct * ul[1] + dy - (sw * dx + cw * dy)
    if lib is ca:
        return ca.vertcat(vx, vy, ul[2])
    return np.array([vx, vy, ul[2]])


def _half_move(u):
    """Half of a control's translation and none of its turn: the move's midpoint (eq. 2)."""
    return ca.vertcat(0.5 * u[0], 0.5 * u[1], 0)


def _formation_step(d, u, ul):
    """Eq. (3)-(4) in CasADi: d+ = T(w)(d - u + T^{-1}(theta^{ji}) ul)."""
    ct, st = _rot(d[2])
    # T^{-1}(theta) ul = (c ul_x - s ul_y, s ul_x + c ul_y, ul_w)
    ex = d[0] - u[0] + ct * ul[0] - st * ul[1]
    ey = d[1] - u[1] + st * ul[0] + ct * ul[1]
    eth = d[2] - u[2] + ul[2]
    cw, sw = _rot(u[2])
    return ca.vertcat(cw * ex + sw * ey, -sw * ex + cw * ey, eth)


class _Symbols:
    """The decision variables and parameters of one problem, as CasADi symbols.

    ``points`` neighbours' positions per neighbour the first move is checked against, each at
    its fraction ``along[i]`` of the move.
    """

    def __init__(self, p: int, m: int, along: tuple[float, ...], samples: int):
        self.p, self.m = p, m
        self.along = tuple(a for a in along for _ in range(samples))  # per point of a neighbour
        self.points = len(self.along)
        self.U = ca.SX.sym("U", 3, p)
        self.d0 = ca.SX.sym("d0", 3)
        self.d_ref = ca.SX.sym("d_ref", 3)
        self.UL = ca.SX.sym("UL", 3, p)  # leader's predicted controls for k ... k+p-1
        self.Uprev = ca.SX.sym("Uprev", 3, p)  # own plan from k-1, for k-1 ... k+p-2
        self.u_last = ca.SX.sym("u_last", 3)  # control applied at k-1
        self.nb_pose = ca.SX.sym("nb_pose", 3, m)  # neighbours' configurations in own frame
        self.nb_plan = ca.SX.sym("nb_plan", 3 * p, m)  # their predicted controls
        self.nb_points = ca.SX.sym("nb_points", 2, m * self.points)  # first-move check points
        self.nb_clearance = ca.SX.sym("nb_clearance", m * self.points)  # squared, per point
        self.nb_trust = ca.SX.sym("nb_trust", m)  # weight of the clearance from each one's path
        self.r_k = ca.SX.sym("r_k", 1)  # stability bound (21)
        self.params = ca.vertcat(
            self.d0,
            self.d_ref,
            ca.vec(self.UL),
            ca.vec(self.Uprev),
            self.u_last,
            ca.vec(self.nb_pose),
            ca.vec(self.nb_plan),
            ca.vec(self.nb_points),
            self.nb_clearance,
            self.nb_trust,
            self.r_k,
        )


class _Clearance(NamedTuple):
    """A distance kept from a neighbour beyond the first move, softly (one slack)."""

    seen: list  #: the neighbour as seen at each checked point of the later moves
    distance: float
    weight: object  #: the slack's weight (a CasADi expression of the trust)
    keeps: bool  #: whether it is the keep distance (what the next first moves must keep)
    always: bool = False  #: whether it is kept whatever the trust


class _Constraints:
    """Constraint expressions with their bounds, in the order they are added."""

    def __init__(self):
        self.g, self.lb, self.ub = [], [], []

    def add(self, expr, lb: float, ub: float = ca.inf) -> None:
        """Add ``lb <= expr <= ub``."""
        self.g.append(expr)
        self.lb.append(lb)
        self.ub.append(ub)


class NdmpcProblem:
    """One agent's ND-MPC, built once and solved with parameters each sample.

    Parameters
    ----------
    settings : NdmpcSettings
        Horizon, bounds, weights, collision constraint and solver options.
    ipopt_options : dict, optional
        Extra CasADi/IPOPT options for the IPOPT solves (the backend, or the fast backend's rescue).
    evasive : bool
        Build the evasive variant, for the samples where the first-move constraint cannot hold
        (see the module docstring); it needs ``settings.stability == "off"``.

    Examples
    --------
    >>> s = NdmpcSettings(5, 0, .5, 0, 0, 1, .35, 0, .7, 10, 10, 1, .4, 1, 1, .5)
    >>> mpc = NdmpcProblem(s)
    >>> sol = mpc.solve(Situation(d=np.array([1.5, -1, 0]), d_ref=np.array([1, -1, 0]),
    ...                           leader_plan=np.tile([.2, 0, 0], (5, 1))))
    >>> bool(sol.success), bool(sol.plan[0, 0] > 0.2)
    (True, True)
    """

    def __init__(
        self, settings: NdmpcSettings, ipopt_options: dict | None = None, evasive: bool = False
    ):
        if evasive and settings.stability != "off":
            raise ValueError("the evasive problem has no stability constraint: stability='off'")
        if settings.collision not in COLLISIONS:
            raise ValueError(
                f"unknown collision constraint {settings.collision!r}: expected "
                f"{' or '.join(map(repr, COLLISIONS))}"
            )
        if settings.effort not in EFFORTS:
            raise ValueError(
                f"unknown effort {settings.effort!r}: expected {' or '.join(map(repr, EFFORTS))}"
            )
        self.settings = s = settings
        self.evasive = evasive
        self.p, self.m = s.horizon, s.neighbours
        reachable = s.collision == "reachable"
        along = EVASIVE_ALONG if evasive else REACHABLE_ALONG if reachable else (1.0,)
        self._speeds = REACH_SAMPLES if reachable else 1
        self._sways = REACH_SAMPLES if reachable and s.s_max > s.s_min else 1
        self.sym = sym = _Symbols(self.p, self.m, along, self._speeds * self._sways)
        self._along = np.array(sym.along)
        self._fractions = sorted(set(along))
        starts = [0.0, *self._fractions[:-1]]
        self._gap = max(b - a for a, b in zip(starts, self._fractions, strict=True))
        self._speed_steps = np.linspace(0.0, 1.0, self._speeds).tolist()
        self._sway_steps = np.linspace(0.0, 1.0, self._sways).tolist()

        g = _Constraints()
        cost = self._tracking_cost(g)
        x, cost, shortfall = self._collision(g, cost)
        self._has_slack = s.stability == "soft"
        if s.stability != "off":
            x, cost, worst = self._stability(g, x, cost)
            shortfall += worst  # per slack, the smallest value that satisfies its constraints
        self._lbg, self._ubg = np.array(g.lb, float), np.array(g.ub, float)
        self._bounds(evasive)
        self._build_solver(x, cost, g, ipopt_options)
        # The smallest slacks that satisfy their constraints at a guess: starting the solver there
        # saves the SQP method iterations spent recovering from a needlessly infeasible start.
        self._slacks_at = _InPlace(
            ca.Function("slacks_at", [sym.U, sym.params], [ca.vertcat(*shortfall)])
        )
        self._merit_at = _InPlace(self._merit(x, cost, g, shortfall))

    def _merit(self, x, cost, g: _Constraints, shortfall) -> ca.Function:
        """The cost of a plan with its slacks at their least, plus its violations, weighted.

        What a plan is worth as a start: a local optimum no better than a simple plan (braking,
        or going straight to the slot) sits in the wrong basin.
        """
        sym = self.sym
        x_at = ca.vertcat(ca.vec(sym.U), *shortfall)
        gs = ca.substitute(ca.vertcat(*g.g), x, x_at)
        lb, ub = np.array(g.lb, float), np.array(g.ub, float)
        over = ca.sum1(ca.fmax(0, ca.DM(lb) - gs) + ca.fmax(0, gs - ca.DM(np.minimum(ub, 1e20))))
        value = ca.substitute(cost, x, x_at) + MERIT_VIOLATION * over
        return ca.Function("merit", [sym.U, sym.params], [value])

    # -- the problem, part by part -------------------------------------------------------------
    def _disp_cost(self, d):
        s, e = self.settings, d - self.sym.d_ref
        return s.rho_x * e[0] ** 2 + s.rho_y * e[1] ** 2 + s.rho_theta * ca.sin(e[2] / 2) ** 2

    def _effort(self, u, ul):
        """|u - ū|² of (19): ū = 0 (the paper) or the slot's control given the leader's ``ul``."""
        if self.settings.effort == "slot":
            return ca.sumsqr(u - slot_control(ul, self.sym.d_ref))
        return ca.sumsqr(u)

    def _tracking_cost(self, g: _Constraints):
        """The cost (19) over the horizon, with the increment bounds (1b) as constraints."""
        s, sym = self.settings, self.sym
        cost, d, prev_u = 0, sym.d0, sym.u_last
        inc, dec = s.max_increment, s.max_decrement
        for h in range(self.p):
            u = sym.U[:, h]
            d = _formation_step(d, u, sym.UL[:, h])
            du = u - prev_u
            effort = s.mu * self._effort(u, sym.UL[:, h])
            cost += self._disp_cost(d) + effort + s.sigma * ca.sumsqr(du)
            if h < self.p - 1:
                cost += s.eta * ca.sumsqr(u - sym.Uprev[:, h + 1])
            for i in range(3):
                g.add(du[i], -dec[i], inc[i])
            prev_u = u
        return cost

    def _collision(self, g: _Constraints, cost):
        """Per neighbour: its first-move check points, then its clearance beyond the first move.

        Returns the decision variables (the controls, and the clearance slacks of the ordinary
        problem), the cost with their penalties, and each slack's least satisfying value; the
        slacks' upper bounds go to ``self._slack_caps``.
        """
        sym = self.sym
        x, shortfall, self._slack_caps, self._keep_slacks = ca.vec(sym.U), [], [], []
        for j in range(self.m):
            for i in range(j * sym.points, (j + 1) * sym.points):
                a = sym.along[i % sym.points]
                reach = sym.nb_points[:, i] - a * sym.U[:2, 0]
                g.add(ca.sumsqr(reach) - sym.nb_clearance[i], 0.0)
            if self.evasive:
                slack = ca.SX.sym(f"evade{j}")
                shortfall.append(self._evasive_horizon(g, j, slack))
                self._slack_caps.append(self.settings.keep_distance**2)
                self._keep_slacks.append((j, True, False))
                cost += EVASIVE_PENALTY * slack
                x = ca.vertcat(x, slack)
                continue
            for c in self._later_clearances(j):
                slack = ca.SX.sym(f"clear{j}_{len(self._slack_caps)}")
                worst = 0
                for e in c.seen:
                    g.add(ca.sumsqr(e[:2]) - c.distance**2 + slack, 0.0)
                    worst = ca.fmax(worst, c.distance**2 - ca.sumsqr(e[:2]))
                shortfall.append(worst)
                self._slack_caps.append(c.distance**2)
                self._keep_slacks.append((j, c.keeps, c.always))
                cost += c.weight * slack
                x = ca.vertcat(x, slack)
        return x, cost, shortfall

    def _later_clearances(self, j: int) -> list[_Clearance]:
        """Beyond the first move, the distances kept from neighbour j, softly, with their weights.

        Along j's predicted path, each of ``plan_clearances`` (weighted by the
        trust in its plan; the keep distance, what the next first moves will have to keep,
        from any neighbour planned round at all, and halfway through each move as well: the
        first move is checked all along). A neighbour that can stop is also kept clear of where
        it would be if it stopped at the start of each step, as the first move of that step
        will have to be (a plan that ran through that spot would be blocked again at every
        sample); and, whatever the trust, the second move keeps clear of where it is now: a
        vehicle too fast to brake in one sample must not be planned into a neighbour that
        stops, or that gives way.
        """
        s, sym = self.settings, self.sym
        reachable = s.collision == "reachable"
        stops = reachable and s.can_stop
        still = ca.SX.zeros(3)
        dn, ends, mids = sym.nb_pose[:, j], [], []
        for h in range(self.p - 1):
            dn = _formation_step(dn, sym.U[:, h], sym.nb_plan[3 * h : 3 * h + 3, j])
            own, theirs = sym.U[:, h + 1], sym.nb_plan[3 * h + 3 : 3 * h + 6, j]
            ends.append(_formation_step(dn, own, theirs))
            if reachable:  # halfway: half of each translation, before the turns
                mids.append(_formation_step(dn, _half_move(own), _half_move(theirs)))
            if stops:
                ends.append(_formation_step(dn, own, still))
                mids.append(_formation_step(dn, _half_move(own), still))
        trust = sym.nb_trust[j]
        out = []
        for i, (distance, weight) in enumerate(s.plan_clearances):
            if reachable and i == 0:
                out.append(
                    _Clearance(ends + mids, distance, weight * ca.if_else(trust > 0, 1, 0), True)
                )
            else:
                out.append(_Clearance(ends, distance, weight * trust, distance <= s.keep_distance))
        if stops:
            first = _formation_step(sym.nb_pose[:, j], sym.U[:, 0], still)
            now = [_formation_step(first, sym.U[:, 1], still)]
            now.append(_formation_step(first, _half_move(sym.U[:, 1]), still))
            out.append(_Clearance(now, s.keep_distance, s.clearance_weight, True, always=True))
        return out

    def _evasive_horizon(self, g: _Constraints, j: int, slack):
        """Along neighbour j's path, if trusted, the keep distance (an exact L1 penalty).

        For a neighbour the first move must come closer to, what that move keeps from it: the
        plan turns away instead of running on. Where the bounds cannot keep even that (a glider
        heading for a stopped vehicle close ahead), the penalty makes it turn away as hard as
        they allow. Returns the slack's least satisfying value.
        """
        s, sym = self.settings, self.sym
        keep = (s.collision_distance if s.collision == "paper" else s.keep_distance) ** 2
        k = sym.points
        least = ca.fmin(keep, ca.mmin(sym.nb_clearance[j * k : (j + 1) * k]))
        dn, worst = sym.nb_pose[:, j], 0
        seen = []
        for h in range(self.p):
            own, theirs = sym.U[:, h], sym.nb_plan[3 * h : 3 * h + 3, j]
            if h and s.collision == "reachable":  # halfway too: a move may jump through it
                seen.append(_formation_step(dn, _half_move(own), _half_move(theirs)))
            dn = _formation_step(dn, own, theirs)
            seen.append(dn)
        for e in seen:
            g.add(sym.nb_trust[j] * (ca.sumsqr(e[:2]) - least) + slack, 0.0)
            worst = ca.fmax(worst, sym.nb_trust[j] * (least - ca.sumsqr(e[:2])))
        return worst

    def _stability(self, g: _Constraints, x, cost):
        """(20): the terminal stage of the shifted previous plan completed by the new last control.

        Hard, or soft with an exact L1 penalty on its violation.
        """
        s, sym, p = self.settings, self.sym, self.p
        dc = sym.d0
        for h in range(p - 1):
            dc = _formation_step(dc, sym.Uprev[:, h + 1], sym.UL[:, h])
        dc = _formation_step(dc, sym.U[:, p - 1], sym.UL[:, p - 1])
        terminal = (
            self._disp_cost(dc)
            + s.mu * self._effort(sym.U[:, p - 1], sym.UL[:, p - 1])
            + s.sigma * ca.sumsqr(sym.U[:, p - 1] - sym.Uprev[:, p - 1])
        )
        worst = []
        if s.stability == "soft":
            slack = ca.SX.sym("slack", 1)
            worst.append(ca.fmax(0, terminal - sym.r_k))
            g.add(terminal - sym.r_k - slack, -ca.inf, 0.0)
            cost += s.stability_penalty * slack
            x = ca.vertcat(x, slack)
        else:
            g.add(terminal - sym.r_k, -ca.inf, 0.0)
        self._terminal_problem(terminal)
        return x, cost, worst

    def _terminal_problem(self, terminal) -> None:
        """The smallest left side of (20) over the last control alone (see min_terminal_stage)."""
        s, sym, p = self.settings, self.sym, self.p
        u_tail = ca.SX.sym("u_tail", 3)
        terminal_of_tail = ca.substitute(terminal, sym.U[:, p - 1], u_tail)
        tail_params = ca.vertcat(sym.d0, sym.d_ref, ca.vec(sym.UL), ca.vec(sym.Uprev))
        self._terminal = ca.Function(
            "terminal", [sym.U, sym.d0, sym.d_ref, sym.UL, sym.Uprev], [terminal]
        )
        tail_nlp = {"x": u_tail, "p": tail_params, "f": terminal_of_tail}
        tail_opts = {
            "print_time": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.max_iter": 50,
        }
        if s.solver == "sqp":
            self._tail_solver = CompiledSqp(
                f"ndmpc_tail_p{p}",
                tail_nlp,
                Bounds(s.lower, s.upper, [], []),
                rescue_options=tail_opts,
            )
        else:
            self._tail_solver = ca.nlpsol("terminal_min", "ipopt", tail_nlp, tail_opts)

    def _bounds(self, evasive: bool) -> None:
        """Bounds of the controls (1a) and of the slacks."""
        s, p = self.settings, self.p
        slacks = np.array(self._slack_caps)
        lbx = np.concatenate([np.tile(s.lower, p), np.zeros(len(slacks))])
        # a clearance slack never needs more than its distance squared; the bound keeps the SQP
        # steps finite where a slack costs nothing (a neighbour without a fresh plan)
        ubx = np.concatenate([np.tile(s.upper, p), slacks])
        if self._has_slack:
            lbx, ubx = np.append(lbx, 0.0), np.append(ubx, np.inf)
        self._lbx, self._ubx = lbx, ubx

    def _build_solver(self, x, cost, g: _Constraints, ipopt_options) -> None:
        s, sym, p = self.settings, self.sym, self.p
        nlp = {"x": x, "p": sym.params, "f": cost, "g": ca.vertcat(*g.g)}
        opts = {
            "print_time": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.max_iter": s.max_iter,
            "ipopt.tol": 1e-8,
            "ipopt.warm_start_init_point": "yes",
            "ipopt.mu_init": 1e-3,
            **(ipopt_options or {}),
        }
        # Rollout of the prediction model, which the SQP backend returns with its solution
        D = [sym.d0]
        for h in range(p):
            D.append(_formation_step(D[-1], sym.U[:, h], sym.UL[:, h]))
        if s.solver == "sqp":
            kind = "evasive" if self.evasive else s.stability
            self._solver = None
            self._fast = CompiledSqp(
                f"ndmpc_{s.collision}_{kind}_p{p}_m{self.m}_k{sym.points}",
                nlp,
                Bounds(self._lbx, self._ubx, self._lbg, self._ubg),
                extras=[ca.horzcat(*D)],
                # IPOPT relaxes bounds by 1e-8, which the L1 slacks turn into a cost error
                rescue_options={**opts, "ipopt.bound_relax_factor": 0.0},
            )
        elif s.solver == "ipopt":
            self._fast = None
            self._solver = ca.nlpsol("ndmpc", "ipopt", nlp, opts)
        else:
            raise ValueError(f"unknown ND-MPC solver {s.solver!r}: expected 'ipopt' or 'sqp'")

    def clear_memory(self) -> None:
        """Forget what earlier solves left in the solver (qpOASES' hot start), as if new."""
        if self._fast is not None:
            self._fast.clear_memory()

    # -- figures of the problem on floats --------------------------------------------------------
    def terminal_stage(self, plan, d, d_ref, leader_plan, prev_plan) -> float:
        """Left side of (20) for ``plan``'s last control (needs stability != 'off')."""
        return float(self._terminal(plan.T, d, d_ref, leader_plan.T, prev_plan.T))

    def min_terminal_stage(self, d, d_ref, leader_plan, prev_plan) -> float:
        """Smallest left side of (20) any last control within the bounds reaches.

        If it exceeds r_k the stability constraint cannot be met this sample.
        """
        params = np.concatenate([d, d_ref, leader_plan.ravel(), prev_plan.ravel()])
        if isinstance(self._tail_solver, CompiledSqp):
            x0 = np.clip(prev_plan[-1], self.settings.lower, self.settings.upper)
            return self._tail_solver.solve(x0, params).f
        out = self._tail_solver(
            x0=prev_plan[-1], p=params, lbx=self.settings.lower, ubx=self.settings.upper
        )
        return float(out["f"])

    def predict(self, d: np.ndarray, plan: np.ndarray, leader_plan: np.ndarray) -> np.ndarray:
        """Displacements d_k ... d_{k+p} under ``plan`` and ``leader_plan``, shape (p+1, 3).

        :func:`uuvsim.kinematics.formation_step` over the horizon, written out on floats: it
        runs for every agent at every sample, and NumPy's scalar operations cost more than the
        arithmetic (the same operations in the same order: the same values).
        """
        dx, dy, dth = np.asarray(d, float).tolist()
        out = [(dx, dy, dth)]
        own, lead = np.asarray(plan, float).tolist(), np.asarray(leader_plan, float).tolist()
        for (ux, uy, uw), (lx, ly, lw) in zip(own[: self.p], lead[: self.p], strict=True):
            ct, st = math.cos(dth), math.sin(dth)
            ex = dx - ux + ct * lx - st * ly
            ey = dy - uy + st * lx + ct * ly
            cw, sw = math.cos(uw), math.sin(uw)
            dx, dy, dth = cw * ex + sw * ey, -sw * ex + cw * ey, dth - uw + lw
            out.append((dx, dy, dth))
        return np.array(out)

    def displacement_cost(self, d: np.ndarray, d_ref: np.ndarray) -> float:
        """<d - d̄>² of eq. (18)."""
        s = self.settings
        e0, e1, e2 = (
            a - b
            for a, b in zip(
                np.asarray(d, float).tolist(), np.asarray(d_ref, float).tolist(), strict=True
            )
        )
        heading = s.rho_theta * math.sin(e2 / 2) ** 2
        return s.rho_x * e0**2 + s.rho_y * e1**2 + heading

    def stability_bound(
        self,
        d: np.ndarray,
        d_ref: np.ndarray,
        u_last: np.ndarray,
        u_before_last: np.ndarray,
        prev_plan: np.ndarray,
        prev_prediction: np.ndarray,
        leader_plan: np.ndarray,
    ) -> float:
        """r_k of eq. (21), from what the agent knows at sample k.

        Parameters
        ----------
        d, d_ref : ndarray (3,)
            The displacement now and its desired value.
        u_last, u_before_last : ndarray (3,)
            Controls applied at k-1 and k-2.
        prev_plan : ndarray (p, 3)
            The optimal plan computed at k-1 (for k-1 ... k+p-2).
        prev_prediction : ndarray (p+1, 3)
            The displacements predicted at k-1 (for k-1 ... k+p-1).
        leader_plan : ndarray (p, 3)
            The leader's predicted controls now available for k ... k+p-1.
        """
        s = self.settings
        effort = u_last
        if s.effort == "slot":  # the leader's control at k-1 is not kept: its plan's first
            effort = u_last - slot_control(np.asarray(leader_plan[0], float), d_ref)
        r = (
            self.displacement_cost(d, d_ref)
            + s.mu * float(effort @ effort)
            + s.sigma * float((u_last - u_before_last) @ (u_last - u_before_last))
        )
        candidate = np.vstack([prev_plan[1:], prev_plan[-1:]])
        now = self.predict(d, candidate, leader_plan)  # d_{k|k} ... with the shifted plan
        for h in range(self.p):
            r -= self.displacement_cost(now[h], d_ref) - self.displacement_cost(
                prev_prediction[h + 1], d_ref
            )
        return r

    # -- the first move's clearances -------------------------------------------------------------
    def check_points(
        self, nb_pose: np.ndarray, moves: np.ndarray, u_last: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Where each neighbour can be during the first move, and the distance kept from each.

        Parameters
        ----------
        nb_pose : ndarray (m, 3)
            The neighbours' configurations in this vehicle's frame (parked ones far away).
        moves : ndarray (m, 2, 3)
            Per neighbour the lowest and highest (v, s, w) its next move can take.
        u_last : ndarray (3,)
            This vehicle's last control, for the reach of its own move.

        Returns
        -------
        points : ndarray (m * K, 2)
            The neighbours' positions checked, each at its fraction of the move
            (:attr:`along`), K per neighbour.
        keep : ndarray (m * K,)
            The squared distance to keep from each, before the clamp for neighbours that are
            already closer.
        """
        s, sym, m = self.settings, self.sym, self.m
        if s.collision == "paper":  # the neighbour as it is now, at the safety distance
            points = np.repeat(nb_pose[:, :2], sym.points, axis=0)
            return points, np.full(len(points), s.safety_distance**2)
        lo, hi = self._first_move_range(u_last)
        own = math.hypot(max(abs(lo[0]), abs(hi[0])), max(abs(lo[1]), abs(hi[1])))
        fractions, gap = self._fractions, self._gap
        keep0 = s.keep_distance**2
        points, keep = [], []
        # on Python floats: a few dozen points per solve of every agent
        for (x, y, th), ((v0, s0, _), (v1, s1, _)) in zip(
            nb_pose.tolist(), moves.tolist(), strict=True
        ):
            c, sn = math.cos(th), math.sin(th)
            v = [v0 + (v1 - v0) * f for f in self._speed_steps]
            w = [s0 + (s1 - s0) * f for f in self._sway_steps]
            grid = [(a, b) for a in v for b in w]
            move = [(c * a - sn * b, sn * a + c * b) for a, b in grid]
            reach = max(math.hypot(a, b) for a, b in grid)
            # the distance holds between the points too: half their spacing in each direction
            # (time along the moves, the neighbour's speed and its sway)
            spacing = (
                (gap * (own + reach) / 2) ** 2
                + ((v1 - v0) / max(self._speeds - 1, 1) / 2) ** 2
                + ((s1 - s0) / max(self._sways - 1, 1) / 2) ** 2
            )
            for f in fractions:
                points.extend((x + f * mx, y + f * my) for mx, my in move)
            keep.extend([keep0 + spacing] * sym.points)
        return np.array(points).reshape(m * sym.points, 2), np.array(keep)

    def _first_move_clearance(self, points: np.ndarray, keep: np.ndarray, u_last: np.ndarray):
        """Squared distances the first move must keep, and why no first move can.

        ``keep``, or for a point already closer its present distance (the move may not bring
        it closer; with "reachable", a :data:`CREEP` closer, but not below the collision
        distance times :data:`CREEP_FLOOR`). A vehicle that cannot stop cannot keep a
        neighbour dead ahead at its present distance: the problem is infeasible then, which
        the corner of the admissible (v, s) box farthest from the point shows without a solve.
        (Points are judged one at a time: the check finds most infeasible problems, not all.)

        Returns
        -------
        clearance : ndarray (m * K,)
            Squared distance per point.
        infeasible : str
            Empty if some admissible first move keeps each point's clearance taken alone, else
            why none does.
        """
        s = self.settings
        strict = (1.0 - 1e-9) ** 2
        now = np.einsum("ij,ij->i", points, points)
        if s.collision == "reachable":
            floor = (CREEP_FLOOR * s.collision_distance) ** 2
            closer = np.where(
                now > floor, np.maximum(now * (1.0 - CREEP) ** 2, floor), now * strict
            )
        else:
            closer = now * strict
        clearance = np.minimum(keep, closer)
        lo, hi = self._first_move_range(u_last)
        if any(a > b for a, b in zip(lo, hi, strict=True)):
            return clearance, OUT_OF_RANGE
        a = np.tile(self._along, self.m)
        lo2, hi2 = np.array(lo[:2]), np.array(hi[:2])
        # the corner of the box of first moves farthest from each point
        far = np.where(
            np.abs(points - a[:, None] * lo2) >= np.abs(points - a[:, None] * hi2), lo2, hi2
        )
        if np.any(((points - a[:, None] * far) ** 2).sum(axis=1) < clearance):
            return clearance, "no admissible first move keeps a neighbour clear"
        return clearance, ""

    def _first_move_range(self, u_last: np.ndarray) -> tuple[list[float], list[float]]:
        """The admissible (v, s, w) of the first move: the bounds, within one increment."""
        s = self.settings
        lo = np.maximum(s.lower, u_last - s.max_decrement).tolist()
        hi = np.minimum(s.upper, u_last + s.max_increment).tolist()
        return lo, hi

    def _evasive_clearance(self, nb, points, trust, clearance, u_last) -> np.ndarray:
        """First-move clearances of the evasive problem (the range must not be empty).

        The admissible (v, s) box of the first move is searched on a grid for the move that
        falls least short of every point's clearance, each at its fraction of the move; each
        neighbour is then held to the least that move keeps from its points (at most their
        clearance), so that move meets every first-move constraint. A neighbour whose plan is
        known is held to at most the keep distance (d + margin): the problem keeps that from it
        over the horizon instead.
        """
        s = self.settings
        lo, hi = self._first_move_range(u_last)
        surge, sway = np.meshgrid(
            np.linspace(lo[0], hi[0], EVASIVE_GRID),
            np.linspace(lo[1], hi[1], EVASIVE_GRID if hi[1] > lo[1] else 1),
            indexing="ij",
        )
        moves = np.stack([surge.ravel(), sway.ravel()], axis=1)
        along = np.tile(self._along, self.m)
        k = self.sym.points
        # (moves, points): the squared distance of each move to each point at its fraction
        kept = ((points[None, :, :] - along[None, :, None] * moves[:, None, :]) ** 2).sum(axis=2)
        # per neighbour the least over its points: a move is judged all along its way
        best = np.argmax((kept - clearance).reshape(len(moves), self.m, k).min(axis=2).min(axis=1))
        least = kept[best].reshape(self.m, k).min(axis=1)
        out = np.minimum(clearance, np.repeat(least, k) * (1.0 - 1e-6) ** 2)
        known = np.repeat((trust > 0) & (nb[:, 0] < NO_NEIGHBOUR), k)
        keep = s.collision_distance if s.collision == "paper" else s.keep_distance
        out[known] = np.minimum(out[known], keep**2)
        return out

    def _parameters(self, situation: Situation, prev_plan, u_last) -> tuple[np.ndarray, str]:
        """The parameter vector of a solve, and why no first move can keep clear ('' if one can)."""
        s, p, m = self.settings, self.p, self.m
        neighbours, neighbour_trust = situation.neighbours, situation.neighbour_trust
        neighbour_plans, neighbour_moves = situation.neighbour_plans, situation.neighbour_moves
        nb = np.zeros((m, 3))
        nb[:, :2] = NO_NEIGHBOUR
        nbu = np.zeros((m, p, 3))
        trust = np.zeros(m)
        moves = np.tile(np.stack(s.next_move_range(None, 1)), (m, 1, 1))
        if neighbours is not None and len(neighbours) and m:
            neighbours = np.asarray(neighbours, float)
            order = nearest(neighbours, m)
            nb[: len(order)] = neighbours[order]
            if neighbour_plans is not None:
                nbu[: len(order)] = np.asarray(neighbour_plans, float)[order]
            given = np.ones(len(neighbours)) if neighbour_trust is None else neighbour_trust
            trust[: len(order)] = np.asarray(given, float)[order]
            if neighbour_moves is not None:
                moves[: len(order)] = np.asarray(neighbour_moves, float)[order]
        if self.evasive:
            trust = (trust >= 1.0).astype(float)
        points, keep = self.check_points(nb, moves, u_last)
        first_move, infeasible = self._first_move_clearance(points, keep, u_last)
        if self.evasive and infeasible != OUT_OF_RANGE:
            first_move = self._evasive_clearance(nb, points, trust, first_move, u_last)
            infeasible = ""
        params = np.concatenate(
            [
                situation.d,
                situation.d_ref,
                situation.leader_plan.ravel(),
                prev_plan.ravel(),
                u_last,
                nb.ravel(),
                nbu.ravel(),
                points.ravel(),
                first_move,
                trust,
                [situation.r_k],
            ]
        )
        return params, infeasible

    def _run(self, x0: np.ndarray, params: np.ndarray, multipliers):
        """One solve on the backend: (x, cost, success, status, prediction or None, duals, ms)."""
        t0 = time.perf_counter()
        lam_x0, lam_g0 = (None, None) if multipliers is None else multipliers
        if self._fast is not None:
            outcome = self._fast.solve(x0, params, lam_x0, lam_g0)
            solve_ms = 1e3 * (time.perf_counter() - t0)
            xs, cost, success, status = outcome.x, outcome.f, outcome.success, outcome.status
            prediction = outcome.extras[0].T
            duals = (outcome.lam_x, outcome.lam_g)
        else:
            warm = {} if multipliers is None else {"lam_x0": lam_x0, "lam_g0": lam_g0}
            out = self._solver(
                x0=x0, p=params, lbx=self._lbx, ubx=self._ubx, lbg=self._lbg, ubg=self._ubg, **warm
            )
            solve_ms = 1e3 * (time.perf_counter() - t0)
            stats = self._solver.stats()
            xs, cost = np.asarray(out["x"]).ravel(), float(out["f"])
            success, status = bool(stats["success"]), str(stats["return_status"])
            prediction = None
            duals = (np.asarray(out["lam_x"]).ravel(), np.asarray(out["lam_g"]).ravel())
        return xs, cost, success, status, prediction, duals, solve_ms

    def _trust_of(self, params: np.ndarray) -> np.ndarray:
        """The neighbours' trust weights within a parameter vector (just before r_k)."""
        return params[-1 - self.m : -1]

    def merits(self, plans: list[np.ndarray], situation: Situation) -> np.ndarray:
        """The merit of each of ``plans`` as a start (see :meth:`_merit`) in ``situation``.

        Infinite if no first move can keep clear.
        """
        p = self.p
        params, infeasible = self._parameters(situation, *situation.own_past(p))
        if infeasible:
            return np.full(len(plans), np.inf)
        lo, hi = self._lbx[: 3 * p], self._ubx[: 3 * p]
        return np.array([self._merit_at(np.clip(u.ravel(), lo, hi), params)[0] for u in plans])

    def solve(
        self,
        situation: Situation,
        warm_start: np.ndarray | None = None,
        multipliers: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> NdmpcSolution:
        """Solve the problem for what the agent knows now.

        Parameters
        ----------
        situation : Situation
            The displacements, the leader's plan, the own past and the neighbours.
        warm_start : ndarray (p, 3), optional
            Initial guess; default the shifted previous plan.
        multipliers : (ndarray, ndarray), optional
            Multipliers to start from, as the previous sample's :class:`NdmpcSolution` holds them;
            in closed loop they cut the SQP backend's iterations severalfold.
        """
        p = self.p
        t0 = time.perf_counter()
        d, leader_plan = situation.d, situation.leader_plan
        prev_plan, u_last = situation.own_past(p)
        params, infeasible = self._parameters(situation, prev_plan, u_last)
        if warm_start is None:
            warm_start = np.vstack([prev_plan[1:], prev_plan[-1:]])
        params_trust = self._trust_of(params)
        x0 = np.clip(warm_start.ravel(), self._lbx[: 3 * p], self._ubx[: 3 * p])
        if infeasible:  # a failed solve, found without a solver's effort
            plan = x0.reshape(p, 3)
            return NdmpcSolution(
                plan=plan,
                prediction=self.predict(d, plan, leader_plan),
                cost=np.inf,
                success=False,
                status=f"infeasible: {infeasible}",
                stability_violation=0.0,
                solve_ms=1e3 * (time.perf_counter() - t0),
            )
        slacks = self._slacks_at(x0, params)  # x0 is U (3, p) in column-major order
        x0 = np.append(x0, np.clip(slacks, self._lbx[3 * p :], self._ubx[3 * p :]))
        xs, cost, success, status, prediction, duals, solve_ms = self._run(x0, params, multipliers)
        plan = xs[: 3 * p].reshape(p, 3)
        slack = float(xs[-1]) if self._has_slack else 0.0
        clear = xs[3 * p : 3 * p + len(self._keep_slacks)]
        violation = sum(
            float(c)
            for c, (j, keeps, always) in zip(clear, self._keep_slacks, strict=True)
            if keeps and (always or params_trust[j] > 0)
        )
        return NdmpcSolution(
            plan=plan,
            prediction=self.predict(d, plan, leader_plan) if prediction is None else prediction,
            cost=cost,
            success=success,
            status=status,
            stability_violation=max(slack, 0.0),
            solve_ms=solve_ms,
            clearance_violation=max(violation, 0.0),
            multipliers=duals if success else None,
        )
