"""``uuvsim yo``: fly one glider through yo's in a water column and draw what it met.

The glider dives and climbs between the two depths of ``--depth-band`` at the horizontal
``--speed`` through the water, flown by its LOWCTRL as in a mission, in the ``--ocean`` cast
(a CSV, or an ocean NetCDF's column at the origin) or the constant-density tank. It prints the
figures of the yo and, with ``--plot``, draws depth, density, pump and speed against time;
``--csv`` writes the arrays (what a published flight model, gliderflight's, takes as input).
"""

from __future__ import annotations

from uuvsim.commands import add_ocean_options, float_pair

HELP = "fly one glider through yo's in a water column; plot depth, density, pump and speed"


def add_arguments(parser):
    """Add this command's arguments to ``parser``."""
    add_ocean_options(parser)
    parser.add_argument(
        "--depth-band", type=float_pair("UPPER,LOWER", "m"), default=(10.0, 150.0),
        metavar="A,B", help="upper,lower depth to inflect at [m] (default 10,150)",
    )  # fmt: skip
    parser.add_argument(
        "--minutes", type=float, default=60.0, help="how long to fly [min] (default 60)"
    )
    parser.add_argument(
        "--speed", type=float, default=0.3, help="horizontal speed to hold [m/s] (default 0.3)"
    )
    parser.add_argument("--model", default="slocum", help="vehicle model (default: slocum)")
    parser.add_argument("--plot", default=None, metavar="PNG", help="draw the yo into this file")
    parser.add_argument("--csv", default=None, metavar="FILE", help="write the arrays as CSV")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")


def run(args) -> int:
    """Run the command."""
    import json
    from pathlib import Path

    from uuvsim.commands import writable_folder
    from uuvsim.output.yo_plot import plot_yo, write_yo_csv
    from uuvsim.plant.ocean_grid import ocean_from_file
    from uuvsim.plant.yo import fly_yo

    for option, name in (("--plot", args.plot), ("--csv", args.csv)):
        if name is not None:
            writable_folder(Path(name).parent, option)
    ocean = None if args.ocean is None else ocean_from_file(args.ocean, args.at)
    record = fly_yo(ocean, args.depth_band, 60.0 * args.minutes, args.speed, args.model)
    figures = {"model": args.model, "ocean": args.ocean or "tank", **record.summary()}
    if args.plot is not None:
        water = Path(args.ocean).name if args.ocean else "the tank"
        title = f"{args.model} yo {args.depth_band[0]:g}-{args.depth_band[1]:g} m in {water}"
        figures["plot"] = str(plot_yo(record, title, args.plot))
    if args.csv is not None:
        figures["csv"] = str(write_yo_csv(record, args.csv))
    if args.json:
        print(json.dumps(figures, indent=2))
        return 0
    print(
        f"{args.model} in {figures['ocean']}: {figures['inflections']} inflections between "
        f"{figures['depth_m'][0]:.1f} and {figures['depth_m'][1]:.1f} m in "
        f"{figures['duration_s'] / 60:.0f} min; density {figures['density_kg_m3'][0]:.3f}-"
        f"{figures['density_kg_m3'][1]:.3f} kg/m3, pump {figures['pump_cc'][0]:+.0f} to "
        f"{figures['pump_cc'][1]:+.0f} cc, mean speed {figures['mean_speed_m_s']:.3f} m/s"
    )
    for key in ("plot", "csv"):
        if key in figures:
            print(f"  wrote {figures[key]}")
    return 0
