"""The bench's report structure on a tiny configuration (figures are not checked)."""

import json

from uuvsim.tools.bench import BenchConfig, format_table, run_bench


def test_bench_json_structure_on_a_tiny_configuration():
    config = BenchConfig(
        paper_samples=8,
        mpc_repeats=1,
        paper_runs=1,
        scaling_sizes=(2, 3),
        scaling_samples=4,
        scaling_runs=2,
        mujoco_samples=1,
        mujoco_runs=2,
        env_samples=1,
        env_runs=2,
    )
    report = json.loads(json.dumps(run_bench(config)))
    mpc = report["mpc"]
    for key in ("median_ms", "p99_ms", "baseline_median_ms", "speedup", "max_cost_rel_diff"):
        assert key in mpc
    assert mpc["problems"] > 0 and mpc["speedup"] > 0
    assert report["paper_kinematic_s"] > 0
    mj = report["mujoco"]
    assert set(mj) >= {"raw_steps_per_s", "full_steps_per_s", "ratio"}
    assert mj["steps"] == 600  # one 30 s sample at 0.05 s
    assert mj["raw_contacts"] == 0  # the raw steps are of gliders in open water, like the mission
    assert abs(mj["ratio"] - mj["full_steps_per_s"] / mj["raw_steps_per_s"]) < 1e-12
    assert len(mj["runs_full_steps_per_s"]) == len(mj["runs_raw_steps_per_s"]) == 2
    assert [row["n"] for row in report["scaling"]] == [2, 3]
    for row in report["scaling"]:
        assert row["per_agent_ms"] > 0 and row["total_s"] > 0
        # each turn repeats a smaller fleet to about the agent-samples of the largest
        assert len(row["runs_per_agent_ms"]) == 2 * {2: 2, 3: 1}[row["n"]]
        assert min(row["runs_per_agent_ms"]) <= row["per_agent_ms"] <= max(row["runs_per_agent_ms"])
        assert abs(row["per_agent_ms"] * row["n"] * row["samples"] / 1e3 - row["total_s"]) < 1e-9
    env = report["env"]
    assert env["ticks"] == 60  # one 30 s sample of 0.5 s ticks
    assert abs(env["ratio"] - env["env_ticks_per_s"] / env["flight_ticks_per_s"]) < 1e-12
    assert len(env["runs_env_ticks_per_s"]) == len(env["runs_flight_ticks_per_s"]) == 2
    assert "Scaling" in format_table(report) and "dm_control environment" in format_table(report)
