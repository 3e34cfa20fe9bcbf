"""The seabed and the altimeter: a glider inflects before a rising bottom; a blind one strikes."""

import json

import numpy as np
import pytest

from controllers.lowctrl import GliderLowctrl
from uuvsim.cli import main
from uuvsim.plant.mujoco import Altimeter, MujocoPlant
from uuvsim.units import FormationUnits


def _fly_toward_a_rising_seabed(altimeter_works: bool, seconds: float = 1500.0):
    # the seabed rises eastward from 90 m (0.15 m per metre); the depth band reaches 150 m, so
    # only the altimeter (inflect 10 m above the bottom) keeps the glider off it
    plant = MujocoPlant(
        [("g", "slocum", 0, 0, 0, 15.0)], timestep=0.05, seabed_depth=90.0,
        seabed_slope=(-0.15, 0.0),
    )  # fmt: skip
    ctrl = GliderLowctrl(
        plant, 0, FormationUnits(30.0, 30.0), depth_band=(10.0, 150.0), min_altitude=10.0
    )
    plant.set_altimeter_failed(0, not altimeter_works)
    ctrl.set_reference(0.0, 0.3)  # east, up the slope
    altitude, touched, east = [], [], []
    for _ in range(int(seconds / 0.5)):
        plant.set_command(0, ctrl.tick())
        plant.advance(0.5)
        s = plant.vehicle_state(0)
        altitude.append(s.altitude)
        touched.append(bool(plant.on_the_bottom()[0]))
        east.append(s.position[0])
    return np.array(altitude), np.array(touched), np.array(east)


def test_a_glider_inflects_on_its_altimeter_over_a_rising_seabed():
    altitude, touched, east = _fly_toward_a_rising_seabed(True)
    assert not touched.any()
    assert altitude.min() > 5.0  # inflected at 10 m, the pump's reversal taking some of it
    assert east[-1] > 400.0  # it got up the slope, where the bottom is at 30 m
    assert altitude.min() < 12.0  # and it did use the altimeter (the band alone reaches 150 m)


def test_with_its_altimeter_failed_it_strikes_the_bottom_and_stays():
    altitude, touched, east = _fly_toward_a_rising_seabed(False)
    first = int(np.argmax(touched))
    assert touched.any() and altitude[first] < 0.5
    assert east[-1] - east[first] < 5.0  # held on the bottom: it never reaches the band's end


def test_the_flight_data_carry_the_altimeters_range_or_minus_one():
    plant = MujocoPlant([("g", "slocum", 0, 0, 0, 20.0)], seabed_depth=60.0)
    from controllers.flight_data import FLIGHT_FIELDS

    altitude = plant.flight_data(0)[FLIGHT_FIELDS.index("altitude")]
    assert altitude == pytest.approx(40.0 - 0.09, abs=0.02)  # the sensor sits 9 cm below the CB
    plant.set_altimeter_failed(0)
    assert plant.flight_data(0)[FLIGHT_FIELDS.index("altitude")] == -1.0


@pytest.mark.parametrize("blind", [False, True])
def test_a_mission_over_a_rising_seabed_counts_the_strikes_of_a_blind_glider(tmp_path, blind):
    args = ["run", "paper_sect5_mujoco", "--out", str(tmp_path), "--no-plot", "--quiet",
            "--set", "plant.seabed_depth_m=60", "--set", "plant.seabed_slope=[0, -0.04]",
            "--set", "plant.min_altitude_m=8", "--set", "mission.samples=70",
            "--set", "faults.f2.enabled=false", "--set", "faults.f3.enabled=false"]  # fmt: skip
    if blind:
        args += ["--set", 'faults.f9={kind="altimeter", vehicle="V4", start=0}']
    main(args)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    struck = {s["vehicle"] for s in metrics["bottom_strikes"]}
    assert struck == ({"V4"} if blind else set())


def test_an_altimeter_fault_needs_the_mujoco_plant(capsys):
    code = main(
        ["run", "paper_sect5", "--set", 'faults.f9={kind="altimeter", vehicle="V4", start=0}']
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "faults.f9.kind" in err[0]


def test_the_altimeters_noise_has_its_sigma_and_the_same_seed_gives_the_same_readings():
    from controllers.flight_data import FLIGHT_FIELDS

    def readings(seed, sigma=0.5):
        plant = MujocoPlant([("g", "slocum", 0, 0, 0, 20.0)], seabed_depth=60.0,
                            altimeter=Altimeter(100.0, sigma, seed))  # fmt: skip
        out = []
        for _ in range(400):
            plant.advance(0.5)
            out.append(plant.flight_data(0)[FLIGHT_FIELDS.index("altitude")])
        return np.array(out), plant.data.sensordata[plant._altimeter[0]]

    noisy, raw = readings(7)
    assert np.std(noisy) == pytest.approx(0.5, rel=0.1)
    assert np.mean(noisy) == pytest.approx(raw, abs=0.1)  # about 40 m, unbiased
    assert np.array_equal(noisy, readings(7)[0]) and not np.array_equal(noisy, readings(8)[0])
    quiet, raw = readings(7, sigma=0.0)
    assert np.all(quiet == quiet[0]) or np.ptp(quiet) < 0.05  # the glider drifts a little
    short = MujocoPlant(
        [("g", "slocum", 0, 0, 0, 20.0)], seabed_depth=60.0, altimeter=Altimeter(30.0)
    )
    assert short.flight_data(0)[FLIGHT_FIELDS.index("altitude")] == -1.0  # 40 m: beyond range


def test_the_compiled_flight_reads_the_noisy_altimeter_as_the_tick_by_tick_one_to_the_bit():
    from controllers.lowctrl import FleetLowctrl

    runs = []
    for compiled in (False, True):
        plant = MujocoPlant(
            [("a", "slocum", 0, 0, 0, 12.0), ("b", "slocum", 40, 0, 1.0, 20.0)], timestep=0.05,
            seabed_depth=45.0, altimeter=Altimeter(100.0, 0.8, 3),
        )  # fmt: skip
        units = FormationUnits(30.0, 30.0)
        ctrls = [GliderLowctrl(plant, i, units, depth_band=(10.0, 150.0), min_altitude=10.0)
                 for i in range(2)]  # fmt: skip
        fleet = FleetLowctrl(ctrls)
        for _ in range(6):
            for c in ctrls:
                c.set_setpoint([0.3, 0.0, 0.0])
            if compiled:
                assert fleet.fly(60, 0.5)
            else:
                for _ in range(60):
                    plant.set_commands(fleet.tick(0.5))
                    plant.advance(0.5)
        runs.append(np.concatenate([plant.data.qpos, plant.data.qvel]))
        assert plant.vehicle_state(0).depth < 40.0  # the altimeter turned the dives
    assert np.array_equal(runs[0], runs[1])
