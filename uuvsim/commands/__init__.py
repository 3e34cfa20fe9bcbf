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
