"""``uuvsim run``: run a scenario headless and write metrics, the NetCDF log and plots."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from uuvsim.commands import add_overrides

HELP = "run a scenario headless and write metrics.json, trajectory.nc and plots"


def add_arguments(parser) -> None:
    """Add this command's arguments to ``parser``."""
    parser.add_argument(
        "scenario",
        nargs="?",
        default=None,
        help="scenario file, or the name of one in scenarios/ (default: paper_sect5)",
    )
    parser.add_argument("--out", default="out", help="output folder (default: out)")
    parser.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    add_overrides(parser)
    parser.add_argument("--no-plot", action="store_true", help="skip the plots")
    parser.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    parser.add_argument(
        "--video",
        default=None,
        metavar="FILE.mp4",
        help="also render a video of the run (H.264 MP4, offscreen; see uuvsim render)",
    )
    from uuvsim.commands.render import add_video_arguments

    add_video_arguments(parser)


def run(args) -> int:
    """Run the command."""
    from tqdm import tqdm

    from uuvsim.errors import SimulationError
    from uuvsim.report import write_outputs
    from uuvsim.scenario import load_scenario, scenario_path
    from uuvsim.simulation import Simulation

    overrides = list(args.overrides)
    if args.seed is not None:
        overrides.append(f"seed={args.seed}")
    scenario = load_scenario(scenario_path(args.scenario), overrides)
    out = Path(args.out)
    recorder = video_options = None
    if args.video:
        # The OpenGL backend must be chosen before the plant loads MuJoCo.
        from uuvsim.commands.render import live_video, options_from_args
        from uuvsim.render import LiveRecorder, select_backend

        video_options = options_from_args(args)
        choice = select_backend()
        if not args.quiet:
            print(f"uuvsim run: OpenGL backend {choice.describe()}", file=sys.stderr)
        if live_video(scenario):
            recorder = LiveRecorder(args.video, video_options)
    sim = Simulation(scenario)
    bar = tqdm(
        total=scenario.mission.samples,
        desc=scenario.name,
        unit="sample",
        disable=args.quiet or not sys.stderr.isatty(),
    )
    video = None
    try:
        if recorder is not None:
            result = sim.run(progress=lambda k: bar.update(1), on_tick=recorder.on_tick)
        else:
            result = sim.run(progress=lambda k: bar.update(1))
    except SimulationError:
        if sim.partial_result is not None:
            write_outputs(sim.partial_result, out, plot=False)
        raise
    finally:
        bar.close()
        if recorder is not None:
            video = recorder.close()
    metrics = write_outputs(result, out, plot=not args.no_plot)
    if video_options is not None and recorder is None:
        from uuvsim.render import render_result

        video = render_result(result, args.video, video_options)
    if not args.quiet:
        print(_summary(metrics, out))
        if video is not None:
            from uuvsim.commands.render import describe

            print(f"  {describe(video)}")
    if result.interrupted:
        print(f"uuvsim run: {result.interrupted}; partial log written to {out}", file=sys.stderr)
        return 130
    return 0


def _summary(metrics: dict, out: Path) -> str:
    lines = [
        f"{metrics['scenario']}: {metrics['samples']} samples in {metrics['wall_s']:.2f} s wall",
        f"  initial formation reached after {metrics['initial_settling_samples']} samples; "
        f"min separation {metrics['min_separation']:.3f} (collision distance "
        f"{metrics['collision_distance']})",
    ]
    for r in metrics["reconfigurations"]:
        lines.append(
            f"  k={r['k']}: {r['cause']} ({r['kind']} fault of {r['vehicle']}) -> slots "
            f"{json.dumps(r['slots'])}; re-formed after {r['settling_samples']} samples"
        )
    mpc = metrics["mpc"]
    lines.append(
        f"  ND-MPC: {mpc['solves']} solves, median {mpc['median_ms']:.2f} ms, p99 "
        f"{mpc['p99_ms']:.2f} ms, {mpc['failures']} failures, {mpc['stability_relaxed']} "
        "samples with (20) relaxed"
    )
    lines.append(f"  wrote {out}/metrics.json, {out}/trajectory.nc and the figures in {out}/")
    return "\n".join(lines)
