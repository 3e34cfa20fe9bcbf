"""The compiled SQP backend against IPOPT on recorded ND-MPC problems."""

import dataclasses

import numpy as np
import pytest

from controllers.ndmpc import NdmpcProblem
from uuvsim.bench import EXACT_BOUNDS, BenchConfig, compare_solvers, record_paper_problems


@pytest.fixture(scope="module")
def problems():
    # the problems of the paper scenario's first 30 samples (relaxed and constrained ones)
    return record_paper_problems(BenchConfig(paper_samples=30))


def test_sqp_agrees_with_ipopt_on_recorded_problems(problems):
    assert len(problems) > 50
    built = {}
    worst = 0.0
    for rec in problems:
        for solver in ("sqp", "ipopt"):
            key = (rec.settings, solver)
            if key not in built:
                settings = dataclasses.replace(rec.settings, solver=solver)
                built[key] = NdmpcProblem(settings, ipopt_options=EXACT_BOUNDS)
        fast = built[(rec.settings, "sqp")].solve(**rec.arguments)
        base = built[(rec.settings, "ipopt")].solve(**rec.arguments)
        if fast.success and base.success:
            worst = max(worst, abs(fast.cost - base.cost) / max(abs(base.cost), 1e-12))
            assert fast.plan.shape == base.plan.shape
            assert np.all(np.isfinite(fast.prediction))
    assert worst <= 1e-4


def test_sqp_reports_a_failure_honestly():
    settings = dataclasses.replace(
        record_settings(), solver="sqp", stability="off", ds_max=0.0, s_min=0.0, s_max=0.0
    )
    mpc = NdmpcProblem(settings)
    # a last applied sway of 1 with ds_max = 0 and s fixed at 0: no plan can meet (1b)
    sol = mpc.solve(
        np.array([1.5, -1, 0]),
        np.array([1, -1, 0]),
        np.tile([0.2, 0, 0], (5, 1)),
        u_last=np.array([0.2, 1.0, 0.0]),
    )
    assert not sol.success


def record_settings():
    from uuvsim.scenario import load_scenario, scenario_path
    from uuvsim.supervisor import Supervisor

    return Supervisor(load_scenario(scenario_path("paper_sect5"))).task().mpc


def test_compare_solvers_reports_the_issue_fields(problems):
    out = compare_solvers(problems[:20], "sqp", "ipopt")
    for key in ("median_ms", "p99_ms", "baseline_median_ms", "speedup", "max_cost_rel_diff"):
        assert key in out
    assert out["problems"] == 20
