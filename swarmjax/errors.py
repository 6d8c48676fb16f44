"""User-facing errors.

Anything a user can cause with bad input (a missing file, an impossible configuration, NaN talents)
raises :class:`SwarmjaxError`. The command line turns it into one ``error: ...`` line and exit code 2;
library callers can catch it like any ``ValueError``.
"""


class SwarmjaxError(ValueError):
    """Bad input: the message says what is wrong and how to fix it."""
