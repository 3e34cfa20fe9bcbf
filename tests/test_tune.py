"""``uuvsim tune``: linearisation, design margins, and a gains file LOWCTRL loads."""

import numpy as np
import pytest

from controllers.lowctrl import GliderLowctrl, load_gains
from uuvsim.plant.mujoco import MujocoPlant
from uuvsim.tools import tune as T
from uuvsim.units import FormationUnits


@pytest.fixture(scope="module")
def result():
    # Small grids around the committed design keep this quick; the CLI searches the full ones.
    return T.tune(
        heading_grid=((1.0, 2.0), (6.0,), (240.0,)),
        speed_grid=((700.0, 1500.0), (20.0,), (10.0,)),
    )


def test_linearisation_matches_the_steady_glide_physics():
    trim = T.trim("slocum", "dive")
    closed = T.close_pitch_loop(T.linearise(trim))
    # Speed per cc: d(k sqrt(cc))/d(cc) = k / (2 sqrt(cc)) in the steady-glide model; a dive
    # gets faster as the pump goes more negative.
    k = trim.horizontal_speed / np.sqrt(T.TRIM_PUMP_CC)
    slope = np.real(T._siso(closed, "speed", "pump").dcgain())
    assert slope == pytest.approx(-k / (2 * np.sqrt(T.TRIM_PUMP_CC)), rel=0.05)
    # Yaw rate per rudder: positive (port rudder turns to port), about 20 deg/s per rad.
    turn = np.real(T._siso(closed, "yaw_rate", "rudder").dcgain())
    assert 0.2 < turn < 0.5
    # The heading channel keeps its integrator, and nothing else is unstable.
    poles = np.abs(T._siso(closed, "heading", "rudder").poles())
    assert np.sum(np.isclose(poles, 1.0, atol=1e-6)) == 1 and poles.max() < 1 + 1e-6


def test_the_design_has_positive_margins(result):
    for loop in (result.heading, result.speed):
        assert loop.gain_margin_db > T.MIN_GAIN_MARGIN_DB > 0
        assert loop.phase_margin_deg > T.MIN_PHASE_MARGIN_DEG > 0
    assert result.heading.nonlinear.overshoot <= 10.0
    assert abs(result.speed.nonlinear.steady_state_error) < 0.003


def test_the_gains_file_is_written_and_lowctrl_flies_with_it(result, tmp_path):
    files = T.write_outputs(result, tmp_path)
    names = {p.name for p in files}
    assert {"slocum.json", "bode_heading.png", "step_speed.png", "tune_report.json"} <= names
    gains = load_gains(tmp_path / "slocum.json")
    assert gains.heading.kp == result.gains.heading.kp
    assert gains.design["heading"]["phase_margin_deg"] > 0
    plant = MujocoPlant([("g", "slocum", 0, 0, 0, 20.0)], timestep=0.05)
    ctrl = GliderLowctrl(plant, 0, FormationUnits(30.0, 30.0), gains=gains)
    assert ctrl.gains == gains


def test_the_committed_gains_meet_the_margins():
    design = load_gains().design
    assert design["heading"]["phase_margin_deg"] > 0 and design["heading"]["gain_margin_db"] > 0
    assert design["speed"]["phase_margin_deg"] > 0 and design["speed"]["gain_margin_db"] > 0


def test_design_targets_are_met_and_recorded(result):
    targets = T.DesignTargets(phase_margin_deg=60.0, max_bandwidth_rad_s=0.1)
    assert targets.meets(gm=10.0, pm=61.0, wc=0.05)
    assert not targets.meets(gm=10.0, pm=59.0, wc=0.05)  # phase margin
    assert not targets.meets(gm=10.0, pm=61.0, wc=0.2)  # too fast
    assert not T.DesignTargets(gain_margin_db=12.0).meets(gm=11.0, pm=80.0, wc=0.05)
    assert result.gains.design["targets"]["phase_margin_deg"] == T.MIN_PHASE_MARGIN_DEG


def test_run_flies_a_gains_file_given_on_the_command_line(tmp_path, capsys):
    from uuvsim.cli import main

    argv = ["run", "paper_sect5_mujoco", "--quiet", "--no-plot", "--set", "mission.samples=2"]
    assert main([*argv, "--out", str(tmp_path / "a"), "--gains", str(tmp_path / "none.json")]) == 2
    assert "--gains" in capsys.readouterr().err
    broken = tmp_path / "broken.json"
    broken.write_text("{ not json")
    assert main([*argv, "--out", str(tmp_path / "b"), "--gains", str(broken)]) == 2
    assert str(broken) in capsys.readouterr().err  # it is this file that was loaded
