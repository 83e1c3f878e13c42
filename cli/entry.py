"""The ``baxter-lfd`` console script and ``python -m cli``: the command line, with a Ctrl-C
during its own import (click's decorators run then) reported like any other interrupt.

This module imports nothing but the standard library before :mod:`cli.main`, whose
:func:`cli.main.main` handles interrupts from then on.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence


def main(argv: Sequence[str] | None = None) -> None:
    """Import the command line and run it (``argv`` None: the process's arguments)."""
    try:
        from .main import main as run
    except KeyboardInterrupt:                   # Ctrl-C while the command line is imported
        sys.stderr.write("error: interrupted\n")
        sys.exit(130)
    run(argv)
