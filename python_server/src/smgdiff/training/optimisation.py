"""One optimisation step and the state it changes: AdamW with a linear warmup and cosine decay,
gradient clipping, and the EMA weights inference uses; the validation loss; the checkpoint's
payload."""
import copy
import math
from dataclasses import dataclass

import torch

from ..errors import UserError
from ..models.checkpoint import load_weights, make_payload
from .windows import VALIDATION_SEED, to_device

WEIGHT_DECAY = 0.01
GRADIENT_CLIP = 1.0
WARMUP_STEPS = 200
FINAL_LEARNING_RATE = 0.1   # of the peak, at the last step
EMA_DECAY = 0.999


class EMA:
    """Exponential moving average of a model's weights; inference uses it.

    The decay ramps up as (1 + n) / (10 + n) towards `decay`, so that after a short run the
    average is not still mostly the random initial weights."""

    def __init__(self, model: torch.nn.Module, decay: float = EMA_DECAY):
        self.model = copy.deepcopy(model).eval().requires_grad_(False)
        self.decay, self.updates = decay, 0

    @torch.no_grad()
    def update(self, model: torch.nn.Module):
        self.updates += 1
        decay = min(self.decay, (1 + self.updates) / (10 + self.updates))
        for average, current in zip(self.model.state_dict().values(), model.state_dict().values()):
            if average.is_floating_point():
                average.lerp_(current, 1 - decay)
            else:
                average.copy_(current)


def learning_rate_factor(step: int, steps: int) -> float:
    """Linear warmup, then cosine decay from 1 to FINAL_LEARNING_RATE at the last step."""
    warmup = min(WARMUP_STEPS, steps // 10)
    if step < warmup:
        return (step + 1) / warmup
    progress = (step - warmup) / max(1, steps - 1 - warmup)
    return FINAL_LEARNING_RATE + (1 - FINAL_LEARNING_RATE) * 0.5 * (1 + math.cos(math.pi * min(progress, 1.0)))


@dataclass
class TrainingState:
    network: torch.nn.Module      # the raw model (not the DDP wrapper)
    ema: EMA
    optimizer: torch.optim.Optimizer
    step: int = 0


def start_state(task, learning_rate: float, device: torch.device, resumed: dict | None,
                initial: dict | None = None) -> TrainingState:
    """A fresh state; with `resumed`, that run's weights, optimiser, EMA and step; with `initial`
    (--init-from), that checkpoint's EMA weights as the start of a new run."""
    network = task.build().to(device)
    if initial:
        load_weights(network, initial["ema"], task.kind)
    state = TrainingState(network, EMA(network),
                          torch.optim.AdamW(network.parameters(), lr=learning_rate, weight_decay=WEIGHT_DECAY))
    if resumed:
        saved = resumed["model"]
        if load_weights(network, saved["weights"], task.kind):
            raise UserError("this checkpoint predates parameters the model has now, so its optimiser state "
                            "does not fit; start a new run from it with --init-from instead of --resume")
        state.optimizer.load_state_dict(saved["optimizer"])
        state.ema.model.load_state_dict(resumed["ema"])
        state.ema.updates, state.step = saved["ema_updates"], saved["step"]
    return state


def train_step(task, model, state: TrainingState, batch: dict, learning_rate: float, steps: int) -> float:
    for group in state.optimizer.param_groups:
        group["lr"] = learning_rate * learning_rate_factor(state.step, steps)
    loss = task.losses(model, batch)["total"]
    state.optimizer.zero_grad(set_to_none=True)
    loss.backward()
    torch.nn.utils.clip_grad_norm_(state.network.parameters(), GRADIENT_CLIP)
    state.optimizer.step()
    state.ema.update(state.network)
    state.step += 1
    return loss.item()


@torch.no_grad()
def validate(task, model: torch.nn.Module, loader, device: torch.device) -> dict[str, float]:
    """Mean loss terms over a fixed set of validation windows with fixed noise."""
    generator = torch.Generator(device).manual_seed(VALIDATION_SEED)
    totals, count = {}, 0
    for batch in loader:
        for name, value in task.losses(model, to_device(batch, device), generator).items():
            totals[name] = totals.get(name, 0.0) + float(value)
        count += 1
    return {name: total / count for name, total in totals.items()}


def checkpoint_payload(task, state: TrainingState, meta: dict) -> dict:
    """Plain tensors and values only, so that it loads with weights_only=True."""
    resume = {"weights": state.network.state_dict(), "optimizer": state.optimizer.state_dict(),
              "step": state.step, "ema_updates": state.ema.updates, "rng": torch.get_rng_state()}
    return make_payload(task.kind, task.config.to_dict(), task.feature_stats, task.trajectory_stats,
                        state.ema.model.state_dict(), meta, resume)
