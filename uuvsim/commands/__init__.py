"""Sub-commands of the ``uuvsim`` CLI.

Each module here exposes ``HELP`` (one line), ``add_arguments(parser)`` and ``run(args) -> int``.
Modules keep their heavy imports inside ``run`` so that ``uuvsim --help`` stays fast.
"""

#: Sub-command name -> module under ``uuvsim.commands``.
COMMANDS = {
    "run": "run",
    "glide": "glide",
    "sweep": "sweep",
    "bench": "bench",
    "tune": "tune",
    "render": "render",
    "scenario": "scenario",
}


def add_overrides(
    parser, help: str = "override a scenario value by dotted path, e.g. faults.f1.enabled=false"
) -> None:
    """The ``--set KEY=VALUE`` option every command that loads a scenario takes."""
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help=help
    )
