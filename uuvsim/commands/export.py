"""``uuvsim export``: a run's log in another community format (the IOOS Glider DAC's)."""

from __future__ import annotations

HELP = "export a run's gliders as IOOS Glider DAC profile files (one per dive and climb)"


def add_arguments(parser) -> None:
    """Add this command's arguments to ``parser``."""
    parser.add_argument("run_dir", metavar="RUN_DIR", help="a folder written by 'uuvsim run'")
    parser.add_argument(
        "--format", choices=("ioos-dac",), default="ioos-dac", help="the format (ioos-dac)"
    )
    parser.add_argument("--out", required=True, help="folder for the files")
    parser.add_argument(
        "--plot", action="store_true", help="also draw the profiles, read back, into profiles.png"
    )
    parser.add_argument("--quiet", action="store_true", help="no summary")


def run(args) -> int:
    """Run the command."""
    from uuvsim.commands import writable_folder
    from uuvsim.output.glider_dac import export_run, plot_profiles

    out = writable_folder(args.out)
    files = export_run(args.run_dir, out)
    if args.plot:
        plot_profiles(files, out / "profiles.png")
    if not args.quiet:
        gliders = sorted({f.name.split("-")[0] for f in files})
        print(f"wrote {len(files)} IOOS Glider DAC profiles of {len(gliders)} gliders to {out}")
    return 0
