"""The ND-MPC problem of one control agent (paper §4.2, eqs. 18-22), built once with CasADi.

Agent i with leader j predicts its displacement d = d^{ji} (the leader seen from i's frame) over
p samples with the formation vector model (3)-(4), driven by its own controls and the leader's
predicted controls (received over the LAN one sample late), and minimises

    J = sum_h <d_{k+h} - d̄>² + mu |u_{k+h-1}|² + sigma |Δu_{k+h-1}|²
        + eta sum_{h<p} |u_{k+h-1|k} - u_{k+h-1|k-1}|²                        (19)

with <e>² = rho_x e_x² + rho_y e_y² + rho_theta sin²(e_theta / 2)                (18)

subject to the bounds (1a) and increment bounds (1b), the collision constraint (22) on the first
move against the nearest vehicles, and the stability constraint (20)-(21) on the last control of
the shifted previous plan. The stability constraint can be hard, soft (an exact L1 penalty on its
violation, so it holds whenever it can) or off.

A vehicle that cannot stop (a glider: v_min > 0) cannot always meet (22): a neighbour ahead
inside the safety distance comes closer whatever it does. The *evasive* variant of the problem
(``evasive=True``) is for those samples. Its first move keeps from each neighbour, all along the
move, what the best admissible move keeps (at most (22)'s distance; at most the collision
distance d from a neighbour whose plan is known), and every neighbour whose plan is known is kept
at d, hard, along its predicted path over the whole horizon. With no neighbour's plan trusted it
has only the first-move constraints, which the best move meets: it is then always feasible.

The problem is a CasADi ``nlpsol`` with every changing quantity a parameter, so each sample costs
one call and no rebuild. ``settings.solver`` picks the backend: ``"ipopt"`` (IPOPT, the reference)
or ``"sqp"`` (an SQP method with qpOASES and compiled functions, with an IPOPT rescue; see
:mod:`controllers.compiled_sqp`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from controllers.compiled_sqp import CompiledSqp, bind_buffers

NO_NEIGHBOUR = 1.0e3  # formation units: where unused collision-constraint slots are parked
NO_STABILITY_BOUND = 1.0e9  # r_k when the stability constraint does not apply this sample
CLEARANCE_PENALTY = 1.0e2  # weight of the later-step clearance slack (formation units squared)
OUT_OF_RANGE = "the last control is farther from the bounds than one increment"
EVASIVE_GRID = 21  # first moves tried per admissible control range by the evasive problem
#: Fractions of the first move at which the evasive problem checks the clearance: a move that
#: ends clear may pass through a neighbour close ahead on its way.
EVASIVE_ALONG = (0.25, 0.5, 0.75, 1.0)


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

    @classmethod
    def from_scenario(cls, mpc) -> NdmpcSettings:
        """Build from a scenario's ``[mpc]`` section (:class:`uuvsim.scenario.MPC`)."""
        fields = cls.__dataclass_fields__
        return cls(**{k: getattr(mpc, k) for k in fields})

    @property
    def lower(self) -> np.ndarray:
        """Lower bounds of (v, s, w)."""
        return np.array([self.v_min, self.s_min, -self.w_max])

    @property
    def upper(self) -> np.ndarray:
        """Upper bounds of (v, s, w)."""
        return np.array([self.v_max, self.s_max, self.w_max])

    @property
    def max_increment(self) -> np.ndarray:
        """Increment bounds of (v, s, w) per sample."""
        return np.array([self.dv_max, self.ds_max, self.dw_max])

    @property
    def can_stop(self) -> bool:
        """Whether the bounds admit no movement at all (a glider's v_min > 0 does not)."""
        return bool(np.all(self.lower[:2] <= 0.0) and np.all(self.upper[:2] >= 0.0))

    @property
    def safety_distance(self) -> float:
        """Right-hand side of (22): d + sqrt(2) max(|v_min|, |s_min|, |v_max|, |s_max|)."""
        vmax = max(abs(self.v_min), abs(self.s_min), abs(self.v_max), abs(self.s_max))
        return self.collision_distance + np.sqrt(2.0) * vmax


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
    #: (lam_x, lam_g) at the solution; pass them to the next sample's solve as a warm start
    multipliers: tuple[np.ndarray, np.ndarray] | None = None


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


def _formation_step(d, u, ul):
    """Eq. (3)-(4) in CasADi: d+ = T(w)(d - u + T^{-1}(theta^{ji}) ul)."""
    ct, st = _rot(d[2])
    # T^{-1}(theta) ul = (c ul_x - s ul_y, s ul_x + c ul_y, ul_w)
    ex = d[0] - u[0] + ct * ul[0] - st * ul[1]
    ey = d[1] - u[1] + st * ul[0] + ct * ul[1]
    eth = d[2] - u[2] + ul[2]
    cw, sw = _rot(u[2])
    return ca.vertcat(cw * ex + sw * ey, -sw * ex + cw * ey, eth)


class NdmpcProblem:
    """One agent's ND-MPC, built once and solved with parameters each sample.

    Parameters
    ----------
    settings : NdmpcSettings
        Horizon, bounds, weights, collision distance and solver options.
    ipopt_options : dict, optional
        Extra CasADi/IPOPT options for the IPOPT solves (the backend, or the fast backend's rescue).
    evasive : bool
        Build the evasive variant, for the samples where (22) cannot hold (see the module
        docstring); it needs ``settings.stability == "off"``.

    Examples
    --------
    >>> s = NdmpcSettings(5, 0, .5, 0, 0, 1, .35, 0, .7, 10, 10, 1, .4, 1, 1, .5)
    >>> mpc = NdmpcProblem(s)
    >>> sol = mpc.solve(d=np.array([1.5, -1, 0]), d_ref=np.array([1, -1, 0]),
    ...                 leader_plan=np.tile([.2, 0, 0], (5, 1)))
    >>> bool(sol.success), bool(sol.plan[0, 0] > 0.2)
    (True, True)
    """

    def __init__(
        self, settings: NdmpcSettings, ipopt_options: dict | None = None, evasive: bool = False
    ):
        if evasive and settings.stability != "off":
            raise ValueError("the evasive problem has no stability constraint: stability='off'")
        self.settings = s = settings
        self.evasive = evasive
        p, m = s.horizon, s.neighbours
        self.p, self.m = p, m
        U = ca.SX.sym("U", 3, p)
        slack = ca.SX.sym("slack", 1)
        d0 = ca.SX.sym("d0", 3)
        d_ref = ca.SX.sym("d_ref", 3)
        UL = ca.SX.sym("UL", 3, p)  # leader's predicted controls for k ... k+p-1
        Uprev = ca.SX.sym("Uprev", 3, p)  # own plan from k-1, for k-1 ... k+p-2
        u_last = ca.SX.sym("u_last", 3)  # control applied at k-1
        NB = ca.SX.sym("NB", 3, m)  # neighbours' configurations in own frame
        NBU = ca.SX.sym("NBU", 3 * p, m)  # neighbours' predicted controls (broadcast plans)
        NBC = ca.SX.sym("NBC", m)  # squared first-move clearance per neighbour
        NBW = ca.SX.sym("NBW", m)  # 1 where a neighbour's plan is fresh enough to plan round it
        r_k = ca.SX.sym("r_k", 1)  # stability bound (21)
        clear = ca.SX.sym("clear", m)  # slack of the later-step clearances
        params = ca.vertcat(
            d0, d_ref, ca.vec(UL), ca.vec(Uprev), u_last, ca.vec(NB), ca.vec(NBU), NBC, NBW, r_k
        )

        def disp_cost(d):
            e = d - d_ref
            return s.rho_x * e[0] ** 2 + s.rho_y * e[1] ** 2 + s.rho_theta * ca.sin(e[2] / 2) ** 2

        cost = 0
        d = d0
        prev_u = u_last
        g, lbg, ubg = [], [], []
        inc = self.settings.max_increment
        for h in range(p):
            u = U[:, h]
            d = _formation_step(d, u, UL[:, h])
            du = u - prev_u
            cost += disp_cost(d) + s.mu * ca.sumsqr(u) + s.sigma * ca.sumsqr(du)
            if h < p - 1:
                cost += s.eta * ca.sumsqr(u - Uprev[:, h + 1])
            g.append(du)
            lbg += list(-inc)
            ubg += list(inc)
            prev_u = u
        # (22): the first move keeps the safety distance from where each neighbour is now, which
        # covers any move the neighbour makes meanwhile (a hard constraint; for a neighbour that is
        # already closer, the first move may not bring it closer still, which is feasible unless
        # the vehicle cannot stop and the neighbour is ahead: solve() finds that case from the
        # bounds and reports it without a solve). Beyond the first move the neighbours are
        # predicted with their broadcast plans and the same distance is kept softly (an exact L1
        # penalty), so that the plan steers round a stopped vehicle instead of running into (22)
        # again at every sample.
        # The evasive variant instead keeps d, hard, from every neighbour with a fresh plan along
        # its predicted path, from the first move on (NBW = 0 makes the constraint 0 >= 0).
        safety = s.safety_distance
        shortfall = []  # per neighbour, the slack its later-step clearances need
        for j in range(m):
            for along in EVASIVE_ALONG if evasive else (1.0,):
                g.append(ca.sumsqr(NB[:2, j] - along * U[:2, 0]) - NBC[j])
                lbg.append(0.0)
                ubg.append(ca.inf)
            dn = NB[:, j]
            if evasive:
                for h in range(p):
                    dn = _formation_step(dn, U[:, h], NBU[3 * h : 3 * h + 3, j])
                    g.append(NBW[j] * (ca.sumsqr(dn[:2]) - s.collision_distance**2))
                    lbg.append(0.0)
                    ubg.append(ca.inf)
                continue
            worst = 0
            for h in range(p - 1):
                dn = _formation_step(dn, U[:, h], NBU[3 * h : 3 * h + 3, j])
                nxt = _formation_step(dn, U[:, h + 1], NBU[3 * h + 3 : 3 * h + 6, j])
                g.append(ca.sumsqr(nxt[:2]) - safety**2 + clear[j])
                lbg.append(0.0)
                ubg.append(ca.inf)
                worst = ca.fmax(worst, safety**2 - ca.sumsqr(nxt[:2]))
            shortfall.append(worst)
            cost += CLEARANCE_PENALTY * NBW[j] * clear[j]
        x = ca.vec(U) if evasive else ca.vertcat(ca.vec(U), clear)
        if s.stability != "off":
            # (20): terminal stage of the shifted previous plan completed by the new last control
            dc = d0
            for h in range(p - 1):
                dc = _formation_step(dc, Uprev[:, h + 1], UL[:, h])
            dc = _formation_step(dc, U[:, p - 1], UL[:, p - 1])
            terminal = (
                disp_cost(dc)
                + s.mu * ca.sumsqr(U[:, p - 1])
                + s.sigma * ca.sumsqr(U[:, p - 1] - Uprev[:, p - 1])
            )
            if s.stability == "soft":
                shortfall.append(ca.fmax(0, terminal - r_k))
                g.append(terminal - r_k - slack)
                cost += s.stability_penalty * slack
                x = ca.vertcat(x, slack)
            else:
                g.append(terminal - r_k)
            lbg.append(-ca.inf)
            ubg.append(0.0)
        self._has_slack = s.stability == "soft"
        if s.stability != "off":
            u_tail = ca.SX.sym("u_tail", 3)
            terminal_of_tail = ca.substitute(terminal, U[:, p - 1], u_tail)
            tail_params = ca.vertcat(d0, d_ref, ca.vec(UL), ca.vec(Uprev))
            self._terminal = ca.Function("terminal", [U, d0, d_ref, UL, Uprev], [terminal])
            tail_nlp = {"x": u_tail, "p": tail_params, "f": terminal_of_tail}
            tail_opts = {
                "print_time": False,
                "ipopt.print_level": 0,
                "ipopt.sb": "yes",
                "ipopt.max_iter": 50,
            }
            if s.solver == "sqp":
                self._tail_solver = CompiledSqp(
                    f"ndmpc_tail_p{p}", tail_nlp, s.lower, s.upper, [], [], rescue_options=tail_opts
                )
            else:
                self._tail_solver = ca.nlpsol("terminal_min", "ipopt", tail_nlp, tail_opts)
        nlp = {"x": x, "p": params, "f": cost, "g": ca.vertcat(*g)}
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
        self._lbg, self._ubg = np.array(lbg, float), np.array(ubg, float)
        slacks = 0 if evasive else m
        lbx = np.concatenate([np.tile(s.lower, p), np.zeros(slacks)])
        # a clearance slack never needs more than safety²; the bound keeps the SQP steps finite
        # where a slack costs nothing (a neighbour without a fresh plan)
        ubx = np.concatenate([np.tile(s.upper, p), np.full(slacks, safety**2)])
        if self._has_slack:
            lbx, ubx = np.append(lbx, 0.0), np.append(ubx, np.inf)
        self._lbx, self._ubx = lbx, ubx
        # Rollout of the prediction model, which the SQP backend returns with its solution
        D = [d0]
        for h in range(p):
            D.append(_formation_step(D[-1], U[:, h], UL[:, h]))
        if s.solver == "sqp":
            self._solver = None
            self._fast = CompiledSqp(
                f"ndmpc_{'evasive' if evasive else s.stability}_p{p}_m{m}",
                nlp,
                lbx,
                ubx,
                self._lbg,
                self._ubg,
                extras=[ca.horzcat(*D)],
                # IPOPT relaxes bounds by 1e-8, which the L1 slacks turn into a cost error
                rescue_options={**opts, "ipopt.bound_relax_factor": 0.0},
            )
        elif s.solver == "ipopt":
            self._fast = None
            self._solver = ca.nlpsol("ndmpc", "ipopt", nlp, opts)
        else:
            raise ValueError(f"unknown ND-MPC solver {s.solver!r}: expected 'ipopt' or 'sqp'")
        # The smallest slacks that satisfy their constraints at a guess: starting the solver there
        # saves the SQP method iterations spent recovering from a needlessly infeasible start.
        self._slacks_at = _InPlace(ca.Function("slacks_at", [U, params], [ca.vertcat(*shortfall)]))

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
        r = (
            self.displacement_cost(d, d_ref)
            + s.mu * float(u_last @ u_last)
            + s.sigma * float((u_last - u_before_last) @ (u_last - u_before_last))
        )
        candidate = np.vstack([prev_plan[1:], prev_plan[-1:]])
        now = self.predict(d, candidate, leader_plan)  # d_{k|k} ... with the shifted plan
        for h in range(self.p):
            r -= self.displacement_cost(now[h], d_ref) - self.displacement_cost(
                prev_prediction[h + 1], d_ref
            )
        return r

    def _first_move_clearance(self, nb: np.ndarray, u_last: np.ndarray):
        """Squared distances (22) asks the first move to keep, and why no first move can.

        The safety distance, or for a neighbour already closer its present distance (the move
        may not bring it closer). A vehicle that cannot stop cannot keep a neighbour dead ahead
        at its present distance: the problem is infeasible then, which the corner of the
        admissible (v, s) box farthest from the neighbour shows without a solve. (Neighbours
        are judged one at a time: the check finds most infeasible problems, not all.)

        Returns
        -------
        clearance : ndarray (m,)
            Squared distance per neighbour.
        infeasible : str
            Empty if some admissible first move keeps each neighbour's clearance taken alone,
            else why none does.
        """
        s = self.settings
        safety, shrink = s.safety_distance**2, (1.0 - 1e-9) ** 2
        # on Python floats: a handful of neighbours, every solve of every agent
        clearance = [min(safety, (x * x + y * y) * shrink) for x, y in nb[:, :2].tolist()]
        lo, hi = self._first_move_range(u_last)
        if any(a > b for a, b in zip(lo, hi, strict=True)):
            return np.array(clearance), OUT_OF_RANGE
        for (x, y), keep in zip(nb[:, :2].tolist(), clearance, strict=True):
            fx = lo[0] if abs(x - lo[0]) >= abs(x - hi[0]) else hi[0]
            fy = lo[1] if abs(y - lo[1]) >= abs(y - hi[1]) else hi[1]
            if (x - fx) ** 2 + (y - fy) ** 2 < keep:
                return np.array(clearance), "no admissible first move keeps (22) for a neighbour"
        return np.array(clearance), ""

    def _first_move_range(self, u_last: np.ndarray) -> tuple[list[float], list[float]]:
        """The admissible (v, s, w) of the first move: the bounds, within one increment."""
        s = self.settings
        lo = np.maximum(s.lower, u_last - s.max_increment).tolist()
        hi = np.minimum(s.upper, u_last + s.max_increment).tolist()
        return lo, hi

    def _evasive_clearance(self, nb, trust, clearance, u_last) -> np.ndarray:
        """First-move clearances of the evasive problem (the range must not be empty).

        The admissible (v, s) box of the first move is searched on a grid for the move that
        falls least short of (22)'s clearance from every neighbour, all along the move (at the
        fractions ``EVASIVE_ALONG``); each neighbour is then held to what that move keeps (at
        most (22)'s), so that move meets every first-move constraint. A neighbour whose plan
        is known is held to at most d: the problem keeps d from it over the horizon instead.
        """
        s = self.settings
        lo, hi = self._first_move_range(u_last)
        surge, sway = np.meshgrid(
            np.linspace(lo[0], hi[0], EVASIVE_GRID),
            np.linspace(lo[1], hi[1], EVASIVE_GRID if hi[1] > lo[1] else 1),
            indexing="ij",
        )
        moves = np.stack([surge.ravel(), sway.ravel()], axis=1)
        # (moves, neighbours): the smallest squared distance at the checked points of each move
        kept = np.min(
            [((nb[None, :, :2] - a * moves[:, None, :]) ** 2).sum(axis=2) for a in EVASIVE_ALONG],
            axis=0,
        )
        best = np.argmax((kept - clearance).min(axis=1))
        out = np.minimum(clearance, kept[best] * (1.0 - 1e-6) ** 2)
        known = (trust > 0) & (nb[:, 0] < NO_NEIGHBOUR)
        out[known] = np.minimum(out[known], s.collision_distance**2)
        return out

    def solve(
        self,
        d: np.ndarray,
        d_ref: np.ndarray,
        leader_plan: np.ndarray,
        prev_plan: np.ndarray | None = None,
        u_last: np.ndarray | None = None,
        neighbours: np.ndarray | None = None,
        neighbour_plans: np.ndarray | None = None,
        neighbour_trust: np.ndarray | None = None,
        r_k: float = NO_STABILITY_BOUND,
        warm_start: np.ndarray | None = None,
        multipliers: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> NdmpcSolution:
        """Solve the problem for the current information.

        Parameters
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
            1 where a neighbour's predicted controls are fresh enough to plan round it beyond the
            first move, 0 where they are not (then only (22) holds for it); default all 1.
        r_k : float
            The stability bound (21); the default switches the constraint off for this sample.
        warm_start : ndarray (p, 3), optional
            Initial guess; default the shifted previous plan.
        multipliers : (ndarray, ndarray), optional
            Multipliers to start from, as the previous sample's :class:`NdmpcSolution` holds them;
            in closed loop they cut the SQP backend's iterations severalfold.
        """
        p, m = self.p, self.m
        u_last = np.zeros(3) if u_last is None else np.asarray(u_last, float)
        if prev_plan is None:
            prev_plan = np.tile(u_last, (p, 1))
        nb = np.zeros((m, 3))
        nb[:, :2] = NO_NEIGHBOUR
        nbu = np.zeros((m, p, 3))
        trust = np.zeros(m)
        if neighbours is not None and len(neighbours) and m:
            neighbours = np.asarray(neighbours, float)
            order = nearest(neighbours, m)
            nb[: len(order)] = neighbours[order]
            if neighbour_plans is not None:
                nbu[: len(order)] = np.asarray(neighbour_plans, float)[order]
            given = np.ones(len(neighbours)) if neighbour_trust is None else neighbour_trust
            trust[: len(order)] = np.asarray(given, float)[order]
        t0 = time.perf_counter()
        first_move, infeasible = self._first_move_clearance(nb, u_last)
        if self.evasive and infeasible != OUT_OF_RANGE:
            first_move, infeasible = self._evasive_clearance(nb, trust, first_move, u_last), ""
        params = np.concatenate(
            [
                d,
                d_ref,
                leader_plan.ravel(),
                prev_plan.ravel(),
                u_last,
                nb.ravel(),
                nbu.ravel(),
                first_move,
                trust,
                [r_k],
            ]
        )
        if warm_start is None:
            warm_start = np.vstack([prev_plan[1:], prev_plan[-1:]])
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
        plan = xs[: 3 * p].reshape(p, 3)
        slack = float(xs[-1]) if self._has_slack else 0.0
        return NdmpcSolution(
            plan=plan,
            prediction=self.predict(d, plan, leader_plan) if prediction is None else prediction,
            cost=cost,
            success=success,
            status=status,
            stability_violation=max(slack, 0.0),
            solve_ms=solve_ms,
            multipliers=duals if success else None,
        )
