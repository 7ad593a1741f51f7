"""Progress reporting on stderr: shown on a TTY (or when forced), silent otherwise.

One line, redrawn in place with ``\\r``, with a rate (e.g. rays/s) and an ETA. The bar is a
plain object so the API can be used without the CLI (``Progress.disabled()``).
"""

from __future__ import annotations

import sys
import threading
import time


class Progress:
    """A counter from 0 to ``total`` that redraws at most every ``interval`` seconds.

    ``unit`` names the rate's unit (``"rays"`` → "12.3 M rays/s"); ``scale`` converts the
    counted items to that unit (e.g. vertices × samples = rays).
    """

    def __init__(self, total: int, desc: str = "", unit: str = "", scale: float = 1.0,
                 enabled: bool | None = None, stream=None, interval: float = 0.2):
        self.stream = stream if stream is not None else sys.stderr
        if enabled is None:
            enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.enabled = enabled
        self.total = max(int(total), 1)
        self.desc = desc
        self.unit = unit
        self.scale = scale
        self.interval = interval
        self.done = 0
        self.start = time.perf_counter()
        self._last = 0.0
        self._drawn = -1  # `done` at the last redraw
        # update() is called from worker threads (render's pool): count and redraw under a lock.
        self._lock = threading.Lock()

    @classmethod
    def disabled(cls) -> "Progress":
        return cls(1, enabled=False)

    def update(self, n: int = 1) -> None:
        with self._lock:
            self.done += n
            if not self.enabled:
                return
            now = time.perf_counter()
            if now - self._last >= self.interval or self.done >= self.total:
                self._last = now
                self._draw(now)

    def _draw(self, now: float) -> None:
        self._drawn = self.done
        elapsed = max(now - self.start, 1e-9)
        frac = min(self.done / self.total, 1.0)
        width = 24
        bar = "#" * int(frac * width) + "-" * (width - int(frac * width))
        rate = self.done * self.scale / elapsed
        rate_txt = f" {_si(rate)} {self.unit}/s" if self.unit else ""
        eta = (elapsed / frac - elapsed) if frac > 0 else 0.0
        self.stream.write(f"\r{self.desc} [{bar}] {frac * 100:5.1f}%{rate_txt} eta {eta:5.1f}s ")
        self.stream.flush()

    def close(self) -> None:
        with self._lock:
            self._close()

    def _close(self) -> None:
        if self.enabled:
            if self._drawn != self.done:  # the final state is not on screen yet
                self._draw(time.perf_counter())
            self.stream.write("\n")
            self.stream.flush()

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class Ticker(Progress):
    """The line of work whose amount is not known beforehand (a library that reports nothing
    until it is done): what runs and for how long, redrawn on ``update(0)`` — ``atlas
    1024x1024: xatlas on 100,000 triangles  12.4 s``. :meth:`stage` names the next step.
    """

    def __init__(self, desc: str = "", enabled: bool | None = None, stream=None,
                 interval: float = 0.2):
        super().__init__(1, desc, enabled=enabled, stream=stream, interval=interval)
        self.prefix = desc
        self._width = 0

    def stage(self, step: str) -> None:
        """Say that ``step`` runs now (drawn at once)."""
        with self._lock:
            self.desc = f"{self.prefix}: {step}" if self.prefix else step
            if self.enabled:
                self._draw(time.perf_counter())

    def _draw(self, now: float) -> None:
        self._drawn = self.done
        self._last = now
        text = f"\r{self.desc}  {now - self.start:5.1f} s"
        # pad over a longer line drawn before (a stage's name shorter than the last one)
        self.stream.write(text.ljust(self._width))
        self._width = len(text)
        self.stream.flush()

    def _close(self) -> None:
        if self.enabled:
            self._draw(time.perf_counter())
            self.stream.write("\n")
            self.stream.flush()


def _si(x: float) -> str:
    for div, suffix in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if x >= div:
            return f"{x / div:.1f} {suffix}"
    return f"{x:.0f}"
