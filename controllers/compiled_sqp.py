"""A fast NLP backend: CasADi ``sqpmethod`` with qpOASES, its functions compiled to C and cached.

The ND-MPC problems are small (p = 5 samples of 3 controls) and solved thousands of times, so the
cost of a solve is mostly overhead: IPOPT's interior-point machinery and CasADi's virtual machine.
This backend removes both:

- variables whose bounds coincide (the glider's sway, fixed at 0) are substituted by their value,
  and constraints left depending on parameters only are checked outside the solver;
- the reduced NLP is solved by CasADi's SQP method with the exact Hessian of the Lagrangian
  (eigenvalues clipped to keep it positive definite where the collision constraints make it
  indefinite) and the active-set QP solver qpOASES, which converges on these problems where
  CasADi's own ``qrqp`` often does not;
- the functions the SQP method evaluates (the objective and constraints, their derivatives, the
  Hessian) and a check of the KKT conditions are generated as C code, compiled with the system's
  C compiler and loaded with :func:`casadi.external`. The shared library is cached under the
  user's cache directory, keyed by a hash of the generated source, so a problem compiles once per
  machine; concurrent processes compile to private names and rename;
- the caller can pass the multipliers of the previous sample's solution: in closed loop they are
  close to the new ones, and the SQP method then needs a few iterations instead of about ten.

Success is decided from the result: the KKT residuals (primal feasibility, stationarity,
complementarity with the right multiplier signs) must be small. A run that fails this check is
run once more from the point where it stopped, with no multipliers (a stalled line search or
multipliers gone astray usually end there in a few iterations); if that fails too, the problem
is re-solved by IPOPT from the caller's initial guess, and the outcome of that solve is what the
caller sees.
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import casadi as ca
import numpy as np

log = logging.getLogger(__name__)

#: Bump when the generated functions change in a way their source hash would not show.
FORMAT_VERSION = 2
#: Residuals below which the SQP method's result is accepted as a local optimum.
ACCEPT_PRIMAL = 1e-7
ACCEPT_DUAL = 1e-6
ACCEPT_COMPLEMENTARITY = 1e-6
#: The dual tolerances grow with the largest multiplier beyond 1 / DUAL_SCALE.
DUAL_SCALE = 1e-2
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
    lam_x: np.ndarray | None = None  #: multipliers of the bounds (full vector)
    lam_g: np.ndarray | None = None  #: multipliers of the constraints


class Bounds(NamedTuple):
    """Constant bounds of an NLP: ``lbx <= x <= ubx`` and ``lbg <= g(x, p) <= ubg``."""

    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray


@dataclass
class _Reduced:
    """The NLP with its fixed variables substituted and its parameter-only constraints apart."""

    x: ca.SX  #: the free variables
    x_full: ca.SX  #: the full decision vector in terms of them
    f: ca.SX
    g: ca.SX  #: the constraints that depend on the free variables
    g_all: ca.SX  #: every constraint, fixed variables substituted
    free: np.ndarray  #: indices of the free variables in the full vector
    kept: np.ndarray  #: indices of the constraints in ``g``
    dropped: list  #: indices of the constraints on parameters only
    bounds: Bounds  #: the bounds of the free variables and of the kept constraints
    full_bounds: Bounds

    @classmethod
    def of(cls, nlp: dict, bounds: Bounds) -> _Reduced:
        """``nlp`` reduced: variables whose bounds coincide replaced by their value."""
        x, f = nlp["x"], nlp["f"]
        g = nlp.get("g", ca.SX(0, 1))
        fixed = bounds.lbx == bounds.ubx
        free = np.flatnonzero(~fixed)
        xr = ca.SX.sym("xr", len(free))
        x_full = ca.SX.zeros(x.numel())
        for i, j in enumerate(free):
            x_full[int(j)] = xr[i]
        for j in np.flatnonzero(fixed):
            x_full[int(j)] = float(bounds.lbx[j])
        f_r = ca.substitute(f, x, x_full)
        g_r = ca.substitute(g, x, x_full)
        depends = np.array([ca.depends_on(g_r[i], xr) for i in range(g_r.numel())], bool)
        kept = np.flatnonzero(depends)
        dropped = [int(i) for i in np.flatnonzero(~depends)]
        g_k = g_r[[int(i) for i in kept]]
        reduced = Bounds(bounds.lbx[free], bounds.ubx[free], bounds.lbg[kept], bounds.ubg[kept])
        return cls(xr, x_full, f_r, g_k, g_r, free, kept, dropped, reduced, bounds)

    def check_function(self, name: str, nlp: dict, extras: list) -> ca.Function:
        """``{name}_check``: the full x, the cost, the KKT residuals and the extras at a point."""
        x, p = nlp["x"], nlp["p"]
        xr, g_k = self.x, self.g
        lam_g, lam_x = ca.SX.sym("lam_g", g_k.numel()), ca.SX.sym("lam_x", xr.numel())
        pr, du, co = _kkt_residuals(self.f, g_k, xr, lam_g, lam_x, self.bounds)
        if self.dropped:
            # constraints on parameters only (the fixed sway against the last applied one)
            full, dropped = self.full_bounds, self.dropped
            lo_b, hi_b = _finite_bounds(full.lbg[dropped], full.ubg[dropped])
            g_d = self.g_all[dropped]
            pr = ca.fmax(pr, ca.mmax(ca.fmax(ca.fmax(lo_b - g_d, g_d - hi_b), 0)))
        outputs = [self.x_full, self.f, pr, du, co]
        outputs += [ca.substitute(e, x, self.x_full) for e in extras]
        return ca.Function(f"{name}_check", [xr, p, lam_g, lam_x], outputs)


def _sqp_options(max_iter: int, overrides: dict | None) -> dict:
    """The ``sqpmethod`` options: qpOASES, the exact Hessian clipped, quiet, never raising."""
    return {
        "qpsol": "qpoases",
        "hessian_approximation": "exact",
        "convexify_strategy": "eigen-clip",
        "max_iter": max_iter,
        "tol_pr": 1e-8,
        "tol_du": 1e-7,
        "min_step_size": 1e-14,
        "c1": 1e-6,
        "beta": 0.5,
        "max_iter_ls": 8,
        "print_header": False,
        "print_iteration": False,
        "print_status": False,
        "print_time": False,
        "error_on_fail": False,
        "qpsol_options": {"printLevel": "none", "error_on_fail": False},
        **(overrides or {}),
    }


class CompiledSqp:
    """An NLP with constant bounds, solved by a compiled SQP method with an IPOPT rescue.

    Parameters
    ----------
    name : str
        A C identifier naming the solver.
    nlp : dict
        CasADi SX problem ``{"x", "p", "f", "g"}``.
    bounds : Bounds
        The bounds (array_like each); they are built into the solver.
    extras : list of casadi.SX, optional
        Expressions of ``nlp["x"]`` and ``nlp["p"]`` evaluated at the solution and returned with it
        (dense, column-major), so that the caller needs no second call.
    max_iter : int
        SQP iterations.
    rescue_options : dict
        IPOPT options for the rescue solve.
    compile : bool
        Compile the functions to C (default); otherwise they run in CasADi's virtual machine,
        which is slower but needs no compiler.
    sqp_options : dict, optional
        Options of CasADi's ``sqpmethod`` that replace the defaults chosen here.
    """

    def __init__(
        self,
        name: str,
        nlp: dict,
        bounds: Bounds,
        extras: list | None = None,
        max_iter: int = 50,
        rescue_options: dict | None = None,
        compile: bool = True,
        sqp_options: dict | None = None,
    ):
        x, p = nlp["x"], nlp["p"]
        extras = list(extras or [])
        self._lbx, self._ubx, self._lbg, self._ubg = (np.asarray(b, float) for b in bounds)
        reduced = _Reduced.of(nlp, Bounds(self._lbx, self._ubx, self._lbg, self._ubg))
        self.n, self.ng = x.numel(), reduced.g_all.numel()

        # The functions the SQP method calls, named so that casadi.external finds them
        functions = _oracle_functions(name, reduced.x, p, reduced.f, reduced.g)
        functions.append(reduced.check_function(name, nlp, extras))
        loaded = _compiled(functions, name) if compile else None
        self.compiled = loaded is not None
        fn = {F.name(): F for F in functions} if loaded is None else loaded
        opts = _sqp_options(max_iter, sqp_options)
        if loaded is not None:
            opts["hess_lag"], opts["jac_fg"] = fn[f"{name}_hess"], fn[f"{name}_jac_fg"]
            oracle = fn[f"{name}_fg"]
        else:
            oracle = {"x": reduced.x, "p": p, "f": reduced.f, "g": reduced.g}
        self._sqp_definition = (f"{name}_sqp", "sqpmethod", oracle, opts)
        self._check = fn[f"{name}_check"]
        self._free, self._kept = reduced.free, reduced.kept
        self._bind_inputs(reduced, p.numel())
        self.clear_memory()  # builds the SQP method
        self._res = {name_: np.zeros(self._sqp.nnz_out(name_)) for name_ in self._sqp.name_out()}
        self._bind_sqp()
        self._check_out = [np.zeros(self._check.nnz_out(i)) for i in range(self._check.n_out())]
        check_args = [self._res["x"], self._in["p"], self._res["lam_g"], self._res["lam_x"]]
        self._check_buffer, self._check_eval = bind_buffers(
            self._check, check_args, self._check_out
        )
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

    def _bind_inputs(self, reduced: _Reduced, n_parameters: int) -> None:
        # Bound numpy buffers: a call costs microseconds instead of CasADi's argument conversion
        nr, nk = len(reduced.free), len(reduced.kept)
        self._in = {
            "x0": np.zeros(nr),
            "p": np.zeros(n_parameters),
            "lbx": reduced.bounds.lbx.copy(),
            "ubx": reduced.bounds.ubx.copy(),
            "lbg": reduced.bounds.lbg.copy(),
            "ubg": reduced.bounds.ubg.copy(),
            "lam_x0": np.zeros(nr),
            "lam_g0": np.zeros(nk),
        }

    def clear_memory(self) -> None:
        """Forget what earlier solves left behind: the SQP method built again, as when new.

        qpOASES hot-starts each QP from the working set of the last one it solved, so a solve
        depends (slightly) on the solves before it; a problem reused by a new run starts clean.
        A new buffer is not enough: CasADi hands a released QP memory, working set and all, to
        the next buffer that asks for one.
        """
        with _quiet_stdout:  # qpOASES prints its licence banner when a QP memory is created
            self._sqp = ca.nlpsol(*self._sqp_definition)
        if hasattr(self, "_res"):
            self._bind_sqp()

    def _bind_sqp(self) -> None:
        with _quiet_stdout:  # a buffer has its own memory, and so its own QP solver
            self._sqp_buffer, self._sqp_eval = bind_buffers(
                self._sqp,
                [self._in[name_] for name_ in self._sqp.name_in()],
                [self._res[name_] for name_ in self._sqp.name_out()],
            )

    def _run_sqp(self) -> tuple[bool, bool, tuple[float, float, float]]:
        """Run the SQP method on the bound inputs.

        Returns ``(accepted, error flag, (primal, dual, complementarity residuals))``; accepted
        means the KKT check passed and the method raised no error flag.
        """
        with _quiet_stdout:
            self._sqp_eval()
        failed = self._sqp_buffer.ret() != 0
        self._check_eval()
        pr, du, co = (float(v[0]) for v in self._check_out[2:5])
        # stationarity and complementarity to the precision the multipliers allow: an exact
        # penalty's slack carries a multiplier as large as its weight
        scale = max(1.0, DUAL_SCALE * float(np.max(np.abs(self._res["lam_g"]), initial=0.0)))
        scale = max(scale, DUAL_SCALE * float(np.max(np.abs(self._res["lam_x"]), initial=0.0)))
        optimal = (
            pr <= ACCEPT_PRIMAL
            and du <= ACCEPT_DUAL * scale
            and co <= ACCEPT_COMPLEMENTARITY * scale
        )
        return optimal and not failed, failed, (pr, du, co)

    def solve(
        self,
        x0: np.ndarray,
        p: np.ndarray,
        lam_x0: np.ndarray | None = None,
        lam_g0: np.ndarray | None = None,
    ) -> SolveOutcome:
        """Solve from an initial guess.

        Parameters
        ----------
        x0 : ndarray
            Initial guess of the full decision vector (fixed entries included).
        p : ndarray
            The parameters.
        lam_x0, lam_g0 : ndarray, optional
            Multipliers to start from (full vectors, as :class:`SolveOutcome` returns them);
            default zeros.

        Returns
        -------
        SolveOutcome
            The SQP method's result if it passes the KKT check (at once, or after a second run
            from where the first stopped), else the IPOPT rescue's.
        """
        self._in["x0"][:] = np.asarray(x0, float)[self._free]
        self._in["p"][:] = p
        self._in["lam_x0"][:] = 0.0 if lam_x0 is None else np.asarray(lam_x0)[self._free]
        self._in["lam_g0"][:] = 0.0 if lam_g0 is None else np.asarray(lam_g0)[self._kept]
        optimal, failed, residuals = self._run_sqp()
        reasons = [] if optimal else [_rejection(failed, residuals)]
        if not optimal and np.all(np.isfinite(self._res["x"])):
            # Polish: start again from where the method stopped, with no multipliers. A stall of
            # the line search, or multipliers gone astray, usually end in a few iterations here,
            # about a tenth of what the IPOPT rescue costs.
            self._in["x0"][:] = self._res["x"]
            self._in["lam_x0"][:] = 0.0
            self._in["lam_g0"][:] = 0.0
            optimal, failed, residuals = self._run_sqp()
            reasons.append(_rejection(failed, residuals))
        x, f = self._check_out[0].copy(), float(self._check_out[1][0])
        if optimal:
            extras = [
                a.reshape(shape, order="F").copy()
                for a, shape in zip(self._check_out[5:], self._extra_shapes, strict=True)
            ]
            lam_x, lam_g = np.zeros(self.n), np.zeros(self.ng)
            lam_x[self._free], lam_g[self._kept] = self._res["lam_x"], self._res["lam_g"]
            return SolveOutcome(x, f, True, "Solve_Succeeded", extras, lam_x, lam_g)
        out = self._rescue(x0=x0, p=p, lbx=self._lbx, ubx=self._ubx, lbg=self._lbg, ubg=self._ubg)
        stats = self._rescue.stats()
        x = np.asarray(out["x"]).ravel()
        extras = []
        if self._extras_of is not None:
            extras = [np.asarray(e) for e in self._extras_of.call([x, p])]
        return SolveOutcome(
            x,
            float(out["f"]),
            bool(stats["success"]),
            f"sqp rejected ({', then '.join(reasons)}); ipopt: {stats['return_status']}",
            extras,
            np.asarray(out["lam_x"]).ravel(),
            np.asarray(out["lam_g"]).ravel(),
        )


def _oracle_functions(name, x, p, f, g) -> list[ca.Function]:
    """The objective and constraints, their first derivatives and the Lagrangian's Hessian.

    Signatures as ``sqpmethod`` expects them for its ``hess_lag`` and ``jac_fg`` options; the
    Jacobian of ``{name}_fg`` is included because the SQP method's set-up builds (but this use
    never calls) a gradient from its oracle.
    """
    fg = ca.Function(f"{name}_fg", [x, p], [f, g], ["x", "p"], ["f", "g"])
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", g.numel())
    lagrangian = lam_f * f + ca.dot(lam_g, g)
    hess = ca.hessian(lagrangian, x)[0]
    jac_fg = ca.Function(
        f"{name}_jac_fg",
        [x, p],
        [f, ca.gradient(f, x), g, ca.jacobian(g, x)],
        ["x", "p"],
        ["f", "grad_f_x", "g", "jac_g_x"],
    )
    hess_fn = ca.Function(
        f"{name}_hess",
        [x, p, lam_f, lam_g],
        [hess],
        ["x", "p", "lam_f", "lam_g"],
        ["hess_gamma_x_x"],
    )
    jac = fg.jacobian()
    jac = ca.Function(
        f"jac_{name}_fg", jac.sx_in(), jac.call(jac.sx_in()), jac.name_in(), jac.name_out()
    )
    return [fg, jac, jac_fg, hess_fn]


def bind_buffers(function: ca.Function, inputs: list, outputs: list) -> tuple:
    """Bind NumPy arrays to ``function``'s inputs and outputs, for calls in place.

    A plain call converts every argument to and from CasADi's matrices (tens of microseconds);
    evaluating the buffer reads ``inputs`` and writes ``outputs`` where they are.

    Returns
    -------
    buffer, evaluate
        CasADi's buffer (keep it: it holds the pointers, and ``ret()`` tells a solver's
        status) and the callable that evaluates the function. The arrays must stay alive and
        keep their size.
    """
    buffer, evaluate = function.buffer()
    for i, a in enumerate(inputs):
        buffer.set_arg(i, memoryview(a))
    for i, a in enumerate(outputs):
        buffer.set_res(i, memoryview(a))
    return buffer, evaluate


class _QuietStdout:
    """Silence what C and C++ code writes to standard output (descriptor 1) inside the block.

    qpOASES prints its licence banner when a QP memory is created and, whatever its print
    level, some error messages when a QP is infeasible (its global message handler is shared by
    every QP in the process); the SQP method handles those cases, so the text is noise. Cheap
    enough (about two microseconds) to wrap every solve. Blocks may nest (only the outermost
    one redirects); the solvers are called from one thread per process.
    """

    def __init__(self):
        self._null = None
        self._saved = None
        self._depth = 0
        try:
            fflush = ctypes.CDLL(None).fflush
            fflush.argtypes = [ctypes.c_void_p]
            self._fflush = fflush
        except (OSError, AttributeError):  # no C library to flush (not a POSIX platform)
            self._fflush = None

    def __enter__(self):
        self._depth += 1
        if self._depth > 1:
            return self
        saved = None
        try:
            sys.stdout.flush()
            if self._null is None:
                self._null = os.open(os.devnull, os.O_WRONLY)
            if self._fflush is not None:
                self._fflush(None)
            saved = os.dup(1)
            os.dup2(self._null, 1)
            self._saved = saved
        except (OSError, ValueError, AttributeError):  # no real descriptor 1: nothing to silence
            if saved is not None:
                os.close(saved)
            self._saved = None
        return self

    def __exit__(self, *exc):
        self._depth -= 1
        if self._depth == 0 and self._saved is not None:
            if self._fflush is not None:
                self._fflush(None)  # what C buffered goes to /dev/null, not after the restore
            os.dup2(self._saved, 1)
            os.close(self._saved)
            self._saved = None
        return False


_quiet_stdout = _QuietStdout()


def _rejection(failed: bool, residuals: tuple[float, float, float]) -> str:
    """Why an SQP run was not accepted, for the status."""
    pr, du, co = residuals
    return "error flag" if failed else f"kkt {pr:.1e}/{du:.1e}/{co:.1e}"


def _finite_bounds(lo, hi):
    """Bounds as CasADi constants with infinities replaced by a large number."""
    lo_b = ca.DM(np.where(np.isfinite(lo), lo, -_BIG))
    hi_b = ca.DM(np.where(np.isfinite(hi), hi, _BIG))
    return lo_b, hi_b


def _kkt_residuals(f, g, x, lam_g, lam_x, bounds: Bounds):
    """Primal infeasibility, stationarity and complementarity (with signs) of a candidate."""
    lbx, ubx, lbg, ubg = bounds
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
        # A positive multiplier belongs to the upper bound, a negative one to the lower bound.
        # Against an infinite bound a multiplier of that sign is itself the error: multiplied by
        # a large stand-in for the distance to infinity, any tiny one would fail the check.
        gap_hi = ca.if_else(ca.DM(np.isfinite(hi).astype(float)), hi_b - val, 1.0)
        gap_lo = ca.if_else(ca.DM(np.isfinite(lo).astype(float)), val - lo_b, 1.0)
        comp = ca.fmax(lam, 0) * gap_hi + ca.fmax(-lam, 0) * gap_lo
        parts.append((ca.mmax(viol), ca.mmax(ca.fabs(comp))))
    pr = ca.mmax(ca.vertcat(*[a for a, _ in parts])) if parts else ca.SX(0)
    co = ca.mmax(ca.vertcat(*[b for _, b in parts])) if parts else ca.SX(0)
    return pr, du, co


def _compiled(functions: list[ca.Function], name: str) -> dict[str, ca.Function] | None:
    """``functions`` generated as C, compiled and loaded; None if that cannot be done here."""
    compiler = shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")
    if compiler is None:
        log.warning("no C compiler found: %s runs uncompiled", name)
        return None
    with tempfile.TemporaryDirectory() as tmp:
        source = Path(tmp) / f"{name}.c"
        generator = ca.CodeGenerator(f"{name}.c")
        for function in functions:
            generator.add(function)
        generator.generate(f"{tmp}{os.sep}")
        text = source.read_bytes()
        digest = hashlib.sha256(text + f"{FORMAT_VERSION}|{ca.__version__}".encode()).hexdigest()
        library = cache_dir() / f"{name}_{digest[:20]}.so"
        for _ in range(2):  # a damaged cache entry is built again, once
            if not library.exists() and not _compile(compiler, source, library, name):
                return None
            try:
                return {F.name(): ca.external(F.name(), str(library)) for F in functions}
            except RuntimeError as err:
                log.warning("cached %s does not load (%s): building it again", library, err)
                library.unlink(missing_ok=True)
    log.warning("%s does not load: it runs uncompiled", name)
    return None


def _compile(compiler: str, source: Path, library: Path, name: str) -> bool:
    """Compile ``source`` into ``library``; False (with a warning) if that fails."""
    partial = None
    try:
        library.parent.mkdir(parents=True, exist_ok=True)
        handle, partial_name = tempfile.mkstemp(prefix=f".{library.name}.", dir=library.parent)
        os.close(handle)
        partial = Path(partial_name)  # private to this compile, whoever else compiles
        log.info("compiling %s with %s, once (cached in %s)", name, compiler, library.parent)
        cmd = [compiler, "-O2", "-fPIC", "-shared", str(source), "-o", str(partial), "-lm"]
        subprocess.run(cmd, check=True, capture_output=True)
        os.replace(partial, library)  # atomic: others see all of it or nothing
    except (OSError, subprocess.CalledProcessError) as err:
        if partial is not None:
            partial.unlink(missing_ok=True)
        if library.exists():  # another process got there first
            return True
        log.warning("compiling %s failed (%s): it runs uncompiled", name, err)
        return False
    return True
