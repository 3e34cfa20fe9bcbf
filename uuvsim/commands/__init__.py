"""Sub-commands of the ``uuvsim`` CLI.

Each module here exposes ``HELP`` (one line), ``add_arguments(parser)`` and ``run(args) -> int``.
Modules keep their heavy imports inside ``run`` so that ``uuvsim --help`` stays fast.
"""

#: Sub-command name -> module under ``uuvsim.commands``.
COMMANDS = {
    "run": "run",
    "glide": "glide",
    "ballast": "ballast",
    "yo": "yo",
    "sweep": "sweep",
    "bench": "bench",
    "tune": "tune",
    "render": "render",
    "scenario": "scenario",
    "export": "export",
}


def float_pair(names: str, unit: str):
    """An argparse type for ``A,B``: two numbers, named ``names`` (e.g. ``"U,V"``) in ``unit``."""
    import argparse

    def parse(text: str) -> tuple[float, float]:
        try:
            a, b = (float(p) for p in text.split(","))
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {names} in {unit}, got '{text}'") from None
        return a, b

    return parse


def add_ocean_options(parser, required: bool = False) -> None:
    """``--ocean FILE`` and ``--at LAT,LON``, for the commands that fly one glider in a water."""
    tank = "" if required else "; default the constant-density tank, incompressible hull"
    parser.add_argument(
        "--ocean", required=required, default=None, metavar="FILE",
        help="the water: a CTD cast as CSV (depth_m, temperature_c, salinity_psu) or an ocean "
        f"NetCDF (one column of it){tank}",
    )  # fmt: skip
    parser.add_argument(
        "--at", type=float_pair("LAT,LON", "degrees"), default=None, metavar="LAT,LON",
        help="where to take an ocean NetCDF's column (default: the centre of its grid)",
    )  # fmt: skip


def add_overrides(
    parser, help: str = "override a scenario value by dotted path, e.g. faults.f1.enabled=false"
) -> None:
    """The ``--set KEY=VALUE`` option every command that loads a scenario takes."""
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help=help
    )


def writable_folder(path, option: str = "--out"):
    """Create the output folder ``path`` and prove it writable, before any work is done.

    Raises
    ------
    uuvsim.errors.UserError
        One line naming ``option``, the path and why it cannot be written.
    """
    import os
    from pathlib import Path

    from uuvsim.errors import UserError

    folder = Path(path)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as err:
        raise UserError(
            f"{option} {folder}: expected a folder that can be written: {err.strerror}"
        ) from None
    return folder


def writable_file(path, option: str = "--out"):
    """Check that the output file ``path`` can be written (its folder created), before any work."""
    from pathlib import Path

    from uuvsim.errors import UserError

    file = Path(path)
    if file.is_dir():
        raise UserError(f"{option} {file}: expected a file name, got a folder")
    writable_folder(file.parent if str(file.parent) else ".", option)
    return file
