"""The one exception type for user errors (bad files, configs, options).

The CLI turns a :class:`BerthError` into one line on stderr and exit code 2; anything else is a
bug or a failed computation (exit code 1).
"""


class BerthError(Exception):
    """A user error: the message names the file, row, column, key or option at fault."""


class ComputationError(Exception):
    """A computation that could not proceed (e.g. a solver that failed); exit code 1."""
