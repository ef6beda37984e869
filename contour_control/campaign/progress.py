"""A small progress bar on stderr that shows itself only once a campaign runs for a while."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class ProgressBar:
    """``[#####.....]  50%  500/1000 runs  12.0 s  eta 12 s`` on one rewritten stderr line.

    Nothing is printed before ``delay_s`` has passed, so short campaigns stay quiet; the line
    is redrawn at most every ``interval_s``. Use as a context manager, call :meth:`advance`.
    """

    def __init__(
        self,
        total: float,
        label: str = "runs",
        stream: TextIO | None = None,
        delay_s: float = 2.0,
        interval_s: float = 0.2,
        width: int = 30,
        enabled: bool = True,
    ) -> None:
        self.total = float(total)
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.delay_s = delay_s
        self.interval_s = interval_s
        self.width = width
        self.enabled = enabled
        self.done = 0.0
        self._start = time.monotonic()
        self._last = -float("inf")
        self._shown = False
        self._drawn = -1.0

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def advance(self, amount: float) -> None:
        """Count ``amount`` more units done and redraw if due."""
        self.done = min(self.total, self.done + amount)
        now = time.monotonic()
        if not self.enabled or now - self._start < self.delay_s:
            return
        if now - self._last >= self.interval_s or self.done >= self.total:
            self._last = now
            self._draw(now)

    def _draw(self, now: float) -> None:
        frac = self.done / self.total if self.total > 0 else 1.0
        filled = round(frac * self.width)
        elapsed = now - self._start
        eta = elapsed * (1.0 - frac) / frac if frac > 0 else float("nan")
        line = (
            f"\r[{'#' * filled}{'.' * (self.width - filled)}] {100 * frac:3.0f}%  "
            f"{self.done:.0f}/{self.total:.0f} {self.label}  {elapsed:.1f} s  eta {eta:.0f} s"
        )
        self.stream.write(line)
        self.stream.flush()
        self._shown = True
        self._drawn = self.done

    def close(self) -> None:
        """Draw the final state and end the line (only if the bar was ever shown)."""
        if self._shown:
            if self._drawn != self.done:
                self._draw(time.monotonic())
            self.stream.write("\n")
            self.stream.flush()
            self._shown = False
