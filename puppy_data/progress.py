"""Progress of long work: a tqdm bar on a terminal, a line now and then in a log.

tqdm draws its bar by rewriting one line, which a log file (``puppy
reproduce --scale paper > log``, a batch job, CI) turns into one endless line
or nothing at all (tqdm turns itself off when stderr is not a terminal).
There the work reports a whole line every :data:`LOG_EVERY_S` seconds
instead, and one at the end; work shorter than that writes nothing.
"""

from __future__ import annotations

import sys
import time
from typing import IO, Any

#: Seconds between the progress lines written when stderr is not a terminal.
LOG_EVERY_S = 30.0


def progress_bar(total: int, *, desc: str, unit: str, enabled: bool = True, **tqdm_options: Any):
    """A progress counter over ``total`` units of work: ``update(n)``, ``close()``, a context manager.

    A tqdm bar when stderr is a terminal, a :class:`LogProgress` otherwise,
    nothing visible when ``enabled`` is False. ``tqdm_options`` go to tqdm.
    """
    from tqdm import tqdm

    if not enabled or sys.stderr is None:  # off, or no stderr at all (closed, a windowed process)
        return tqdm(total=total, disable=True)
    if sys.stderr.isatty():
        return tqdm(total=total, desc=desc, unit=unit, **tqdm_options)
    return LogProgress(total, desc=desc, unit=unit)


def _duration(seconds: float) -> str:
    minutes, s = divmod(int(round(seconds)), 60)
    return f"{minutes} min {s:02d} s" if minutes else f"{s} s"


class LogProgress:
    """Progress as whole lines: ``desc: n/total units (p%), elapsed, about t left [postfix]``.

    Parameters
    ----------
    total : int
        Units of work in all.
    desc, unit : str
        What the work is (``collect``) and what it counts (``epoch``).
    every_s : float
        Seconds between lines; a line is written at the first update after
        that, and a last one at :meth:`close` if any was written before.
    file : text stream, optional
        Where the lines go; default ``sys.stderr``.
    """

    def __init__(self, total: int, *, desc: str, unit: str, every_s: float = LOG_EVERY_S,
                 file: IO[str] | None = None):
        self.total, self.desc, self.unit, self.every_s = total, desc, unit, every_s
        self.file = file
        self.n = 0
        self.postfix = ""
        self._start = self._last = time.monotonic()
        self._written = False

    def update(self, n: int = 1) -> None:
        self.n += n
        now = time.monotonic()
        if now - self._last >= self.every_s:
            self._write(now)

    def set_postfix_str(self, s: str) -> None:
        """What is being done now, shown at the end of the next line (as tqdm's)."""
        self.postfix = s

    def _write(self, now: float) -> None:
        elapsed = now - self._start
        share = self.n / self.total if self.total else 1.0
        line = f"{self.desc}: {self.n:,}/{self.total:,} {self.unit}s ({100 * share:.0f}%), {_duration(elapsed)}"
        if 0 < self.n < self.total:
            line += f", about {_duration(elapsed * (self.total - self.n) / self.n)} left"
        if self.postfix:
            line += f" [{self.postfix}]"
        print(line, file=self.file or sys.stderr, flush=True)
        self._last, self._written = now, True

    def close(self) -> None:
        if self._written:
            self._write(time.monotonic())
            self._written = False  # closing twice writes once

    def __enter__(self) -> LogProgress:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
