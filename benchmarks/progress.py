"""A minimal progress bar on stderr (no dependency)."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """``[#####-----] 5/10  label  12.3 s`` on one line, redrawn in place.

    On a stream that is not a terminal each update is a line of its own, so
    logs stay readable.

    Args:
        total: Number of items.
        title: Text before the bar.
        stream: Where to write (stderr by default).
        enabled: False makes every call a no-op.
        width: Bar width in characters.
    """

    def __init__(self, total: int, title: str = "", stream: TextIO | None = None,
                 enabled: bool = True, width: int = 24):
        self.total = max(1, int(total))
        self.title = title
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.width = width
        self.done = 0
        self.start = time.perf_counter()
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def update(self, done: int | None = None, label: str = "") -> None:
        """Set the number of finished items (default: one more) and redraw."""
        if not self.enabled:
            return
        self.done = self.done + 1 if done is None else int(done)
        filled = int(self.width * min(self.done, self.total) / self.total)
        bar = "#" * filled + "-" * (self.width - filled)
        text = (f"{self.title} [{bar}] {self.done}/{self.total}  {label:<24s} "
                f"{time.perf_counter() - self.start:6.1f} s")
        if self._tty:
            self.stream.write("\r" + text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        """End the line."""
        if self.enabled and self._tty:
            self.stream.write("\n")
            self.stream.flush()
