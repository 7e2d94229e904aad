"""The served rows of `smgdiff bench model`: what the server runs per generation, by stage.

A served generation is one `Engine.step_many` call that plays `feel.apply_frames` frames for each
player, which regenerates each of them once (contact guidance, cleanup, decoding) and plays the
frames (the ball). Its time is split into the stages `smgdiff.stages` records: the network passes
(`tgm`, `denoiser`) and everything around them. The floor: the FLOPs of one generation (torch's
FlopCounterMode, matmuls and attention) over this machine's measured matmul throughput, the time
it could not go under; the share of the floor is floor / p50.
"""
import time
from dataclasses import dataclass, field

import torch
from torch.utils.flop_counter import FlopCounterMode

from ..control.controller import Control, Engine
from ..skills import SKILLS
from ..stages import StageTimes, recording
from ..timing import percentile
from .served_worker import DIRECTION, INTENSITY, SETTLE_CALLS

NETWORK_STAGES = ("tgm", "denoiser")
# The order stages are printed in; any other stage recorded is printed after them.
STAGE_ORDER = ("tgm", "denoiser", "guidance", "cleanup", "wished", "blend", "prepare", "decode", "ball")


@dataclass
class Served:
    p50: float                    # wall ms per call (all players of the batch)
    p99: float
    cpu_p50: float                # this process's CPU ms per call
    stages: dict = field(default_factory=dict)   # stage -> mean CPU ms per call

    def outside_network(self) -> float:
        return sum(ms for name, ms in self.stages.items() if name not in NETWORK_STAGES)


def served_players(engine: Engine, skills: list[str], seed: int = 0):
    """Controllers for `skills` (one each) that have played a few generations of them."""
    players = [engine.new_controller(seed=seed + i) for i in range(len(skills))]
    controls = [Control(DIRECTION, INTENSITY, skill) for skill in skills]
    frames = players[0].feel.apply_frames
    for _ in range(SETTLE_CALLS):
        engine.step_many([(player, control, frames) for player, control in zip(players, controls)])
    return [(player, control, frames) for player, control in zip(players, controls)]


class ServedTimer:
    """One engine's players for a row (settled), and the times of its timed calls so far."""

    def __init__(self, engine: Engine, skills: list[str], warmup: int):
        self.engine, self.requests = engine, served_players(engine, skills)
        for _ in range(warmup):
            engine.step_many(self.requests)
        self.times, self.cpu_times, self.stages = [], [], StageTimes()

    def call(self) -> None:
        with recording(self.stages):
            began, cpu = time.perf_counter(), time.process_time()
            self.engine.step_many(self.requests)
            self.times.append(1000.0 * (time.perf_counter() - began))
            self.cpu_times.append(1000.0 * (time.process_time() - cpu))

    def result(self) -> Served:
        return Served(percentile(sorted(self.times), 0.5), percentile(sorted(self.times), 0.99),
                      percentile(sorted(self.cpu_times), 0.5), self.stages.milliseconds(len(self.times), cpu=True))


def time_served(engines: dict, skills: list[str], repeats: int, warmup: int) -> dict:
    """{label: Served}: p50 / p99 of one served generation for a batch of players with `skills` on
    each engine, and its stages; the engines' calls interleaved one by one (the first to go
    rotating), so that a burst of other work on the machine falls on all of them alike."""
    timers = {label: ServedTimer(engine, skills, warmup) for label, engine in engines.items()}
    order = list(timers.values())
    for call in range(repeats):
        for timer in order[call % len(order):] + order[:call % len(order)]:
            timer.call()
    return {label: timer.result() for label, timer in timers.items()}


def generation_flops(engine: Engine, skill: str = "dribble") -> int:
    """FLOPs of one served generation at batch 1 (torch's count: matmuls, convolutions, attention)."""
    requests = served_players(engine, [skill])
    counter = FlopCounterMode(display=False)
    with counter:
        engine.step_many(requests)
    return counter.get_total_flops()


def matmul_throughput(seconds: float = 0.5, rows: int = 256, inner: int = 512, device="cpu") -> float:
    """FLOP/s of a [rows, inner] @ [inner, inner] float32 matmul on `device` of this machine, now
    (the shape of the denoiser's larger layers at batch 1 is of this order)."""
    device = torch.device(device)
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)
    a, b = torch.randn(rows, inner, device=device), torch.randn(inner, inner, device=device)
    for _ in range(5):
        a @ b
    sync()
    count, began = 0, time.perf_counter()
    while time.perf_counter() - began < seconds:
        a @ b
        count += 1
    sync()
    return 2.0 * rows * inner * inner * count / (time.perf_counter() - began)


def stage_columns(served: Served) -> str:
    names = [name for name in STAGE_ORDER if name in served.stages]
    names += sorted(name for name in served.stages if name not in STAGE_ORDER)
    return "  ".join(f"{name} {served.stages[name]:.2f}" for name in names)


def counting_engine(engines: dict) -> Engine:
    """The engine to count FLOPs on: one that is not compiled if any (torch's counter sees the
    operators eager PyTorch dispatches; the compiled kernels bypass it), else the first."""
    return next((engine for engine in engines.values() if engine.pipeline.execution != "compile"),
                next(iter(engines.values())))


def run_served_rows(engines: dict, repeats: int, warmup: int, batches=(1, 32), out=print) -> dict:
    """Print the served rows of each engine ({label: Engine}, e.g. one per execution path), side
    by side (`time_served` interleaves their calls): each skill at batch 1, then the larger
    batches, skills in turn; the stage breakdown of each and the floor. Returns {(label, skill or
    "mixed", batch): Served}."""
    results = {}
    flops = generation_flops(counting_engine(engines))
    throughput = matmul_throughput(device=next(iter(engines.values())).pipeline.device)
    floor_ms = 1000.0 * flops / throughput
    frames = next(iter(engines.values())).new_controller().feel.apply_frames
    out(f"served: Engine.step_many playing {frames} frames a player, one generation each (guidance, cleanup, the "
        f"played ball), {repeats} timed calls after {warmup}")
    out(f"floor   one generation is {flops / 1e6:.0f} MFLOP; a 256x512 @ 512x512 matmul runs at "
        f"{throughput / 1e9:.1f} GFLOP/s here now, so one generation cannot take less than {floor_ms:.2f} ms")
    out("p50, p99: wall ms per call; cpu: p50 of this process's CPU ms (other work on a busy machine inflates it "
        "far less); floor %: the floor's share of the wall p50")
    out("stages: mean CPU ms per call; tgm and denoiser are the network passes, the rest (outside, and per player) "
        "is everything around them")
    width = max(8, *(len(label) for label in engines))
    out(f"{'skill':<10} {'batch':>5} {'path':<{width}} {'p50':>8} {'p99':>8} {'cpu':>8} {'floor %':>8} {'outside':>8} "
        f"{'/player':>8}  stages")
    rows = [([skill], skill, 1) for skill in SKILLS]
    rows += [([SKILLS[i % len(SKILLS)] for i in range(batch)], "mixed", batch) for batch in batches if batch > 1]
    for skills, name, batch in rows:
        for label, served in time_served(engines, skills, repeats, warmup).items():
            results[label, name, batch] = served
            outside = served.outside_network()
            out(f"{name:<10} {batch:>5} {label:<{width}} {served.p50:>8.2f} {served.p99:>8.2f} {served.cpu_p50:>8.2f} "
                f"{100 * batch * floor_ms / served.p50:>7.1f}% "
                f"{outside:>8.2f} {outside / batch:>8.2f}  {stage_columns(served)}")
    return results
