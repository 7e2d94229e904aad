"""The training loop: one for the trajectory model (TGM), the motion denoiser and the CM baseline.

What differs by kind lives in a task (smgdiff.training.tasks). The loop, read top to bottom:
where the run starts (smgdiff.training.resume), the windows it draws (windows), the optimiser
steps and EMA weights (optimisation), validation on held-out players, atomic checkpoints that
carry what the model card is written from (record), and DistributedDataParallel when torchrun
starts it (distributed), so the same command scales to many GPUs or hosts.
"""
import time
from collections import deque
from pathlib import Path

import torch
from torch.nn.parallel import DistributedDataParallel
from torch.utils.data import DataLoader

from ..models.checkpoint import save_checkpoint
from ..progress import Progress
from .distributed import choose_device, distributed_from_environment, hardware, join_processes, leave_processes
from .optimisation import checkpoint_payload, start_state, train_step, validate
from .record import Pieces, run_meta
from .resume import plan_start
from .settings import TrainSettings, check_settings
from .tasks import TASKS, make_task
from .windows import batches, load_windows, make_sampler, to_device, validation_loader

RECENT_LOSSES = 50          # the reported train loss is the mean over this many last steps


def train(settings: TrainSettings) -> dict:
    """Train one model and write OUT/<kind>.pt; returns the checkpoint's meta (the first process's:
    the others neither save nor report)."""
    started = time.monotonic()
    check_settings(settings)
    path = Path(settings.out) / TASKS[settings.kind].file
    distributed = distributed_from_environment()
    show = settings.progress and distributed.is_main
    start = plan_start(settings, path, distributed.world_size, show)
    if start.finished is not None:
        return dict(start.finished, unchanged=True)
    settings, resumed, initial = start.settings, start.resumed, start.initial
    device = choose_device(settings.device, distributed)
    train_set, val_set = load_windows(Path(settings.data), settings.stride, show)
    task, config_name = make_task(settings, resumed or initial, train_set)

    join_processes(distributed, device)
    learning_rate = settings.lr or task.learning_rate
    # Each process draws its own noise; a resumed run draws fresh noise rather than replaying
    # (its first process continues the saved random state).
    torch.manual_seed(settings.seed + 1009 * distributed.rank + (resumed["model"]["step"] if resumed else 0))
    state = start_state(task, learning_rate, device, resumed, initial)
    if resumed and distributed.is_main:
        torch.set_rng_state(resumed["model"]["rng"])
    model = DistributedDataParallel(state.network, device_ids=[device.index] if device.type == "cuda" else None) \
        if distributed.enabled else state.network

    sampler = make_sampler(train_set, settings, distributed)
    loader = DataLoader(train_set, batch_size=settings.batch_size, sampler=sampler, num_workers=settings.workers,
                        pin_memory=device.type == "cuda")
    stream = batches(loader, sampler, train_set, settings.seed, epoch=state.step // max(1, len(loader)))
    validation = validation_loader(val_set, settings) if distributed.is_main else None
    schedule_steps = settings.schedule_steps or settings.steps
    run_hardware = hardware(device, distributed)
    meta = run_meta(settings, train_set, val_set, config_name, distributed.world_size, learning_rate, run_hardware,
                    resumed, initial)
    pieces = Pieces(resumed, state.step, run_hardware)
    recent, val_losses = deque(maxlen=RECENT_LOSSES), {}
    bar = Progress(settings.steps - state.step, f"training {task.kind}") if show else None
    state.network.train()
    while state.step < settings.steps:
        recent.append(train_step(task, model, state, to_device(next(stream), device), learning_rate, schedule_steps))
        if not distributed.is_main:
            continue
        last = state.step == settings.steps
        if validation is not None and (state.step % settings.val_every == 0 or last):
            val_losses = validate(task, state.ema.model, validation, device)
        if state.step % settings.save_every == 0 or last:
            meta.update(steps=state.step, train_loss=sum(recent) / len(recent), val_loss=val_losses.get("total"),
                        val_losses=val_losses, **pieces.up_to(state.step, time.monotonic() - started))
            save_checkpoint(path, checkpoint_payload(task, state, dict(meta)))
        if bar:
            val = f", val {val_losses['total']:.4f}" if val_losses else ""
            bar.update(note=f"loss {sum(recent) / len(recent):.4f}{val}")
    if bar:
        bar.close()
    leave_processes(distributed)
    return meta
