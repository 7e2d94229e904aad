"""`smgdiff bench compare`: the served generation of this checkout against another source tree,
timed in turn in one run, so that a busy machine's load falls on both alike.

Each side is a worker process (smgdiff.bench.served_worker, run with PYTHONPATH at that side's
source) holding its own Engine; the driver asks them for a few calls at a time, alternating
which goes first, and pools each side's times per row. Both sides load the same model folder.
"""
import json
import os
import subprocess
import sys
from pathlib import Path

from ..errors import UserError
from ..skills import SKILLS
from ..timing import load_average, machine, percentile
from . import served_worker

HERE = Path(__file__).resolve().parents[2]      # this checkout's python_server/src


def _figures(times: list) -> tuple[float, float, float]:
    """(wall p50, wall p99, cpu p50) of [wall, cpu] pairs."""
    wall, cpu = sorted(pair[0] for pair in times), sorted(pair[1] for pair in times)
    return percentile(wall, 0.5), percentile(wall, 0.99), percentile(cpu, 0.5)


class _Worker:
    def __init__(self, source: Path, model_dir: Path, threads: int):
        environment = dict(os.environ, PYTHONPATH=str(source), OMP_NUM_THREADS=str(threads))
        self.process = subprocess.Popen([sys.executable, served_worker.__file__, str(model_dir), str(threads)],
                                        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=environment)
        self._read()

    def _read(self):
        line = self.process.stdout.readline()
        if not line:
            raise UserError(f"a bench worker stopped (exit {self.process.wait()}); its error is printed above")
        return json.loads(line)

    def time(self, skills: list[str], calls: int) -> list[float]:
        self.process.stdin.write(f"{','.join(skills)} {calls}\n")
        self.process.stdin.flush()
        return self._read()

    def close(self):
        self.process.stdin.close()
        self.process.wait()


def run_compare(baseline: Path, model_dir: Path, rounds: int, calls: int, threads: int, batches=(1, 32), out=print) -> dict:
    """Print p50 / p99 of both sides per row (each skill at batch 1, then mixed batches); returns
    {(row, batch): {"this": [[wall, cpu] ms...], "baseline": [...]}}."""
    if not (baseline / "smgdiff" / "control" / "controller.py").is_file():
        raise UserError(f"{baseline} is not a python_server/src folder of smgdiff (no smgdiff/control/controller.py)")
    out("smgdiff bench compare: the served generation (Engine.step_many, one generation a player, guidance, "
        "cleanup, the played ball), this checkout against a baseline, interleaved")
    out(f"machine  {machine()}")
    out(f"this     {HERE}\nbaseline {baseline}\nmodel    {model_dir}, {threads} thread(s) a side, "
        f"{rounds} rounds of {calls} calls a row and side, the side that goes first alternating")
    sides = {"this": _Worker(HERE, model_dir, threads), "baseline": _Worker(baseline, model_dir, threads)}
    rows = [([skill], skill, 1) for skill in SKILLS]
    rows += [([SKILLS[i % len(SKILLS)] for i in range(batch)], "mixed", batch) for batch in batches if batch > 1]
    results = {}
    out("wall: p50 and p99 of the wall time; cpu: p50 of the process's CPU time, which other work on the machine "
        "inflates far less; ratio: baseline / this")
    out(f"\n{'':<16} {'---------- this ----------':>27}  {'-------- baseline --------':>27}  {'-- ratio --':>12}")
    out(f"{'skill':<10} {'batch':>5} {'p50':>8} {'p99':>8} {'cpu':>8}  {'p50':>8} {'p99':>8} {'cpu':>8}  "
        f"{'p50':>5} {'cpu':>6}")
    try:
        for skills, label, batch in rows:
            times = results[label, batch] = {"this": [], "baseline": []}
            for round_ in range(rounds):
                order = ("this", "baseline") if round_ % 2 == 0 else ("baseline", "this")
                for side in order:
                    times[side] += sides[side].time(skills, calls)
            figures = {side: _figures(times[side]) for side in sides}
            (p50, p99, cpu), (base_p50, base_p99, base_cpu) = figures["this"], figures["baseline"]
            out(f"{label:<10} {batch:>5} {p50:>8.2f} {p99:>8.2f} {cpu:>8.2f}  {base_p50:>8.2f} {base_p99:>8.2f} "
                f"{base_cpu:>8.2f}  {base_p50 / p50:>4.2f}x {base_cpu / cpu:>5.2f}x")
    finally:
        for worker in sides.values():
            worker.close()
    out(f"({load_average()} at end; ms per call, all players of the batch)")
    return results
