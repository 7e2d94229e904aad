"""Where a served generation's time goes: named stages, timed only while a benchmark records.

The server's code marks its stages with `with stage("guidance"):`; outside `recording()` that is
one global lookup and a shared do-nothing context, so serving pays nothing measurable for it.
`smgdiff bench model` records the stages of `Engine.generate` (network passes, guidance, cleanup,
wished path, decoding) and of the frames played after it (the ball). Stages may nest: a nested
stage's time is taken out of its parent's, so the stages of one run add up to the time recorded.
Each stage keeps its wall time and this process's CPU time: on a busy machine the wall time
also holds the time other work had the core, the CPU time much less of it. One recording per
process at a time (the benchmarks run it on one thread).
"""
import time
from collections import defaultdict
from contextlib import contextmanager, nullcontext

_NOTHING = nullcontext()
_active: "StageTimes | None" = None


class StageTimes:
    """Wall and CPU seconds per stage name, summed over every time the stage ran, nested stages
    taken out."""

    def __init__(self):
        self.seconds: dict[str, float] = defaultdict(float)
        self.cpu_seconds: dict[str, float] = defaultdict(float)
        self._open: list["_Stage"] = []      # the stages running now, innermost last

    def open(self, name: str) -> "_Stage":
        return _Stage(self, name)

    def milliseconds(self, runs: int = 1, cpu: bool = False) -> dict[str, float]:
        """Mean milliseconds per run of each stage, wall time (or with `cpu`, CPU time)."""
        seconds = self.cpu_seconds if cpu else self.seconds
        return {name: 1000.0 * value / runs for name, value in seconds.items()}


class _Stage:
    __slots__ = ("times", "name", "began", "cpu_began", "nested", "cpu_nested")

    def __init__(self, times: StageTimes, name: str):
        self.times, self.name = times, name

    def __enter__(self):
        self.nested = self.cpu_nested = 0.0
        self.times._open.append(self)
        self.began, self.cpu_began = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc):
        elapsed, cpu = time.perf_counter() - self.began, time.process_time() - self.cpu_began
        times = self.times
        times._open.pop()
        times.seconds[self.name] += elapsed - self.nested
        times.cpu_seconds[self.name] += cpu - self.cpu_nested
        if times._open:
            times._open[-1].nested += elapsed
            times._open[-1].cpu_nested += cpu
        return False


def stage(name: str):
    """A context that adds its time to stage `name` while `recording()`; else does nothing."""
    return _NOTHING if _active is None else _active.open(name)


@contextmanager
def recording(into: StageTimes | None = None):
    """Record the stages that run inside; yields the StageTimes (`into`: add to these, e.g. to
    gather one engine's calls that run interleaved with another's)."""
    global _active
    if _active is not None:
        raise RuntimeError("stage times are already being recorded")
    _active = StageTimes() if into is None else into
    try:
        yield _active
    finally:
        _active = None
