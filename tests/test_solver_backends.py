"""The fast SQP backend against IPOPT on recorded ND-MPC problems."""

import dataclasses

import numpy as np
import pytest

from controllers.ndmpc import NO_STABILITY_BOUND, NdmpcProblem, Situation
from uuvsim.tools.bench import (
    EXACT_BOUNDS,
    SAME_MINIMISER,
    BenchConfig,
    compare_solvers,
    record_paper_problems,
)


@pytest.fixture(scope="module")
def problems():
    # the problems of the paper scenario's first 30 samples (relaxed and constrained ones)
    return record_paper_problems(BenchConfig(paper_samples=30))


def test_sqp_agrees_with_ipopt_on_recorded_problems(problems):
    assert len(problems) > 50
    built = {}
    worst, different, rescued = 0.0, 0, 0
    for rec in problems:
        for solver in ("sqp", "ipopt"):
            key = (rec.settings, solver)
            if key not in built:
                settings = dataclasses.replace(rec.settings, solver=solver)
                built[key] = NdmpcProblem(settings, ipopt_options=EXACT_BOUNDS)
        fast = built[(rec.settings, "sqp")].solve(**rec.arguments)
        base = built[(rec.settings, "ipopt")].solve(**rec.arguments)
        rescued += "rejected" in fast.status
        if fast.success and base.success:
            assert fast.plan.shape == base.plan.shape
            assert np.all(np.isfinite(fast.prediction))
            # relative, above IPOPT's own tolerance: a vehicle holding its slot costs ~1e-5,
            # where IPOPT's interior point sits ~4e-7 above the optimum
            rel = max(abs(fast.cost - base.cost) - 1e-6, 0.0) / max(abs(base.cost), 1e-12)
            if np.max(np.abs(fast.plan - base.plan)) <= SAME_MINIMISER:
                worst = max(worst, rel)
            else:  # another local minimum of the non-convex problem: never a worse one here
                different += 1
                assert fast.cost < base.cost * (1 + 1e-4)
    assert worst <= 1e-4
    assert different <= 0.05 * len(problems)
    # the SQP method itself solves nearly all of them (CasADi's qrqp left 60 % to the rescue)
    assert rescued <= 0.05 * len(problems)


def test_multipliers_warm_start_returns_the_same_optimum(problems):
    rec = next(r for r in problems if r.arguments["situation"].r_k != NO_STABILITY_BOUND)
    mpc = NdmpcProblem(dataclasses.replace(rec.settings, solver="sqp"))
    args = {k: v for k, v in rec.arguments.items() if k != "multipliers"}
    cold = mpc.solve(**args)
    warm = mpc.solve(**args, multipliers=cold.multipliers)
    assert cold.success and warm.success
    assert np.allclose(warm.plan, cold.plan, atol=1e-6)
    assert abs(warm.cost - cold.cost) <= 1e-6 * max(1.0, abs(cold.cost))


def test_sqp_reports_a_failure_honestly():
    settings = dataclasses.replace(
        record_settings(), solver="sqp", stability="off", ds_max=0.0, s_min=0.0, s_max=0.0
    )
    mpc = NdmpcProblem(settings)
    # a last applied sway of 1 with ds_max = 0 and s fixed at 0: no plan can meet (1b)
    sol = mpc.solve(
        Situation(
            np.array([1.5, -1, 0]),
            np.array([1, -1, 0]),
            np.tile([0.2, 0, 0], (5, 1)),
            u_last=np.array([0.2, 1.0, 0.0]),
        )
    )
    assert not sol.success


def record_settings():
    from uuvsim.scenario import load_scenario, scenario_path
    from uuvsim.supervisor.task import Supervisor

    return Supervisor(load_scenario(scenario_path("paper_sect5"))).task().mpc


def test_compare_solvers_reports_speed_and_agreement_fields(problems):
    out = compare_solvers(problems[:20], "sqp", "ipopt")
    for key in ("median_ms", "p99_ms", "baseline_median_ms", "speedup", "max_cost_rel_diff"):
        assert key in out
    assert out["problems"] == 20


def test_a_damaged_cache_entry_is_built_again(tmp_path, monkeypatch):
    import casadi as ca

    from controllers.compiled_sqp import Bounds, CompiledSqp

    monkeypatch.setenv("UUVSIM_CACHE", str(tmp_path))
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p")
    nlp = {"x": x, "p": p, "f": (x[0] - p) ** 2 + x[1] ** 2, "g": x[0] + x[1]}

    def solved():
        sqp = CompiledSqp("cache_check", nlp, Bounds([-5, -5], [5, 5], [-1], [1]))
        return sqp.compiled, sqp.solve(np.zeros(2), np.array([0.5]))

    compiled, first = solved()
    libraries = list(tmp_path.glob("cache_check_*.so"))
    assert compiled and len(libraries) == 1
    libraries[0].write_bytes(b"not a shared library")
    compiled, again = solved()
    assert compiled and again.success and np.allclose(again.x, first.x)
