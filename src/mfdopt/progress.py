"""Progress on stderr, readable on a terminal and in a log file.

One helper for every command, so that a log never fills with carriage
returns and every line says which run or stage it belongs to:

* on a terminal (stderr is a TTY) a :mod:`tqdm` bar labelled with the run;
* otherwise (a file, a pipe, a batch job) plain lines
  ``mfdopt simulate: passive-on: 30% (2100/7000 steps)``, one every
  ``every`` of the total (10% by default) once the run has lasted
  ``quiet_below_s`` (1 s by default: a quick run gets no percent lines), and
  one at the end with the wall time.

:func:`stage` prints one labelled line (a stage starting, a fit iteration).
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["Progress", "check_interrupt", "request_interrupt", "stage"]

#: set by the CLI's SIGINT handler; a KeyboardInterrupt raised inside a CasADi callback can be
#: swallowed by the solver, so the next progress line raises it again
_INTERRUPTED = [False]


def _isatty(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # closed or replaced streams
        return False


def request_interrupt(on: bool = True) -> None:
    """Record (or with ``on=False`` clear) a Ctrl-C for :func:`check_interrupt`."""
    _INTERRUPTED[0] = bool(on)


def check_interrupt() -> None:
    """Raise KeyboardInterrupt when a Ctrl-C was recorded (see :func:`request_interrupt`)."""
    if _INTERRUPTED[0]:
        raise KeyboardInterrupt


def stage(command: str, message: str, stream: TextIO | None = None) -> None:
    """Print ``mfdopt COMMAND: MESSAGE`` as one line on stderr (or ``stream``).

    Raises KeyboardInterrupt first when a Ctrl-C was recorded.
    """
    check_interrupt()
    stream = sys.stderr if stream is None else stream
    print(f"mfdopt {command}: {message}", file=stream, flush=True)


class Progress:
    """Progress of one run (``label``) of ``total`` units.

    Parameters
    ----------
    command : str
        The command, first word of each line (``"simulate"``).
    label : str
        Which run or stage (``"passive-on"``, ``"test 3/12"``).
    total : int
        Units of work (steps, tests).
    unit : str
        Name of the unit, for the lines.
    every : float
        Fraction of the total between two plain lines (0.1: every 10%).
    enabled : bool
        False: print nothing.
    stream : file, optional
        Default ``sys.stderr``.
    tty : bool, optional
        Force the terminal (True) or the plain-line (False) form; default:
        whether ``stream`` is a terminal.
    quiet_below_s : float [s]
        Plain form: no percent line before the run has lasted this long.
    """

    def __init__(self, command: str, label: str, total: int, *, unit: str = "steps",
                 every: float = 0.1, enabled: bool = True, stream: TextIO | None = None,
                 tty: bool | None = None, quiet_below_s: float = 1.0) -> None:
        self.command, self.label, self.unit = command, label, unit
        self.total = max(int(total), 1)
        self.every = float(every) if every > 0 else 0.1
        self.enabled = enabled
        self.stream = sys.stderr if stream is None else stream
        self.tty = _isatty(self.stream) if tty is None else tty
        self.done = 0
        self.quiet_below_s = float(quiet_below_s)
        self._next = self.every
        self._t0 = time.perf_counter()
        self._bar = None
        self._closed = False
        if enabled and self.tty:
            from tqdm import tqdm

            self._bar = tqdm(total=self.total, desc=f"mfdopt {command}: {label}", unit=unit,
                             file=self.stream, leave=True, dynamic_ncols=True)

    def update(self, done: int, total: int | None = None) -> None:
        """Set the work done so far to ``done`` units (of ``total``, if it changed)."""
        if not self.enabled or self._closed:
            return
        if total is not None and int(total) != self.total and int(total) > 0:
            self.total = int(total)
            if self._bar is not None:
                self._bar.total = self.total
        done = min(max(int(done), 0), self.total)
        if self._bar is not None:
            self._bar.update(done - self.done)
            self.done = done
            return
        self.done = done
        frac = done / self.total
        if frac + 1e-12 < self._next or done >= self.total:
            return
        if time.perf_counter() - self._t0 >= self.quiet_below_s:
            pct = int(100 * frac // (100 * self.every) * (100 * self.every))
            stage(self.command, f"{self.label}: {pct}% ({done}/{self.total} {self.unit})",
                  self.stream)
        while self._next <= frac + 1e-12:
            self._next += self.every

    def __call__(self, done: int, total: int | None = None) -> None:
        """Same as :meth:`update` (so a Progress is a ``(done, total)`` callback)."""
        self.update(done, total)

    def close(self, message: str | None = None) -> None:
        """End the run: a last line with the wall time (and ``message``)."""
        if not self.enabled or self._closed:
            return
        self._closed = True
        wall = time.perf_counter() - self._t0
        if self._bar is not None:
            self._bar.update(self.total - self.done)
            self._bar.close()
        tail = f"; {message}" if message else ""
        stage(self.command, f"{self.label}: done, {self.total} {self.unit} in {wall:.3g} s{tail}",
              self.stream)

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        elif self._bar is not None:
            self._closed = True
            self._bar.close()
