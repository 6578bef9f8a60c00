"""The package's one error type for a user's mistake.

Every error the package raises because of its input (a bad file, value, name,
option or output location, a solver that did not converge on it) derives from
``SrsDrakeError``. It derives from ``ValueError``, so ``except ValueError`` keeps
working. The command line prints it as one line,
``srs-drake <command>: error: <what, where, which value>``, with exit status 2;
anything else is an internal error, printed as one line with the way to see its
traceback (``srs-drake --debug ...``).
"""

from __future__ import annotations


class SrsDrakeError(ValueError):
    """A user's mistake or an input the package cannot work with (module doc)."""


def shown(value) -> str:
    """A number as the user wrote it in a message (``-0.05``, ``nan``), not numpy's repr
    (``np.float64(-0.05)``); anything that is not a number as its repr."""
    try:
        return repr(float(value))
    except (TypeError, ValueError):
        return repr(value)
