"""uuvsim render: headless backend, overlays, MP4 written and read back, live recording."""

import os

import numpy as np
import pytest

from uuvsim.agent.module import AgentStatus
from uuvsim.render import RenderOptions, frame_count, render_result, select_backend
from uuvsim.render.backend import BackendChoice, probe_backend
from uuvsim.render.events import events_of_record

TINY = dict(width=160, height=96, fps=2.0)


def _duration(result):
    return (result.record.samples - 1) * result.units.sample_s


def _frames(path):
    import imageio.v2 as iio

    reader = iio.get_reader(path)
    try:
        meta = reader.get_meta_data()
        frames = np.array([f for f in reader])
    finally:
        reader.close()
    return meta, frames


def _red(img):
    """Pixels drawn in the vehicle-fault colour (red, not the hull's yellow)."""
    r, g, b = (img[..., c].astype(int) for c in range(3))
    return (r > 100) & (r > 2 * g) & (r > 2 * b)


def test_backend_is_chosen_and_said():
    choice = select_backend()
    assert isinstance(choice, BackendChoice)
    assert choice.name in choice.describe()
    assert os.environ["MUJOCO_GL"] == choice.name


def test_fallback_order(monkeypatch):
    from uuvsim.render import backend

    monkeypatch.setattr(backend, "_chosen", None)
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setattr(backend, "_activate", lambda name: None)  # keep this process as it is
    monkeypatch.setattr(
        backend, "probe_backend", lambda name: None if name == "osmesa" else "no EGL device"
    )
    choice = backend.select_backend()
    assert choice.name == "osmesa" and choice.failures == {"egl": "no EGL device"}
    assert choice.describe() == "osmesa (probed: egl failed: no EGL device; osmesa works)"
    monkeypatch.setattr(backend, "_chosen", None)
    monkeypatch.setattr(backend, "probe_backend", lambda name: "broken")
    with pytest.raises(backend.RenderError, match="no headless OpenGL backend"):
        backend.select_backend()


def test_probe_reports_a_broken_backend():
    assert probe_backend("no-such-gl", timeout=30) is not None


@pytest.mark.skipif(os.environ.get("MUJOCO_GL", "egl") != "egl", reason="EGL not selected")
def test_egl_renders():
    assert probe_backend("egl") is None


def test_events_tell_the_story(paper_run):
    result, _ = paper_run
    events = [(e.k, e.kind) for e in events_of_record(result.record, result.injector.specs)]
    assert (15, "communication") in events and (20, "recovered") in events  # f1
    assert (55, "vehicle") in events and (60, "rearranged") in events  # f2
    assert (80, "recovered") in events
    assert (95, "vehicle") in events and (100, "rearranged") in events  # f3
    assert any(kind == "escaping" for _, kind in events)
    assert any(kind == "dropped" for _, kind in events)
    # f1 is tolerated (no rearrangement before f2); the drop is not told as a rearrangement
    assert [k for k, kind in events if kind == "rearranged"] == [60, 100]


def test_the_video_tells_when_the_fleet_formed_as_the_metrics_count_it(paper_run):
    result, metrics = paper_run
    tolerance = result.scenario.formation.tolerance
    formed = [
        e.text
        for e in events_of_record(result.record, result.injector.specs, tolerance)
        if e.kind == "formed"
    ]
    expected = [f"formed after {metrics['initial_settling_samples']} samples"]
    expected += [
        f"re-formed after {r['settling_samples']} samples" for r in metrics["reconfigurations"]
    ]
    assert formed == expected


def test_tiny_render_reads_back(paper_run, tmp_path):
    result, _ = paper_run
    out = tmp_path / "tiny.mp4"
    sps = _duration(result) / 4.0  # the run in 4 video seconds
    summary = render_result(result, out, RenderOptions(**TINY, seconds_per_second=sps))
    expected = frame_count(_duration(result), TINY["fps"], sps)
    assert summary.frames == expected == 9
    meta, frames = _frames(out)
    assert meta["codec"] == "h264"
    assert frames.shape == (expected, TINY["height"], TINY["width"], 3)
    assert all(f.std() > 5 for f in frames), "a blank frame"
    diffs = [
        np.abs(a.astype(int) - b.astype(int)).mean()
        for a, b in zip(frames[:-1], frames[1:], strict=True)
    ]
    assert min(diffs) > 0.5, "consecutive frames do not change"
    assert not list(tmp_path.glob("*.part*")), "temporary file left behind"


def test_fault_colour_is_drawn_on_the_vehicle():
    from uuvsim.render.scene import FrameState
    from uuvsim.render.video import FrameComposer, PlacedFleet

    fleet = PlacedFleet(["V1", "V2"], seabed_depth=16.0)
    fleet.place([[0.0, 0.0], [30.0, 0.0]], [10.0, 10.0], [0.3, 0.0], [0.0, 0.0], [0.0, 0.0])
    options = RenderOptions(width=160, height=96, camera="chase", hud=False)

    def centre(status):
        composer = FrameComposer(fleet.model, ["V1", "V2"], options, "t", 1.0)
        pos = fleet.data.xpos[fleet.body_ids].copy()
        fs = FrameState(
            k=0,
            t=0.0,
            samples=1,
            positions=pos,
            headings=np.array([0.3, 0.0]),
            status=np.array([status, 0]),
            leader=np.array([0, 1]),
            slots=np.array([1, 2]),
            v0=None,
            trails=[pos[:1], pos[1:]],
        )
        try:
            img = composer.frame(fleet.data, fs)
        finally:
            composer.close()
        return img[20:76, 30:130]  # the chase camera keeps the slot-1 glider near the centre

    faulty, normal = centre(AgentStatus.VEHICLE_FAULT), centre(AgentStatus.NORMAL)
    assert _red(faulty).sum() > 20
    assert _red(normal).sum() < 5


def test_cli_render(paper_run, tmp_path):
    from uuvsim.cli import main

    result, _ = paper_run
    out = tmp_path / "cli.mp4"
    sps = str(_duration(result) / 3.0)  # 1 fps: frames at 0, 1/3, 2/3 and all of the run
    code = main(
        [
            "render",
            "--out",
            str(out),
            "--width",
            "128",
            "--height",
            "72",
            "--fps",
            "1",
            "--seconds-per-second",
            sps,
            "--camera",
            "top",
            "--quiet",
        ]
    )
    assert code == 0
    _, frames = _frames(out)
    assert len(frames) == 4


def test_cli_rejects_odd_size(tmp_path, capsys):
    from uuvsim.cli import main

    code = main(["render", "--out", str(tmp_path / "x.mp4"), "--width", "161", "--quiet"])
    assert code == 2
    assert "--width/--height" in capsys.readouterr().err
    assert not (tmp_path / "x.mp4").exists()


def _live_sim(plant_kind):
    """The paper's simulation, its plant swapped for a MuJoCo fleet when asked."""
    from uuvsim.scenario import load_scenario, scenario_path
    from uuvsim.simulation import Simulation

    sim = Simulation(load_scenario(scenario_path("paper_sect5"), []))
    if plant_kind == "mujoco":
        from uuvsim.plant.mujoco import MujocoPlant

        poses = sim.plant.poses()  # SI
        sim.plant = MujocoPlant(
            [(n, "slocum", x, y, th, 10.0) for n, (x, y, th) in zip(sim.names, poses, strict=True)],
            timestep=0.05,
        )
    return sim


@pytest.mark.parametrize("plant_kind", ["mujoco", "kinematic"])
def test_live_recorder(plant_kind, tmp_path):
    from uuvsim.render import LiveRecorder

    sim = _live_sim(plant_kind)
    out = tmp_path / f"live_{plant_kind}.mp4"
    ts = sim.units.sample_s
    # a frame every Ts / 4 simulated seconds; the loop ticks twice per sample
    options = RenderOptions(width=128, height=72, fps=4, seconds_per_second=ts)
    rec = LiveRecorder(out, options)
    sim.agents[0].status = AgentStatus.VEHICLE_FAULT  # as VFAULT would flag it
    for k in range(3):
        for half in (1, 2):
            if plant_kind == "mujoco":
                sim.plant.set_command(0, [0.3, -0.02, -200.0])
            sim.plant.advance(ts / 2)
            rec.on_tick(sim, k, (k + half / 2) * ts)
    assert rec.ticks_per_sample(sim) == 4
    summary = rec.close()
    # frames at t = 0, Ts/4, ..., 3 Ts
    assert summary.frames == 13
    _, frames = _frames(out)
    assert len(frames) == 13
    assert all(f.std() > 5 for f in frames)


def test_cli_run_with_video(tmp_path):
    from uuvsim.cli import main
    from uuvsim.errors import EXIT_FORMATION_FAILED

    out = tmp_path / "run.mp4"
    code = main(
        [
            "run",
            "--out",
            str(tmp_path / "out"),
            "--set",
            "mission.samples=6",
            "--no-plot",
            "--quiet",
            "--video",
            str(out),
            "--width",
            "128",
            "--height",
            "72",
            "--fps",
            "2",
            "--seconds-per-second",
            "100",
        ]
    )
    assert code == EXIT_FORMATION_FAILED  # six samples are too few to form, and it says so
    assert (tmp_path / "out" / "metrics.json").exists()
    _, frames = _frames(out)
    # 5 samples of Ts = 100 s at 2 frames per 100 simulated s, both ends included
    assert len(frames) == frame_count(500.0, 2.0, 100.0) == 11
    assert all(f.std() > 5 for f in frames)


def test_camera_frames_the_fleet_at_any_scale():
    from uuvsim.render.scene import CameraRig, FrameState, auto_magnification

    wedge = np.array([[0, 0], [-1, 1], [-1, -1], [-2, 2], [-2, -2]], float)
    distances = []
    for spacing in (1.41, 141.0, 1410.0):
        pos = np.column_stack([wedge * spacing / np.sqrt(2), np.full(5, -5.0)])
        fs = FrameState(
            0,
            0.0,
            1,
            pos,
            np.zeros(5),
            np.zeros(5, int),
            np.zeros(5, int),
            np.arange(1, 6),
            None,
            [pos[i : i + 1] for i in range(5)],
        )
        mag = auto_magnification(spacing)
        rig = CameraRig("follow", spacing_m=spacing, glider_length_m=1.5 * mag)
        distances.append(rig.target(fs)[3] / spacing)
    # the same picture at 1 m and 1 km spacing once gliders are magnified (true size at 1 m)
    assert distances[1] == pytest.approx(distances[2], rel=0.02)
    assert 2.0 < distances[1] < 6.0
