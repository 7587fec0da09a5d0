"""What every command line of the kit does with bad input: a clear message and exit status 2."""

from __future__ import annotations

import sys
from collections.abc import Callable


def exit_code(run: Callable[[], object], errors: tuple[type[BaseException], ...] = (ValueError,)) -> int:
    """0 after ``run()``; 2, with ``error: <message>`` on stderr, when it raises one of ``errors``
    (the kit raises ValueError for bad input, with a message that says what to give instead)."""
    try:
        run()
    except errors as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0
