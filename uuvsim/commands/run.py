"""``uuvsim run``: run a scenario headless and write metrics, the NetCDF log and plots."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from uuvsim.commands import add_overrides, writable_file, writable_folder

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
    parser.add_argument(
        "--gains",
        metavar="FILE",
        default=None,
        help="fly LOWCTRL with this gains file from 'uuvsim tune' (MuJoCo plant), not the "
        "committed one",
    )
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
    """Run the command: 0 if the fleet formed without collision, 4 if not, 130 if interrupted."""
    from uuvsim.errors import EXIT_FORMATION_FAILED, SimulationError, UserError
    from uuvsim.output.metrics import formation_failures
    from uuvsim.output.run_files import write_outputs
    from uuvsim.progress import Progress
    from uuvsim.scenario import load_scenario, scenario_path
    from uuvsim.simulation import Simulation

    overrides = list(args.overrides)
    if args.seed is not None:
        overrides.append(f"seed={args.seed}")
    if args.gains is not None:
        gains = Path(args.gains)
        if not gains.is_file():
            raise UserError(f"--gains {gains}: gains file not found; write one with 'uuvsim tune'")
        overrides.append(f"plant.gains={json.dumps(str(gains.resolve()))}")
    scenario = load_scenario(scenario_path(args.scenario), overrides)
    out = writable_folder(args.out)  # before any work: a run's results are never lost
    if args.video:
        writable_file(args.video, "--video")
    for warning in scenario.warnings():
        print(f"uuvsim run: warning: {scenario.source}: {warning}", file=sys.stderr)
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
    bar = Progress(scenario.mission.samples, scenario.name, "sample", enabled=not args.quiet)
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
    problems = formation_failures(metrics)
    for problem in problems:
        print(f"uuvsim run: {problem}", file=sys.stderr)
    return EXIT_FORMATION_FAILED if problems else 0


def _after(samples: int | None, done: str) -> str:
    return f"never {done}" if samples is None else f"{done} after {samples} samples"


def _summary(metrics: dict, out: Path) -> str:
    lines = [
        f"{metrics['scenario']}: {metrics['samples']} samples in {metrics['wall_s']:.2f} s wall",
        f"  initial formation {_after(metrics['initial_settling_samples'], 'reached')}; "
        f"min separation {metrics['min_separation']:.3f}, in 3-D "
        f"{metrics['min_separation_3d']:.3f} (collision distance {metrics['collision_distance']})",
    ]
    for r in metrics["reconfigurations"]:
        lines.append(
            f"  k={r['k']}: {r['cause']} ({r['kind']} fault of {r['vehicle']}) -> slots "
            f"{json.dumps(r['slots'])}; {_after(r['settling_samples'], 're-formed')}"
        )
    mpc = metrics["mpc"]
    lines.append(
        f"  ND-MPC: {mpc['solves']} solves, median {mpc['median_ms']:.2f} ms, p99 "
        f"{mpc['p99_ms']:.2f} ms, {mpc['failures']} failures, {mpc['stability_relaxed']} "
        "samples with (20) relaxed"
    )
    lines.append(f"  wrote {out}/metrics.json, {out}/trajectory.nc and the figures in {out}/")
    return "\n".join(lines)
