"""``uuvsim ballast``: the trim that keeps a glider neutral in a given water over a depth band.

A glider's buoyancy depends on the water it is in (its density) and on the pressure and
temperature there (the hull compresses and expands), so pilots ballast for the water of a
deployment before it. This computes, for the vehicle model (its mass and hull volume as the
MJCF and the plant have them) in the ``--ocean`` cast, the pump volume that makes it neutral
at the top, middle and bottom of ``--depth-band``, and the trim mass to add for neutrality at
the middle with the pump at zero.
"""

from __future__ import annotations

from uuvsim.commands import add_ocean_options, float_pair

HELP = "the trim (mass or pump offset) that keeps a glider neutral in a water over a depth band"


def add_arguments(parser):
    """Add this command's arguments to ``parser``."""
    add_ocean_options(parser, required=True)
    parser.add_argument(
        "--depth-band",
        type=float_pair("UPPER,LOWER", "m"),
        required=True,
        metavar="A,B",
        help="upper,lower depth [m]",
    )
    parser.add_argument("--model", default="slocum", help="vehicle model (default: slocum)")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")


def run(args) -> int:
    """Run the command."""
    import json

    from uuvsim.errors import UserError
    from uuvsim.plant.mujoco import MODELS, MujocoPlant
    from uuvsim.plant.ocean import HullElasticity, ballast
    from uuvsim.plant.ocean_grid import ocean_from_file

    if args.model not in MODELS:
        raise UserError(f"--model {args.model!r}: expected one of {', '.join(sorted(MODELS))}")
    ocean = ocean_from_file(args.ocean, args.at)
    plant = MujocoPlant([("glider", args.model, 0.0, 0.0, 0.0, 10.0)])
    mass, volume0 = plant.mass(0), plant.hull_volume(0)
    figures = {"model": args.model, "mass_kg": mass, "hull_volume_l": 1e3 * volume0}
    figures.update(ballast(ocean, args.depth_band, mass, volume0, HullElasticity()))
    if args.json:
        print(json.dumps(figures, indent=2))
        return 0
    print(
        f"{args.model}: {mass:.3f} kg, hull {1e3 * volume0:.3f} l at the surface; in "
        f"{args.ocean} over {args.depth_band[0]:g}-{args.depth_band[1]:g} m:"
    )
    for row in figures["depths"]:
        print(
            f"  {row['depth_m']:7.1f} m  density {row['density_kg_m3']:.3f} kg/m3  hull "
            f"{row['hull_volume_l']:.3f} l  neutral at pump {row['neutral_pump_cc']:+.1f} cc  "
            f"or trim {row['trim_kg']:+.3f} kg"
        )
    print(f"  trim {figures['trim_kg']:+.3f} kg: neutral at the band's middle, pump at zero")
    return 0
