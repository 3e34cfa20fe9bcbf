"""The project's own exception types.

Every error a user can cause (a malformed scenario, an unknown vehicle, a missing file, a NaN in
the state) is raised as a :class:`UserError`; the CLI turns it into one line on stderr and exit
code 2. A campaign whose every case ran but some ended in an error exits with 3; a run that
completed but collided, or never formed or re-formed, with 4.
"""

from __future__ import annotations

EXIT_USER_ERROR = 2  #: bad input: one line on stderr, nothing run
EXIT_CASES_FAILED = 3  #: a campaign that completed with errors: some cases have no result
EXIT_FORMATION_FAILED = 4  #: a run that completed, but collided or never (re-)formed


class UserError(Exception):
    """An error caused by the user's input, reported as one line with exit code 2."""

    exit_code = EXIT_USER_ERROR


class ScenarioError(UserError):
    """A scenario file, or a ``--set`` override, that does not validate.

    Parameters
    ----------
    source : str
        The file (or ``--set``) the bad value came from.
    field : str
        Dotted path of the offending field, for example ``mpc.horizon``.
    expected : str
        What was expected, and what was found.
    """

    def __init__(self, source: str, field: str, expected: str):
        self.source = source
        self.field = field
        self.expected = expected
        where = f"{source}: {field}" if field else source
        super().__init__(f"{where}: {expected}")


class SimulationError(UserError):
    """A run that cannot go on: a NaN or infinity in the plant or a controller."""
