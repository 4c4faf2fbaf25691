"""Text that reaches a terminal: user strings with their control characters escaped.

A scenario's ``description`` (or any string read from a file) could hold escape
sequences that recolour or rewrite the user's terminal; printed through
:func:`printable` they appear as ``\\x1b`` and the like instead.
"""

import re

# C0 controls except none, DEL, and the C1 block: every character a terminal may act on
_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f]")


def printable(text: str) -> str:
    """``text`` with every control character written as a Python escape (``\\n``, ``\\x1b``)."""
    return _CONTROL.sub(lambda m: repr(m.group())[1:-1], str(text))
