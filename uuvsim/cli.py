"""The ``uuvsim`` command line: ``uuvsim run``, ``uuvsim glide``, ...

User errors end in one line on stderr naming the file, the field and what was expected, and
exit code 2; see :mod:`uuvsim.errors`.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from uuvsim.commands import COMMANDS
from uuvsim.errors import UserError


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line (and exit code 2), like all others."""

    def error(self, message):
        """Print ``message`` as one line and exit with code 2."""
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser with every registered sub-command."""
    parser = _Parser(
        prog="uuvsim", description="Simulate coordinated fleets of underwater gliders."
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress to stderr")
    sub = parser.add_subparsers(
        dest="command", required=True, metavar="COMMAND", parser_class=_Parser
    )
    for name, module_name in COMMANDS.items():
        module = importlib.import_module(f"uuvsim.commands.{module_name}")
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(handler=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``uuvsim`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    # the first run's solver compile takes seconds: say so, rather than seem to hang
    logging.getLogger("controllers.compiled_sqp").setLevel(logging.INFO)
    try:
        return int(args.handler(args) or 0)
    except UserError as err:
        print(f"uuvsim {args.command}: error: {err}", file=sys.stderr)
        return err.exit_code


if __name__ == "__main__":
    sys.exit(main())
