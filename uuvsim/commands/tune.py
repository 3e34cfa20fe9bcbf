"""``uuvsim tune``: design LOWCTRL's gains against the MuJoCo glider and write the gains file.

Linearises the glider about steady dives and climbs, designs the heading and speed loops,
reports their gain and phase margins and the step responses of the linear design and of the
nonlinear MuJoCo plant side by side, and writes ``<vehicle>.json`` (the file LOWCTRL loads),
``tune_report.json`` and Bode and step plots into ``--out``.
"""

from __future__ import annotations

HELP = "design LOWCTRL's gains on the linearised MuJoCo glider and check them on the plant"


def add_arguments(parser) -> None:
    """Add this command's arguments to ``parser``."""
    parser.add_argument("--vehicle", default="slocum", help="vehicle model (default: slocum)")
    parser.add_argument(
        "--out",
        default="out/tune",
        help="folder for the gains file, report and plots (default: out/tune); "
        "'--out controllers/gains' replaces the committed default gains",
    )
    from uuvsim.tune import DesignTargets

    d = DesignTargets()
    targets = parser.add_argument_group("design targets")
    targets.add_argument(
        "--phase-margin",
        type=float,
        default=d.phase_margin_deg,
        metavar="DEG",
        help=f"least phase margin of both loops (default {d.phase_margin_deg:g})",
    )
    targets.add_argument(
        "--gain-margin",
        type=float,
        default=d.gain_margin_db,
        metavar="DB",
        help=f"least gain margin of both loops (default {d.gain_margin_db:g})",
    )
    targets.add_argument(
        "--overshoot",
        type=float,
        default=d.overshoot_pct,
        metavar="PCT",
        help=f"largest linear step overshoot (default {d.overshoot_pct:g})",
    )
    targets.add_argument(
        "--nonlinear-overshoot",
        type=float,
        default=d.nonlinear_overshoot_pct,
        metavar="PCT",
        help=f"largest overshoot of the 30 deg step on MuJoCo (default "
        f"{d.nonlinear_overshoot_pct:g})",
    )
    targets.add_argument(
        "--max-bandwidth",
        type=float,
        default=None,
        metavar="RAD_S",
        help="highest crossover frequency of either loop (default: any)",
    )


def run(args) -> int:
    """Run the command."""
    import sys
    import time
    import warnings

    from uuvsim.commands import writable_folder
    from uuvsim.tune import DesignTargets, tune, write_outputs

    writable_folder(args.out)  # before the minute of design and checks
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # python-control's notes on its frequency grids
        t0 = time.monotonic()
        result = tune(
            args.vehicle,
            targets=DesignTargets(
                args.phase_margin,
                args.gain_margin,
                args.overshoot,
                args.nonlinear_overshoot,
                args.max_bandwidth,
            ),
            stage=lambda words: print(
                f"tune: {words} ({time.monotonic() - t0:.0f} s)", file=sys.stderr, flush=True
            ),
        )
        files = write_outputs(result, args.out)
    g = result.gains
    print(f"LOWCTRL gains for {g.vehicle} (sample time {g.dt} s)")
    print(
        f"  heading: kp {g.heading.kp:g}, ki {g.heading.ki:.4g} 1/s, kd {g.heading.kd:g} s, "
        f"scheduled from {g.heading.design_speed:.3f} m/s; yaw rate per rudder "
        f"{g.heading.turn_gain:.3f} 1/s"
    )
    print(
        f"  speed:   kp {g.speed.kp:g} cc s/m, ki {g.speed.ki:g} cc/m, pre-filter "
        f"{g.speed.reference_tau:g} s, feed-forward {g.speed.k_horizontal:.4f} m/s per sqrt(cc)"
    )
    print(
        f"  pitch:   kp {g.pitch.kp:g}, ki {g.pitch.ki:g}, kd {g.pitch.kd:g} at "
        f"±{g.pitch.glide_pitch_deg:g} deg"
    )
    header = f"  {'':34s}{'rise s':>8s}{'overshoot %':>13s}{'settling s':>12s}{'ss error':>11s}"
    for name, loop, unit, step in (
        ("heading", result.heading, "deg", "30 deg"),
        ("speed", result.speed, "m/s", "+0.05 m/s"),
    ):
        print(
            f"{name} loop: gain margin {loop.gain_margin_db:.1f} dB, phase margin "
            f"{loop.phase_margin_deg:.1f} deg, crossover {loop.crossover_rad_s:.3f} rad/s "
            "(worst of dive and climb)"
        )
        print(header)
        for label, f in (("linear design", loop.linear), ("MuJoCo plant", loop.nonlinear)):
            print(
                f"  {step + ' step, ' + label:34s}{f.rise_time:8.1f}{f.overshoot:13.1f}"
                f"{f.settling_time:12.1f}{f.steady_state_error:11.4f} {unit}"
            )
    for path in files:
        print(f"wrote {path}")
    return 0
