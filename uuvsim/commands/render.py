"""``uuvsim render``: run a scenario and render it to an MP4, headless (EGL, else OSMesa)."""

from __future__ import annotations

import inspect
import sys

from uuvsim.commands import add_overrides, writable_file

HELP = "run a scenario and render a video of it (H.264 MP4, offscreen)"


def add_arguments(parser) -> None:
    """Add this command's arguments to ``parser``."""
    parser.add_argument(
        "scenario",
        nargs="?",
        default=None,
        help="scenario file, or the name of one in scenarios/ (default: paper_sect5)",
    )
    parser.add_argument("--out", default="out.mp4", help="video file to write (default: out.mp4)")
    add_video_arguments(parser)
    parser.add_argument("--no-hud", action="store_true", help="no counter, legend or captions")
    parser.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    add_overrides(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bars or summary")


def add_video_arguments(parser) -> None:
    """Add the options of how a video is made (size, rate, camera, scales) to ``parser``."""
    parser.add_argument("--width", type=int, default=1280, help="frame width (default: 1280)")
    parser.add_argument("--height", type=int, default=720, help="frame height (default: 720)")
    parser.add_argument("--fps", type=float, default=25.0, help="video frame rate (default: 25)")
    parser.add_argument(
        "--camera",
        choices=("follow", "top", "chase"),
        default="follow",
        help="follow: behind and above the fleet; top: from above, north up; chase: close "
        "behind the lead glider (default: follow)",
    )
    parser.add_argument(
        "--seconds-per-second",
        type=float,
        default=None,
        metavar="S",
        help="simulated seconds per video second (default: the whole run in 20 s of video)",
    )
    parser.add_argument(
        "--display-scale",
        type=float,
        default=None,
        metavar="M",
        help="metres drawn per formation unit for gliders placed at kinematic poses (default: "
        "the scenario's length unit, at least 2.5 m so that gliders do not overlap)",
    )
    parser.add_argument(
        "--trail",
        type=float,
        default=None,
        metavar="SECONDS",
        help="trail length in simulated seconds (default: the whole run)",
    )
    parser.add_argument(
        "--glider-scale",
        type=float,
        default=None,
        metavar="X",
        help="draw gliders X times larger than life (default: chosen from the formation "
        "spacing, a glider about a quarter of it; 24 at 141 m)",
    )


def options_from_args(args):
    """The :class:`~uuvsim.render.RenderOptions` of parsed arguments."""
    from uuvsim.render import RenderOptions

    return RenderOptions(
        width=args.width,
        height=args.height,
        fps=args.fps,
        camera=args.camera,
        seconds_per_second=args.seconds_per_second,
        display_scale_m=args.display_scale,
        trail_s=args.trail,
        glider_scale=args.glider_scale,
        hud=not getattr(args, "no_hud", False),
    ).validated()


def live_video(scenario) -> bool:
    """Whether a run of ``scenario`` is rendered as it goes (a MuJoCo plant: true attitudes).

    A kinematic run is rendered from its record afterwards, interpolated between samples, which
    is smoother than the one pose per sample the kinematic plant has at each tick.
    """
    return getattr(scenario.plant, "kind", "kinematic") == "mujoco"


def describe(summary) -> str:
    """One line about a video written."""
    return (
        f"wrote {summary.path}: {summary.frames} frames {summary.width}x{summary.height} at "
        f"{summary.fps:g} fps ({summary.frames / summary.fps:.1f} s, 1 s = "
        f"{summary.seconds_per_second:g} simulated s), rendered at {summary.render_fps:.1f} "
        f"frames/s with {summary.backend}"
    )


def run(args) -> int:
    """Run the command."""
    from tqdm import tqdm

    from uuvsim.progress import Progress

    # The backend must be chosen before anything loads OpenGL.
    from uuvsim.render import LiveRecorder, render_result, select_backend

    options = options_from_args(args)
    choice = select_backend()
    show = not args.quiet and sys.stderr.isatty()
    if not args.quiet:
        print(f"uuvsim render: OpenGL backend {choice.describe()}", file=sys.stderr)

    from uuvsim.scenario import load_scenario, scenario_path
    from uuvsim.simulation import Simulation

    overrides = list(args.overrides)
    if args.seed is not None:
        overrides.append(f"seed={args.seed}")
    scenario = load_scenario(scenario_path(args.scenario), overrides)
    out = writable_file(args.out)
    sim = Simulation(scenario)
    # A MuJoCo run is rendered live from its plant (true attitudes, control surfaces); a
    # kinematic run from its record afterwards, interpolated between samples, which is smoother
    # than the one pose per sample the kinematic plant has at each tick.
    live = "on_tick" in inspect.signature(sim.run).parameters and live_video(scenario)
    sim_bar = Progress(scenario.mission.samples, "simulate", "sample", enabled=not args.quiet)
    frame_bar = tqdm(desc="render", unit="frame", disable=not show)
    try:
        if live:
            # Frames are rendered as the run goes, from the plant itself (MuJoCo or kinematic).
            recorder = LiveRecorder(out, options, progress=lambda f: frame_bar.update(1))
            try:
                sim.run(progress=lambda k: sim_bar.update(1), on_tick=recorder.on_tick)
            finally:
                summary = recorder.close()
        else:
            result = sim.run(progress=lambda k: sim_bar.update(1))
            sim_bar.close()

            def progress(done):
                if isinstance(done, tuple):
                    frame_bar.total = done[1]
                    frame_bar.refresh()
                else:
                    frame_bar.update(1)

            summary = render_result(result, out, options, progress=progress)
    finally:
        sim_bar.close()
        frame_bar.close()
    if summary is None:
        print("uuvsim render: no frame was rendered", file=sys.stderr)
        return 1
    if not args.quiet:
        print(describe(summary))
    return 0
