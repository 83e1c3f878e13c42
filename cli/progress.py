"""What a command tells the person running it while it works: stage lines and progress bars.

Everything goes to stderr, so stdout holds only results (the summary table or ``--json``).
Progress bars are drawn only when stderr is a terminal and ``--quiet`` is not given; stage
lines are printed unless ``--quiet``.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import click


class Reporter:
    """Stage lines and progress bars on stderr.

    Parameters
    ----------
    quiet : bool
        Print nothing.
    bars : bool, optional
        Draw progress bars; default: when stderr is a terminal.
    """

    def __init__(self, quiet: bool = False, bars: bool | None = None) -> None:
        self.quiet = quiet
        self.bars = (not quiet) and (sys.stderr.isatty() if bars is None else bars)
        self._start = time.perf_counter()

    def stage(self, text: str) -> None:
        """One line saying what starts now (with the time since the command started)."""
        if not self.quiet:
            click.echo(f"[{time.perf_counter() - self._start:6.1f} s] {text}", err=True)

    def note(self, text: str) -> None:
        """A line of information (not a result)."""
        if not self.quiet:
            click.echo(text, err=True)

    @contextmanager
    def progress(self, label: str) -> Iterator[Callable[[int, int], None]]:
        """A callback ``update(done, total)`` driving a bar while the block runs.

        The bar is created at the first call, with that call's ``total`` (e.g. control
        steps), so the caller need not know the total in advance.
        """
        if not self.bars:
            yield lambda done, total: None
            return
        state: dict = {"bar": None, "done": 0}

        def update(done: int, total: int) -> None:
            if state["bar"] is None:
                state["bar"] = click.progressbar(length=max(int(total), 1), label=label, file=sys.stderr,
                                                 show_eta=True, show_percent=True)
                state["bar"].__enter__()
            step = int(done) - state["done"]
            if step > 0:
                state["bar"].update(step)
                state["done"] = int(done)

        try:
            yield update
        finally:
            if state["bar"] is not None:
                state["bar"].__exit__(None, None, None)


class Silent(Reporter):
    """A reporter that prints nothing (library use)."""

    def __init__(self) -> None:
        super().__init__(quiet=True, bars=False)
