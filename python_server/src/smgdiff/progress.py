"""A small progress bar for long work, on stderr, redrawn in a terminal, a line per 10% in logs."""
import sys
import time


class Progress:
    def __init__(self, total: int, label: str, stream=sys.stderr):
        self.total, self.label, self.stream = max(int(total), 1), label, stream
        self.done, self.start, self.last_draw = 0, time.monotonic(), 0.0
        self.note = ""
        # In a terminal redraw in place; in logs (CI) print a line every 10%.
        self.interactive = stream.isatty()
        self.next_log = 0.1

    def update(self, count: int = 1, note: str = ""):
        self.done = min(self.done + count, self.total)
        self.note = note or self.note
        now = time.monotonic()
        fraction = self.done / self.total
        if self.interactive and (now - self.last_draw > 0.1 or self.done == self.total):
            self.last_draw = now
            self.stream.write("\r" + self._line(now) + "\033[K")
            self.stream.flush()
        elif not self.interactive and fraction >= self.next_log:
            self.next_log = (int(fraction * 10) + 1) / 10
            self.stream.write(self._line(now) + "\n")
            self.stream.flush()

    def _line(self, now: float) -> str:
        elapsed = now - self.start
        fraction = self.done / self.total
        eta = elapsed / fraction - elapsed if fraction > 0 else 0.0
        bar = "#" * int(24 * fraction)
        note = f"  {self.note}" if self.note else ""
        return (f"{self.label} [{bar:<24}] {self.done}/{self.total} "
                f"{elapsed:5.1f}s elapsed, ETA {eta:5.1f}s{note}")

    def close(self):
        if self.interactive:
            self.stream.write("\n")
            self.stream.flush()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
