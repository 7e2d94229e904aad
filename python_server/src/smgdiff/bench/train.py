"""`smgdiff bench train`: what one training step of each stage costs here, and so a recipe.

A step is what `smgdiff train` repeats: cutting a batch of windows (the DataLoader's work in the
main process) and one optimiser step (losses, backward, clipping, AdamW, EMA). Each is timed on
its own, p50 and p99 over the timed steps after warm-up, with the stage's default config from
random weights (a step's cost does not depend on the weights), on the real training windows.
"""
import time
from pathlib import Path

import torch
from torch.utils.data import DataLoader, RandomSampler

from ..training.optimisation import start_state, train_step
from ..training.settings import TrainSettings
from ..training.tasks import TASKS, make_task
from ..training.windows import load_windows, to_device
from ..timing import machine, summarise

# What `--kind both` times: the two stages of SMGDiff.
STAGES = ("trajectory", "motion")
ROW = "{:<11} {:<8} {:>6} {:>14} {:>14} {:>14} {:>13}"


def time_steps(kind: str, data: Path, batch_size: int, steps: int, warmup: int, config: str | None = None,
               windows=None) -> dict:
    """{"cut": summary, "step": summary} in ms (see latency.summarise) of `steps` training steps
    of `kind` after `warmup` untimed ones; `windows` (load_windows' pair) spares a second read."""
    settings = TrainSettings(kind=kind, data=data, out=Path(), config=config, batch_size=batch_size, progress=False)
    train_set, _ = windows or load_windows(data, settings.stride, progress=False)
    task, _ = make_task(settings, None, train_set)
    device = torch.device("cpu")
    state = start_state(task, task.learning_rate, device, None)
    state.network.train()
    sampler = RandomSampler(train_set, replacement=True, num_samples=(steps + warmup) * batch_size,
                            generator=torch.Generator().manual_seed(0))
    batches = iter(DataLoader(train_set, batch_size=batch_size, sampler=sampler))
    cut, step = [], []
    for index in range(steps + warmup):
        started = time.perf_counter()
        batch = to_device(next(batches), device)
        cut_done = time.perf_counter()
        train_step(task, state.network, state, batch, task.learning_rate, steps + warmup)
        if index >= warmup:
            cut.append((cut_done - started) * 1000)
            step.append((time.perf_counter() - cut_done) * 1000)
    return {"cut": summarise(cut), "step": summarise(step)}


def run_train_bench(data: Path, kinds=STAGES, batch_size: int = 128, steps: int = 10, warmup: int = 2,
                    config: str | None = None, out=print) -> dict:
    """Time each stage's step and print a row per stage: ms per cut and step, and minutes per 1000
    steps (from the p50s)."""
    windows = load_windows(data, TrainSettings(kind="motion", data=data, out=Path()).stride, progress=False)
    out(f"smgdiff bench train: {machine()}, {torch.get_num_threads()} torch thread(s), batch {batch_size}, "
        f"{steps} timed steps after {warmup}")
    out(ROW.format("stage", "config", "batch", "cut p50/p99", "step p50/p99", "total p50", "min/1000 st"))
    results = {}
    for kind in kinds:
        name = config or TASKS[kind].default_config
        result = time_steps(kind, data, batch_size, steps, warmup, name, windows)
        total = result["cut"]["p50"] + result["step"]["p50"]
        result["total_p50"], result["minutes_per_1000_steps"] = total, total / 60
        results[kind] = result
        out(ROW.format(kind, name, batch_size, f"{result['cut']['p50']:.1f} / {result['cut']['p99']:.1f} ms",
                       f"{result['step']['p50']:.0f} / {result['step']['p99']:.0f} ms", f"{total:.0f} ms",
                       f"{total / 60:.1f}"))
    return results
