"""``uuvsim tune``: design LOWCTRL's gains against the MuJoCo glider and write the gains file.

Linearises the glider about steady dives and climbs, designs the heading and speed loops,
reports their gain and phase margins and the step responses of the linear design and of the
nonlinear MuJoCo plant side by side, and writes ``<vehicle>.json`` (the file LOWCTRL loads),
``tune_report.json`` and Bode and step plots into ``--out``.
"""

from __future__ import annotations

#: (option, DesignTargets field, unit, meaning)
TARGET_OPTIONS = (
    ("--phase-margin", "phase_margin_deg", "DEG", "least phase margin of both loops"),
    ("--gain-margin", "gain_margin_db", "DB", "least gain margin of both loops"),
    ("--overshoot", "overshoot_pct", "PCT", "largest overshoot of the linear steps"),
    (
        "--nonlinear-overshoot",
        "nonlinear_overshoot_pct",
        "PCT",
        "largest overshoot of the 30 deg heading step on MuJoCo",
    ),
    ("--max-bandwidth", "max_bandwidth_rad_s", "RAD_S", "highest crossover of either loop"),
)

HELP = "design LOWCTRL's gains on the linearised MuJoCo glider and check them on the plant"


def add_arguments(parser) -> None:
    """Add this command's arguments to ``parser``."""
    from uuvsim.tools.tune_targets import DesignTargets

    parser.add_argument("--vehicle", default="slocum", help="vehicle model (default: slocum)")
    parser.add_argument(
        "--out",
        default="out/tune",
        help="folder for the gains file, report and plots (default: out/tune); "
        "'--out controllers/gains' replaces the committed default gains",
    )
    targets = parser.add_argument_group("design targets")
    for option, field, unit, what in TARGET_OPTIONS:
        default = getattr(DesignTargets(), field)
        targets.add_argument(
            option,
            type=float,
            default=default,
            dest=field,
            metavar=unit,
            help=f"{what} (default {'any' if default is None else format(default, 'g')})",
        )


def run(args) -> int:
    """Run the command."""
    import sys
    import time
    import warnings

    from uuvsim.commands import writable_folder
    from uuvsim.tools.tune import tune, write_outputs
    from uuvsim.tools.tune_targets import DesignTargets

    writable_folder(args.out)  # before the minute of design and checks
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # python-control's notes on its frequency grids
        t0 = time.monotonic()
        result = tune(
            args.vehicle,
            targets=DesignTargets(**{f: getattr(args, f) for _, f, _, _ in TARGET_OPTIONS}),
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
