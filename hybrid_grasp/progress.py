"""Progress bars for long runs (tqdm), shown on a terminal only.

A :class:`Progress` is a context manager around :class:`tqdm.tqdm`; it is silent when its stream
is not a terminal (a log file, CI) unless asked for, and it never draws for runs expected to be
shorter than a few seconds, so tests and quick runs print nothing.
"""

from __future__ import annotations

import sys
import time

from tqdm import tqdm

#: Expected wall time [s] above which a bar is shown (when ``show`` is None).
MIN_SECONDS = 3.0


class Progress:
    """A progress bar over ``total`` units of work that appears only when it is worth it.

    Args:
        total: units of work (simulation steps, grasps, ...).
        description: the bar's label.
        unit: what one unit is (``"step"``, ``"grasp"``).
        show: ``None``: only on a terminal and when the run looks longer than ``MIN_SECONDS``
            (decided after the first updates from the measured rate); ``True``: on a terminal,
            always; ``False``: never.
        stream: where to draw (default ``sys.stderr``).
    """

    def __init__(self, total: int, description: str, *, unit: str = "step",
                 show: bool | None = None, stream=None):
        self.total = max(int(total), 1)
        self.description = description
        self.unit = unit
        self.stream = sys.stderr if stream is None else stream
        tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._enabled = tty and show is not False
        self._always = bool(show)
        self._bar: tqdm | None = None
        self._started = time.perf_counter()
        self._done = 0

    def update(self, done: int, postfix: str = "") -> None:
        """Report that ``done`` units of work (cumulative) are finished."""
        self._done = done
        if not self._enabled:
            return
        if self._bar is None:
            elapsed = time.perf_counter() - self._started
            expected = elapsed * self.total / max(done, 1)
            if not (self._always or expected > MIN_SECONDS):
                return
            self._bar = tqdm(total=self.total, desc=self.description, unit=self.unit,
                             file=self.stream, leave=True, dynamic_ncols=True)
        self._bar.n = min(done, self.total)
        if postfix:
            self._bar.set_postfix_str(postfix, refresh=False)
        self._bar.refresh()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.n = min(self._done, self.total)
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
