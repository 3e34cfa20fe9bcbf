"""``uuvsim glide``: fly one MuJoCo glider to a steady glide and report the glide figures.

Sign convention: ``--pitch`` is the magnitude of the pitch to hold; the sign of
``--ballast-cc`` picks the direction (positive climbs nose up, negative dives nose down).
Reported angles are signed: pitch positive nose up, glide angle positive climbing, angle of
attack = pitch - glide angle; vertical speed positive up.
"""

from __future__ import annotations

from uuvsim.commands import add_ocean_options, float_pair

HELP = "fly one MuJoCo glider until its glide is steady and report the glide figures"


def add_arguments(parser):
    """Add this command's arguments to ``parser``."""
    parser.add_argument(
        "--pitch",
        type=float,
        required=True,
        metavar="DEG",
        help="pitch to hold [deg], as a magnitude; the ballast sign picks climb or dive",
    )
    parser.add_argument(
        "--ballast-cc",
        type=float,
        required=True,
        metavar="CC",
        help="buoyancy-engine volume change [cc]: positive climbs, negative dives",
    )
    parser.add_argument(
        "--current",
        type=float_pair("U,V", "m/s"),
        default=(0.0, 0.0),
        metavar="U,V",
        help="uniform current east,north [m/s]; write --current=-0.1,0.2 for a negative U",
    )
    parser.add_argument("--model", default="slocum", help="vehicle model (default: slocum)")
    parser.add_argument(
        "--timestep", type=float, default=0.05, help="physics time step [s] (default: 0.05)"
    )
    parser.add_argument(
        "--depth", type=float, default=None, metavar="M",
        help="depth to start the glide at [m] (default 60 m, or 60 m above the seabed to climb)",
    )  # fmt: skip
    add_ocean_options(parser)
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")


def run(args) -> int:
    """Run the command."""
    import json

    from uuvsim.plant.glide import fly_steady_glide
    from uuvsim.plant.ocean_grid import ocean_from_file

    result = fly_steady_glide(
        args.pitch,
        args.ballast_cc,
        current=args.current,
        model=args.model,
        timestep=args.timestep,
        depth=args.depth,
        ocean=None if args.ocean is None else ocean_from_file(args.ocean, args.at),
    )
    figures = result.to_dict()
    if args.json:
        print(json.dumps(figures, indent=2))
        return 0
    units = {
        "pitch_deg": "deg",
        "glide_angle_deg": "deg",
        "aoa_deg": "deg",
        "speed_through_water": "m/s",
        "horizontal_speed": "m/s",
        "vertical_speed": "m/s",
        "settle_s": "s",
        "ballast_cc": "cc",
        "ground_velocity": "m/s",
        "depth_m": "m",
        "density_kg_m3": "kg/m3",
        "hull_volume_l": "l",
    }
    for key, value in figures.items():
        if isinstance(value, tuple | list):
            value = "(" + ", ".join(f"{v:.4f}" for v in value) + ")"
        else:
            value = f"{value:.4f}"
        print(f"{key:20s} {value:>28s} {units[key]}")
    return 0
