"""A fast NLP backend: CasADi ``sqpmethod`` + ``qrqp``, compiled to C once and cached on disk.

The ND-MPC problems are small (p = 5 samples of 3 controls) and solved thousands of times, so the
cost of a solve is mostly overhead: IPOPT's interior-point machinery and CasADi's virtual machine.
This backend removes both:

- variables whose bounds coincide (the glider's sway, fixed at 0) are substituted by their value,
  and constraints left depending on parameters only are checked outside the solver;
- the reduced NLP is solved by an SQP method with the exact Hessian of the Lagrangian (clipped to
  positive definite where the collision constraints make it indefinite) and the dense active-set
  QP solver ``qrqp``;
- the whole solver, together with a check of the KKT conditions of its result, is generated as C
  code, compiled with the system's C compiler and loaded with :func:`casadi.external`. The shared
  library is cached under the user's cache directory, keyed by a hash of the generated source, so
  a scenario compiles once per machine; concurrent processes compile to private names and rename.

The generated solver reports no status, so success is decided from its result: the KKT residuals
(primal feasibility, stationarity, complementarity with the right multiplier signs) must be small.
A solve that fails this check is re-solved by IPOPT from the same initial guess, and the outcome of
that solve is what the caller sees.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

log = logging.getLogger(__name__)

#: Bump when the generated solver changes in a way its source hash would not show.
FORMAT_VERSION = 1
#: Residuals below which the compiled solver's result is accepted as a local optimum.
ACCEPT_PRIMAL = 1e-7
ACCEPT_DUAL = 1e-6
ACCEPT_COMPLEMENTARITY = 1e-6
_BIG = 1e20  # stands in for an infinite bound in the complementarity check


def cache_dir() -> Path:
    """Where compiled solvers are kept: ``$UUVSIM_CACHE`` or the user's cache folder."""
    env = os.environ.get("UUVSIM_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "uuvsim"


@dataclass
class SolveOutcome:
    """What one solve gave: the full decision vector, its cost and whether it is an optimum."""

    x: np.ndarray
    f: float
    success: bool
    status: str
    extras: list = field(default_factory=list)  #: the ``extras`` expressions at ``x``


class CompiledSqp:
    """An NLP with constant bounds, solved by a compiled SQP method with an IPOPT rescue.

    Parameters
    ----------
    name : str
        A C identifier naming the solver.
    nlp : dict
        CasADi SX problem ``{"x", "p", "f", "g"}``.
    lbx, ubx, lbg, ubg : array_like
        The bounds; they are built into the solver.
    extras : list of casadi.SX, optional
        Expressions of ``nlp["x"]`` and ``nlp["p"]`` evaluated at the solution and returned with it
        (dense, column-major), so that the caller needs no second call.
    max_iter : int
        SQP iterations.
    rescue_options : dict
        IPOPT options for the rescue solve.
    compile : bool
        Generate and compile C code (default); otherwise run the SQP method in CasADi's virtual
        machine, which is slower but needs no compiler.
    """

    def __init__(
        self,
        name: str,
        nlp: dict,
        lbx,
        ubx,
        lbg,
        ubg,
        extras: list | None = None,
        max_iter: int = 15,
        rescue_options: dict | None = None,
        compile: bool = True,
    ):
        x, p, f = nlp["x"], nlp["p"], nlp["f"]
        g = nlp.get("g", ca.SX(0, 1))
        extras = list(extras or [])
        self.n = x.numel()
        self._lbx, self._ubx = np.asarray(lbx, float), np.asarray(ubx, float)
        self._lbg, self._ubg = np.asarray(lbg, float), np.asarray(ubg, float)
        fixed = self._lbx == self._ubx
        free = np.flatnonzero(~fixed)
        xr = ca.SX.sym("xr", len(free))
        x_full = ca.SX.zeros(self.n)
        for i, j in enumerate(free):
            x_full[int(j)] = xr[i]
        for j in np.flatnonzero(fixed):
            x_full[int(j)] = float(self._lbx[j])
        f_r = ca.substitute(f, x, x_full)
        g_r = ca.substitute(g, x, x_full)
        depends = np.array([ca.depends_on(g_r[i], xr) for i in range(g_r.numel())], bool)
        kept = [int(i) for i in np.flatnonzero(depends)]
        dropped = [int(i) for i in np.flatnonzero(~depends)]
        g_k = g_r[kept]
        lbx_r, ubx_r = self._lbx[free], self._ubx[free]
        lbg_r, ubg_r = self._lbg[kept], self._ubg[kept]
        opts = {
            "qpsol": "qrqp",
            "hessian_approximation": "exact",
            "convexify_strategy": "eigen-clip",
            "max_iter": max_iter,
            "tol_pr": 1e-10,
            "tol_du": 1e-10,
            "min_step_size": 1e-14,
            "print_header": False,
            "print_iteration": False,
            "print_status": False,
            "print_time": False,
            "error_on_fail": False,
            "qpsol_options": {
                "print_iter": False,
                "print_header": False,
                "error_on_fail": False,
                "max_iter": 30,
            },
        }
        sqp = ca.nlpsol(f"{name}_sqp", "sqpmethod", {"x": xr, "p": p, "f": f_r, "g": g_k}, opts)
        lam_g, lam_x = ca.SX.sym("lam_g", g_k.numel()), ca.SX.sym("lam_x", xr.numel())
        pr, du, co = _kkt_residuals(f_r, g_k, xr, lam_g, lam_x, lbx_r, ubx_r, lbg_r, ubg_r)
        if dropped:
            # constraints on parameters only (the fixed sway against the last applied one)
            lo_b, hi_b = _finite_bounds(self._lbg[dropped], self._ubg[dropped])
            g_d = g_r[dropped]
            pr = ca.fmax(pr, ca.mmax(ca.fmax(ca.fmax(lo_b - g_d, g_d - hi_b), 0)))
        outputs = [x_full, f_r, pr, du, co] + [ca.substitute(e, x, x_full) for e in extras]
        check = ca.Function(f"{name}_check", [xr, p, lam_g, lam_x], outputs)
        X0, P = ca.MX.sym("x0", xr.numel()), ca.MX.sym("p", p.numel())
        sol = sqp(x0=X0, p=P, lbx=lbx_r, ubx=ubx_r, lbg=lbg_r, ubg=ubg_r)
        whole = ca.Function(name, [X0, P], check(sol["x"], P, sol["lam_g"], sol["lam_x"]))
        self._function = _compiled(whole, name) if compile else whole
        self.compiled = self._function is not whole
        self._free = free
        # Bound numpy buffers: a call costs microseconds instead of CasADi's argument conversion
        self._x0 = np.zeros(len(free))
        self._p = np.zeros(p.numel())
        self._out = [np.zeros(whole.nnz_out(i)) for i in range(whole.n_out())]
        self._buffer, self._eval = self._function.buffer()
        self._buffer.set_arg(0, memoryview(self._x0))
        self._buffer.set_arg(1, memoryview(self._p))
        for i, a in enumerate(self._out):
            self._buffer.set_res(i, memoryview(a))
        self._extra_shapes = [e.shape for e in extras]
        self._extras_of = ca.Function(f"{name}_extras", [x, p], extras) if extras else None
        rescue = {
            "print_time": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.tol": 1e-8,
            **(rescue_options or {}),
        }
        self._rescue = ca.nlpsol(f"{name}_rescue", "ipopt", nlp, rescue)

    def solve(self, x0: np.ndarray, p: np.ndarray) -> SolveOutcome:
        """Solve from the initial guess ``x0`` (full vector) with parameters ``p``."""
        self._x0[:] = np.asarray(x0, float)[self._free]
        self._p[:] = p
        self._eval()
        failed = self._buffer.ret() != 0  # the generated solver's error flag
        x, f, pr, du, co = (self._out[0].copy(), *(float(v[0]) for v in self._out[1:5]))
        optimal = pr <= ACCEPT_PRIMAL and du <= ACCEPT_DUAL and co <= ACCEPT_COMPLEMENTARITY
        if optimal and not failed:
            extras = [
                a.reshape(shape, order="F").copy()
                for a, shape in zip(self._out[5:], self._extra_shapes, strict=True)
            ]
            return SolveOutcome(x, f, True, "Solve_Succeeded", extras)
        out = self._rescue(x0=x0, p=p, lbx=self._lbx, ubx=self._ubx, lbg=self._lbg, ubg=self._ubg)
        stats = self._rescue.stats()
        x = np.asarray(out["x"]).ravel()
        extras = []
        if self._extras_of is not None:
            extras = [np.asarray(e) for e in self._extras_of.call([x, p])]
        reason = "error flag" if failed else f"kkt {pr:.1e}/{du:.1e}/{co:.1e}"
        return SolveOutcome(
            x,
            float(out["f"]),
            bool(stats["success"]),
            f"sqp rejected ({reason}); ipopt: {stats['return_status']}",
            extras,
        )


def _finite_bounds(lo, hi):
    """Bounds as CasADi constants with infinities replaced by a large number."""
    lo_b = ca.DM(np.where(np.isfinite(lo), lo, -_BIG))
    hi_b = ca.DM(np.where(np.isfinite(hi), hi, _BIG))
    return lo_b, hi_b


def _kkt_residuals(f, g, x, lam_g, lam_x, lbx, ubx, lbg, ubg):
    """Primal infeasibility, stationarity and complementarity (with signs) of a candidate."""
    stationarity = ca.gradient(f, x) + lam_x
    if g.numel():
        stationarity += ca.jtimes(g, x, lam_g, True)
    du = ca.norm_inf(stationarity)
    parts = []
    for val, lam, lo, hi in ((g, lam_g, lbg, ubg), (x, lam_x, lbx, ubx)):
        if val.numel() == 0:
            continue
        lo_b, hi_b = _finite_bounds(lo, hi)
        viol = ca.fmax(ca.fmax(lo_b - val, val - hi_b), 0)
        # a positive multiplier belongs to the upper bound, a negative one to the lower bound
        comp = ca.fmax(lam, 0) * (hi_b - val) + ca.fmax(-lam, 0) * (val - lo_b)
        parts.append((ca.mmax(viol), ca.mmax(ca.fabs(comp))))
    pr = ca.mmax(ca.vertcat(*[a for a, _ in parts])) if parts else ca.SX(0)
    co = ca.mmax(ca.vertcat(*[b for _, b in parts])) if parts else ca.SX(0)
    return pr, du, co


def _compiled(function: ca.Function, name: str) -> ca.Function:
    """``function`` generated as C, compiled and loaded; itself if no compiler is available."""
    compiler = shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")
    if compiler is None:
        log.warning("no C compiler found: %s runs uncompiled", name)
        return function
    with tempfile.TemporaryDirectory() as tmp:
        source = Path(tmp) / f"{name}.c"
        generator = ca.CodeGenerator(f"{name}.c")
        generator.add(function)
        generator.generate(f"{tmp}{os.sep}")
        text = source.read_bytes()
        digest = hashlib.sha256(text + f"{FORMAT_VERSION}|{ca.__version__}".encode()).hexdigest()
        folder = cache_dir()
        library = folder / f"{name}_{digest[:20]}.so"
        if not library.exists():
            folder.mkdir(parents=True, exist_ok=True)
            partial = folder / f".{library.name}.{os.getpid()}.tmp"
            cmd = [compiler, "-O2", "-fPIC", "-shared", str(source), "-o", str(partial), "-lm"]
            try:
                subprocess.run(cmd, check=True, capture_output=True)
            except (OSError, subprocess.CalledProcessError) as err:
                log.warning("compiling %s failed (%s): it runs uncompiled", name, err)
                partial.unlink(missing_ok=True)
                return function
            os.replace(partial, library)  # atomic: other processes see all of it or nothing
    return ca.external(name, str(library))
