"""A plain-text progress bar on stderr (no dependency)."""

from __future__ import annotations

import sys
import time
from typing import TextIO


def _clock(seconds: float) -> str:
    minutes, secs = divmod(int(seconds), 60)
    return f"{minutes}:{secs:02d}"


class ProgressBar:
    """Redraws one line in place on a terminal; prints a line per tenth of the work otherwise."""

    def __init__(self, total: int, *, width: int = 30, stream: TextIO | None = None):
        self.total, self.width = total, width
        self.stream = stream or sys.stderr
        self.start = time.monotonic()
        self._tty = self.stream.isatty()
        self._last_printed = -1

    def line(self, done: int, failed: int = 0, running: int = 0) -> str:
        """The bar's text for `done` of `total`."""
        frac = done / self.total if self.total else 1.0
        filled = int(round(frac * self.width))
        elapsed = time.monotonic() - self.start
        eta = elapsed / done * (self.total - done) if done else 0.0
        return (f"[{'#' * filled}{'-' * (self.width - filled)}] {done}/{self.total} "
                f"{frac:4.0%}  running {running}  failed {failed}  "
                f"elapsed {_clock(elapsed)}  eta {_clock(eta) if done else '?'}")

    def update(self, done: int, failed: int = 0, running: int = 0) -> None:
        """Show the current state."""
        text = self.line(done, failed, running)
        if self._tty:
            self.stream.write("\r" + text)
        else:
            step = max(1, self.total // 10)
            if done // step == self._last_printed // step and done != self.total:
                return
            self.stream.write(text + "\n")
        self._last_printed = done
        self.stream.flush()

    def close(self) -> None:
        """End the line."""
        if self._tty:
            self.stream.write("\n")
            self.stream.flush()
