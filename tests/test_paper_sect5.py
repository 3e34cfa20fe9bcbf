"""The paper's Sect. 5 reproduced on the kinematic plant."""

import numpy as np

from tests.conftest import run_paper
from tests.test_formation import AFTER_F2, AFTER_F3
from uuvsim.agent.module import AgentStatus


def test_two_reconfigurations_with_the_papers_matrices(paper_run):
    _, m = paper_run
    recs = m["reconfigurations"]
    assert [(r["k"], r["cause"]) for r in recs] == [(60, "f2"), (100, "f3")]
    for rec, expected in zip(recs, (AFTER_F2, AFTER_F3), strict=True):
        for name, matrix in expected.items():
            assert rec[name] == matrix, (rec["k"], name)
        assert rec["agreed"]
    faults = {f["name"]: f for f in m["faults"]}
    assert not faults["f1"]["reconfigured"]
    assert faults["f2"]["reconfigured"] and faults["f3"]["reconfigured"]


def test_fleet_reforms_within_15_samples_and_never_collides(paper_run):
    _, m = paper_run
    assert m["initial_settling_samples"] is not None
    for rec in m["reconfigurations"]:
        assert rec["settling_samples"] is not None and rec["settling_samples"] <= 15
    assert m["min_separation"] >= m["collision_distance"]


def test_v1_keeps_formation_behind_v4_after_recovering(paper_run):
    result, m = paper_run
    (rec,) = [r for r in m["recoveries"] if r["fault"] == "f2"]
    assert rec["k"] == 80 and rec["settling_samples"] <= 15
    v1 = result.record
    assert np.all(v1.leader[80:, 0] == 4)  # V1 follows V4 from its leaf slot
    assert np.all(v1.slot[80:, 0] == 4)


def test_v3_escapes_and_is_dropped(paper_run):
    result, m = paper_run
    assert [d["vehicle"] for d in m["drops"]] == ["V3"]
    k_drop = m["drops"][0]["k"]
    states = result.record.fault_state[:, 2]
    assert np.all(states[100:k_drop] == AgentStatus.ESCAPING)
    assert np.all(states[k_drop:] == AgentStatus.DROPPED)


def test_applied_controls_respect_bounds_and_increments(paper_run):
    result, _ = paper_run
    s = result.plan.mpc
    rec = result.record
    u = rec.u[: rec.samples]
    state = rec.fault_state[: rec.samples]
    # stopped by a fault, or out of the mission after ESCAPE: not under FORMCTRL or ESCAPE
    moving = (state != AgentStatus.VEHICLE_FAULT) & (state != AgentStatus.DROPPED)
    tol = 1e-6
    assert np.all((u[moving] >= s.lower - tol) & (u[moving] <= s.upper + tol))
    # increments between consecutive samples where the vehicle was not stopped by a fault
    both = moving[1:] & moving[:-1]
    du = np.abs(np.diff(u, axis=0))[both]
    assert np.all(du <= s.max_increment + tol)
    assert np.all(u[..., 1] == 0)  # gliders cannot sway


def test_f1_has_no_visible_effect(paper_run):
    with_f1, m = paper_run
    without, m0 = run_paper("faults.f1.enabled=false")
    tol = m["formation_tolerance"]
    dist = np.linalg.norm(with_f1.record.q[..., :2] - without.record.q[..., :2], axis=-1)
    assert dist.max() < tol
    assert [r["k"] for r in m0["reconfigurations"]] == [60, 100]


def test_same_seed_same_metrics(paper_run):
    _, m = paper_run
    _, again = run_paper()
    drop = {"wall_s", "realtime_factor", "mpc"}
    assert {k: v for k, v in m.items() if k not in drop} == {
        k: v for k, v in again.items() if k not in drop
    }
    timing = {"median_ms", "p99_ms"}
    assert {k: v for k, v in m["mpc"].items() if k not in timing} == {
        k: v for k, v in again["mpc"].items() if k not in timing
    }


def test_lan_counts_every_message(paper_run):
    result, m = paper_run
    lan = m["lan"]
    # f1 silences V2 for 5 samples; V3 stops broadcasting once dropped after its escape
    k_drop = m["drops"][0]["k"]
    assert lan["messages_sent"] == 5 * 121 - 5 - (121 - k_drop)
    assert lan["bytes_sent"] > lan["messages_sent"] * 4
    assert lan["messages_delivered"] <= 4 * lan["messages_sent"]


def test_each_reconfiguration_knows_how_long_it_was_left_alone(paper_run):
    # f2's reconfiguration (k = 60) is disturbed when V1 recovers at k = 80; f3's (k = 100) is
    # left alone to the end of the 121 samples
    _, m = paper_run
    assert [r["undisturbed_samples"] for r in m["reconfigurations"]] == [20, 21]
