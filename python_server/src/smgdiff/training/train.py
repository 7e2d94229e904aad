"""Training of both stages: one loop for the trajectory model (TGM), the motion denoiser and the
CM baseline (a motion denoiser steered by a target instead of a trajectory).

What differs by kind is small and lives in a task: its named configs, its learning rate and how
a batch becomes a loss. The loop owns the rest: AdamW with a linear warmup and cosine decay,
gradient clipping, EMA weights (what inference uses), validation on held-out players, atomic
checkpoints that --resume continues, and DistributedDataParallel when torchrun starts it (the
environment says so: RANK and WORLD_SIZE), so the same command scales to many GPUs or hosts.
"""
import copy
import json
import math
import os
import platform
import time
from collections import deque
from dataclasses import dataclass, replace
from pathlib import Path

import torch
import torch.distributed as dist
from torch.nn.parallel import DistributedDataParallel
from torch.utils.data import DataLoader, DistributedSampler, Sampler, Subset

from ..data.soccerx import MANIFEST, read_tree
from ..data.splits import load_split
from ..data.windows import WindowDataset, compute_stats
from ..motion.stats import FeatureStats
from ..motion.window import PAST, WINDOW
from ..motion.layout import Slices
from ..motion.trajectory import target_from_trajectory
from ..errors import UserError
from ..progress import Progress
from ..skills import SKILL_INDEX
from ..models.checkpoint import load_checkpoint, load_weights, make_payload, save_checkpoint, stats_of
from ..models.diffusion import Schedule
from .losses import motion_losses, trajectory_losses
from ..models.motion import MotionCondition, MotionConfig, build_motion_denoiser
from ..models.cm import CM_FILE
from ..models.pipeline import MOTION_FILE, TRAJECTORY_FILE
from ..models.trajectory import TrajectoryCondition, TrajectoryConfig, TrajectoryModel

# Validation windows overlap less than training ones: the same players, fewer near-duplicates.
VALIDATION_STRIDE = 8
VALIDATION_SEED = 0
WEIGHT_DECAY = 0.01
GRADIENT_CLIP = 1.0
WARMUP_STEPS = 200
FINAL_LEARNING_RATE = 0.1   # of the peak, at the last step
EMA_DECAY = 0.999
RECENT_LOSSES = 50          # the reported train loss is the mean over this many last steps


class Task:
    """How one kind of model is built and trained; subclasses name their configs."""

    # TrainSettings fields whose `smgdiff train KIND` default differs for this kind (its recipe).
    run_defaults: dict = {}

    def __init__(self, config, feature_stats: FeatureStats, trajectory_stats: FeatureStats):
        self.config, self.feature_stats, self.trajectory_stats = config, feature_stats, trajectory_stats


class MotionTask(Task):
    """x0 of the 45 future frames from a noised copy at a random step, given skill and past
    frames (dropped for `skill_drop` and `past_drop` of the items, for classifier-free guidance)
    and the true future trajectory."""

    kind, title, file, learning_rate = "motion", "the motion denoiser", MOTION_FILE, 5e-4
    default_config = "fast"
    # "realtime" is the size that fits the 12 ms budget compiled on one 2-core CPU thread
    # (python_server/docs/models.md, "Sizes and execution paths").
    configs = {"fast": MotionConfig, "paper": MotionConfig.paper,
               "realtime": lambda: MotionConfig(width=128, layers=3, ff=256),
               "tiny": lambda: MotionConfig(width=32, layers=2, heads=2, ff=64)}
    config_type = MotionConfig

    def __init__(self, config: MotionConfig, feature_stats: FeatureStats, trajectory_stats: FeatureStats):
        super().__init__(config, feature_stats, trajectory_stats)
        self.schedule = Schedule(config.steps)

    def build(self) -> torch.nn.Module:
        return build_motion_denoiser(self.config)

    def losses(self, model, batch: dict, generator: torch.Generator | None = None) -> dict:
        features = self.feature_stats.normalise(batch["features"])
        past, target = features[:, :PAST], features[:, PAST:]
        items, device = target.shape[0], target.device
        t = torch.randint(self.schedule.steps, (items,), generator=generator, device=device)
        noise = torch.randn(target.shape, generator=generator, device=device)
        keep_past = torch.rand(items, generator=generator, device=device) >= self.config.past_drop
        keep_skill = torch.rand(items, generator=generator, device=device) >= self.config.skill_drop
        condition = replace(self.condition(batch, past), keep_past=keep_past, keep_skill=keep_skill)
        predicted = model(self.schedule.q_sample(target, t, noise), t, condition)
        return motion_losses(predicted, target, self.feature_stats, self.config)

    def condition(self, batch: dict, past: torch.Tensor) -> MotionCondition:
        """The condition of a batch with normalised past frames, nothing dropped."""
        return MotionCondition.of(batch["skill"], past, self.trajectory_stats.normalise(batch["future_trajectory"]))


# The CM baseline's recipe (CMTask has the reasons): its model and loss, and its run's length.
CM_MODEL = {"condition": "target", "steps": 4, "dropout": 0.2, "skill_drop": 0.0, "loss_simple": 5.0,
            "loss_velocity": 10.0, "loss_position": 1.0, "loss_foot": 1.0}
CM_RUN_STEPS = 6000


class CMTask(MotionTask):
    """The CM baseline, CAMDM-style: the motion denoiser's objective with the target of the
    window's true future (the straight path from the last past frame's root to the last future
    frame's, its speed over the 1.5 s and the heading there: smgdiff.motion.trajectory
    .target_from_trajectory) in place of its trajectory.

    The recipe (CM_MODEL, CM_RUN_STEPS, run_defaults, the learning rate) is CAMDM's where this
    loop and loss have the part: AdamW at 5e-4 with cosine decay to 0.1x, 4 diffusion steps in
    training and sampling, the past dropped for 15% of the items (for guidance on it, which it
    samples without, as SMGDiff's rows do), dropout 0.2 and loss weights x0 5, velocity 10, FK
    positions 1, foot 1 (their FK-velocity term has no counterpart here). CAMDM has no skill
    guidance, so the skill is never dropped. Scaled to 2
    CPU cores: SMGDiff's own fast layout at d 128 (theirs: d 256 over 147 tokens; d 256 costs
    about twice the step here), batch 128 (theirs 1024) and 6000 steps (theirs 500 epochs). A step
    costs two thirds of a motion-denoiser step (12 condition tokens instead of 56), about 0.75 s
    on 2 cores, so the run takes about 80 minutes (`smgdiff bench train --kind cm`)."""

    kind, title, file, learning_rate = "cm", "the CM baseline (CAMDM-style motion denoiser)", CM_FILE, 5e-4
    default_config = "camdm"
    configs = {"camdm": lambda: MotionConfig(**CM_MODEL),
               "tiny": lambda: MotionConfig(**{**CM_MODEL, "width": 32, "layers": 2, "heads": 2, "ff": 64})}
    run_defaults = {"steps": CM_RUN_STEPS, "batch_size": 128, "val_every": 250, "save_every": 250}

    def condition(self, batch: dict, past: torch.Tensor) -> MotionCondition:
        return MotionCondition.of(batch["skill"], past, target=target_from_trajectory(batch["future_trajectory"]))


class TrajectoryTask(Task):
    """The future trajectory from skill, past trajectory and waypoints of the true future,
    roughened (noise, dropped waypoints) the way keyboard waypoints are rough."""

    kind, title, file, learning_rate = "trajectory", "the trajectory model (TGM)", TRAJECTORY_FILE, 3e-4
    default_config = "default"
    configs = {"default": TrajectoryConfig, "tiny": lambda: TrajectoryConfig(width=32, layers=1, heads=2, ff=64)}
    config_type = TrajectoryConfig

    def build(self) -> torch.nn.Module:
        return TrajectoryModel(self.config)

    def losses(self, model, batch: dict, generator: torch.Generator | None = None) -> dict:
        stats = self.trajectory_stats
        waypoints = stats.normalise(batch["waypoints"])
        waypoints = waypoints + self.config.waypoint_noise * torch.randn(
            waypoints.shape, generator=generator, device=waypoints.device)
        keep = torch.rand(waypoints.shape[:2], generator=generator, device=waypoints.device) >= self.config.waypoint_drop
        condition = TrajectoryCondition(batch["skill"], waypoints, stats.normalise(batch["past_trajectory"]), keep)
        return trajectory_losses(model, condition, stats.normalise(batch["future_trajectory"]), self.config, generator)


TASKS = {task.kind: task for task in (TrajectoryTask, MotionTask, CMTask)}


@dataclass
class TrainSettings:
    kind: str                      # a kind in TASKS: "trajectory", "motion" or "cm"
    data: Path
    out: Path
    config: str | None = None      # a name in the task's configs; None: the kind's default
    steps: int = 5000              # total optimiser steps (a resumed run trains up to this)
    schedule_steps: int | None = None   # the learning-rate schedule's length; None: `steps`
    batch_size: int = 256          # per process; under torchrun the effective batch is N times this
    lr: float | None = None        # peak learning rate; None: the task's
    seed: int = 0
    device: str = "auto"           # cpu, cuda or auto
    workers: int = 0               # DataLoader worker processes
    stride: int = 2                # frames between training windows
    val_every: int = 500
    val_batches: int = 8
    save_every: int = 1000
    resume: bool = False
    force: bool = False            # start over even if OUT already holds a checkpoint of this kind
    # For a recipe that may be cut short: resume OUT's checkpoint if it is an unfinished run of
    # these settings, leave it if it has trained `steps` already, else start a new run.
    keep_going: bool = False
    init_from: Path | None = None  # start from this checkpoint's EMA weights, config and statistics
    # How windows are drawn; None: as the resumed run drew them, else 0 and 1 (the data's own mix).
    balance_skills: float | None = None   # 0: windows as they come; 1: each skill drawn equally often
    kick_weight: float | None = None      # windows whose future holds a kick are drawn this many times as often
    loss_ball: float | None = None        # motion only: the config's loss_ball instead of the one it has
    progress: bool = True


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
class Distributed:
    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    enabled: bool = False

    @property
    def is_main(self) -> bool:
        return self.rank == 0


def distributed_from_environment() -> Distributed:
    """What torchrun says about this process (not started by torchrun: one process)."""
    if "RANK" not in os.environ or "WORLD_SIZE" not in os.environ:
        return Distributed()
    return Distributed(int(os.environ["RANK"]), int(os.environ["WORLD_SIZE"]),
                       int(os.environ.get("LOCAL_RANK", 0)), enabled=True)


def choose_device(name: str, distributed: Distributed) -> torch.device:
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda":
        if not torch.cuda.is_available():
            raise UserError("--device cuda, but torch sees no CUDA device here; use --device cpu or auto")
        return torch.device("cuda", distributed.local_rank)
    if name != "cpu":
        raise UserError(f"unknown --device {name!r}; use cpu, cuda or auto")
    return torch.device("cpu")


def manifest_generator(data: Path) -> str | None:
    """What wrote the dataset, as its manifest says (the built-in set: "smgdiff-synth N"), else None."""
    path = data / MANIFEST
    return json.loads(path.read_text()).get("generator") if path.is_file() else None


def load_windows(data: Path, stride: int, progress: bool) -> tuple[WindowDataset, WindowDataset]:
    """(training windows, validation windows): the validation players' (data.splits), never the
    test players'."""
    report = read_tree(data, progress=progress)
    if not report.clips:
        raise UserError(f"no usable clips in {data}; `smgdiff data check {data}` says why")
    split = load_split(data, report.clips)
    if progress:
        print(f"{len(split.train)} training clips, {len(split.validation)} validation clips "
              f"(split by {split.rule}; the {len(split.test)} test clips are left out): cutting windows")
    train_set = WindowDataset(split.train, stride=stride)
    if len(train_set) == 0:
        raise UserError(f"no training windows in {data}: the training clips need at least {WINDOW} frames each")
    return train_set, WindowDataset(split.validation, stride=VALIDATION_STRIDE)


def skill_weights(dataset: WindowDataset, balance: float) -> torch.Tensor:
    """Sampling weight per window: its skill's window count to the power -`balance`, so 0 keeps
    the data's mix and 1 draws every skill equally often (the built-in set has three times as
    many dribble windows as shot windows)."""
    skills = torch.tensor([SKILL_INDEX[dataset.clips[clip].skill] for clip, _ in dataset.windows])
    counts = torch.bincount(skills).double()
    return counts[skills].pow(-balance)


# A kick: the ball's speed changes by more than this between two frames (m/s). Dribble touches
# and trick cuts change it by 1.5-2.6 m/s in the built-in set, shots by 15-29.
KICK_SPEED_CHANGE = 6.0


def kick_windows(dataset: WindowDataset, threshold: float = KICK_SPEED_CHANGE) -> torch.Tensor:
    """[windows] bool: the window's future frames hold a kick (see KICK_SPEED_CHANGE)."""
    flags = []
    for clip_index, start in dataset.windows:
        speed = dataset.features[clip_index][start + PAST - 1:start + WINDOW, Slices.BALL_VEL].norm(dim=-1)
        flags.append(bool(((speed[1:] - speed[:-1]).abs() > threshold).any()))
    return torch.tensor(flags, dtype=torch.bool)


def sampling_weights(dataset: WindowDataset, balance: float, kick_weight: float) -> torch.Tensor:
    """skill_weights, times `kick_weight` for the windows whose future holds a kick."""
    weights = skill_weights(dataset, balance)
    if kick_weight != 1.0:
        weights = torch.where(kick_windows(dataset), weights * kick_weight, weights)
    return weights


class WeightedDistributedSampler(Sampler):
    """Each epoch, len(weights) windows drawn with replacement in proportion to `weights` (the
    same draw in every process for a seed and epoch), split between processes as
    DistributedSampler splits: process r takes every world_size-th from the r-th."""

    def __init__(self, weights: torch.Tensor, num_replicas: int = 1, rank: int = 0, seed: int = 0):
        self.weights, self.num_replicas, self.rank, self.seed, self.epoch = weights, num_replicas, rank, seed, 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __len__(self) -> int:
        return math.ceil(len(self.weights) / self.num_replicas)

    def __iter__(self):
        generator = torch.Generator().manual_seed(self.seed + self.epoch)
        drawn = torch.multinomial(self.weights, len(self) * self.num_replicas, replacement=True, generator=generator)
        return iter(drawn[self.rank::self.num_replicas].tolist())


def make_sampler(dataset: WindowDataset, settings: TrainSettings, distributed: Distributed):
    if settings.balance_skills == 0 and settings.kick_weight == 1.0:
        return DistributedSampler(dataset, num_replicas=distributed.world_size, rank=distributed.rank,
                                  shuffle=True, seed=settings.seed)
    weights = sampling_weights(dataset, settings.balance_skills, settings.kick_weight)
    return WeightedDistributedSampler(weights, distributed.world_size, distributed.rank, settings.seed)


def batches(loader: DataLoader, sampler: DistributedSampler, dataset: WindowDataset, seed: int, epoch: int):
    """Endless batches, a fresh shuffle and fresh trajectory smoothing choices each epoch."""
    while True:
        sampler.set_epoch(epoch)
        dataset.seed = seed + epoch
        yield from loader
        epoch += 1


def to_device(batch: dict, device: torch.device) -> dict:
    return {name: value.to(device, non_blocking=True) for name, value in batch.items()}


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


def validation_loader(dataset: WindowDataset, settings: TrainSettings) -> DataLoader | None:
    """A fixed random subset of `val_batches` batches (the windows come ordered by clip)."""
    if len(dataset) == 0:
        return None
    order = torch.randperm(len(dataset), generator=torch.Generator().manual_seed(VALIDATION_SEED))
    subset = Subset(dataset, order[:settings.val_batches * settings.batch_size].tolist())
    return DataLoader(subset, batch_size=settings.batch_size, num_workers=settings.workers)


def hardware(device: torch.device, distributed: Distributed) -> str:
    parts = [platform.platform(), f"{os.cpu_count()} CPUs", f"{torch.get_num_threads()} torch threads"]
    if device.type == "cuda":
        parts.append(torch.cuda.get_device_name(device))
    if distributed.enabled:
        parts.append(f"{distributed.world_size} processes")
    return ", ".join(parts)


def resume_payload(settings: TrainSettings, path: Path) -> dict:
    payload = load_checkpoint(path, kind=settings.kind)
    if "model" not in payload:
        raise UserError(f"{path} holds inference weights only, no training state to resume from; "
                        "train again without --resume")
    named = payload.get("meta", {}).get("config_name")
    if settings.config is not None and settings.config != named:
        raise UserError(f"{path} was trained with --config {named}; a resumed run keeps it, so leave "
                        "--config out or start over without --resume")
    if payload["model"]["step"] >= settings.steps:
        raise UserError(f"{path} has already trained {payload['model']['step']} steps; pass a larger "
                        "--steps to train on")
    return payload


# What a run's meta records of the settings that --continue must find unchanged to go on with it.
CONTINUED_SETTINGS = ("data", "seed", "batch_size", "processes", "learning_rate", "balance_skills",
                      "kick_weight", "schedule_steps")


def continued_settings(settings: TrainSettings, processes: int) -> dict:
    """The CONTINUED_SETTINGS these settings give a run (as its meta records them)."""
    return {"data": str(settings.data), "seed": settings.seed, "batch_size": settings.batch_size,
            "processes": processes, "learning_rate": settings.lr or TASKS[settings.kind].learning_rate,
            "balance_skills": first_given(settings.balance_skills, 0.0),
            "kick_weight": first_given(settings.kick_weight, 1.0),
            "schedule_steps": settings.schedule_steps or settings.steps}


def keep_going(settings: TrainSettings, path: Path, processes: int) -> tuple[TrainSettings, dict | None]:
    """--continue: (the settings to run with, None), or (settings, the finished run's meta) when
    `path` has trained `steps` already. An unfinished run is resumed only if it was started with
    the same settings (and --init-from checkpoint); anything else in the way is an error, never
    overwritten."""
    if not path.exists():
        return replace(settings, keep_going=False), None
    payload = load_checkpoint(path, kind=settings.kind)
    meta = payload.get("meta", {})
    if "model" not in payload:
        raise UserError(f"{path} holds inference weights only, not a run --continue can go on with; "
                        "pass another --out, or --force to start over")
    wanted = continued_settings(settings, processes)
    if settings.config is not None:
        wanted["config_name"] = settings.config
    wanted["init_from"] = str(settings.init_from) if settings.init_from else None
    found = {name: meta.get(name) for name in CONTINUED_SETTINGS + ("config_name",)}
    found["init_from"] = meta.get("init_from", {}).get("path")
    differ = [f"{name} {found[name]!r} (now {wanted[name]!r})" for name in wanted if found[name] != wanted[name]]
    if differ:
        raise UserError(f"{path} is a run with other settings, so --continue will not go on with it: "
                        f"{'; '.join(differ)}. Pass another --out, or --force to start over")
    step = payload["model"]["step"]
    if step >= settings.steps:
        return settings, meta
    return replace(settings, keep_going=False, resume=True, init_from=None), None


def check_settings(settings: TrainSettings):
    for option, value, least in (("--steps", settings.steps, 1), ("--batch-size", settings.batch_size, 1),
                                 ("--val-every", settings.val_every, 1), ("--save-every", settings.save_every, 1),
                                 ("--workers", settings.workers, 0)):
        if value < least:
            raise UserError(f"{option} must be at least {least}, got {value}")
    if settings.lr is not None and settings.lr <= 0:
        raise UserError(f"--lr must be positive, got {settings.lr}")
    if settings.schedule_steps is not None and settings.schedule_steps < settings.steps:
        raise UserError(f"--schedule-steps ({settings.schedule_steps}) must be at least --steps ({settings.steps})")
    if settings.kick_weight is not None and not settings.kick_weight > 0:
        raise UserError(f"--kick-weight must be positive, got {settings.kick_weight}")
    if settings.balance_skills is not None and not 0 <= settings.balance_skills <= 1:
        raise UserError(f"--balance-skills must be in [0, 1], got {settings.balance_skills}")
    if settings.loss_ball is not None:
        if not issubclass(TASKS[settings.kind], MotionTask):
            raise UserError("--loss-ball weighs the motion denoiser's ball rows; the trajectory model has none")
        if not settings.loss_ball >= 0:
            raise UserError(f"--loss-ball must be at least 0, got {settings.loss_ball}")
    if settings.keep_going and (settings.resume or settings.force):
        raise UserError("--continue already resumes an unfinished run and starts one where there is none; "
                        "leave out --resume and --force")
    if settings.init_from is not None:
        if settings.resume:
            raise UserError("--init-from starts a new run from another checkpoint and --resume continues "
                            "this one; pass one of them")
        if settings.config is not None:
            raise UserError("--init-from keeps the config of the checkpoint it starts from; leave --config out")


def first_given(*values):
    return next(value for value in values if value is not None)


def init_payload(settings: TrainSettings) -> dict | None:
    """The checkpoint --init-from names (its kind checked), or None."""
    if settings.init_from is None:
        return None
    return load_checkpoint(settings.init_from, kind=settings.kind)


def make_task(settings: TrainSettings, resumed: dict | None, train_set: WindowDataset):
    """(task, config name): a resumed run, or one started from another checkpoint, keeps that
    checkpoint's config and statistics; a new one takes the named config and the statistics of
    its training windows."""
    task_type = TASKS[settings.kind]
    if resumed:
        config, stats = task_type.config_type(**resumed["config"]), (stats_of(resumed, "feature_stats"),
                                                                      stats_of(resumed, "trajectory_stats"))
        name = resumed["meta"]["config_name"]
    else:
        name = settings.config or task_type.default_config
        if name not in task_type.configs:
            raise UserError(f"unknown {settings.kind} config {name!r}; choose from {', '.join(task_type.configs)}")
        config, stats = task_type.configs[name](), compute_stats(train_set)
    if settings.loss_ball is not None:
        config = replace(config, loss_ball=settings.loss_ball)
    return task_type(config, *stats), name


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


def checkpoint_payload(task, state: TrainingState, meta: dict) -> dict:
    """Plain tensors and values only, so that it loads with weights_only=True."""
    resume = {"weights": state.network.state_dict(), "optimizer": state.optimizer.state_dict(),
              "step": state.step, "ema_updates": state.ema.updates, "rng": torch.get_rng_state()}
    return make_payload(task.kind, task.config.to_dict(), task.feature_stats, task.trajectory_stats,
                        state.ema.model.state_dict(), meta, resume)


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


def recorded_pieces(meta: dict) -> list[dict]:
    """The pieces a checkpoint's run was made in (see `train`). A run saved before pieces were
    recorded, or whose record does not end at its step (commit 66f61ee kept the first save's
    piece only), counts as one piece of its whole time on its hardware."""
    pieces = meta.get("pieces") or []
    if pieces and pieces[-1].get("to_step") == meta.get("steps"):
        return [dict(piece) for piece in pieces]
    return [{"from_step": 0, "to_step": meta.get("steps"), "seconds": meta.get("wall_seconds"),
             "hardware": meta.get("hardware")}]


def dataset_meta(dataset: WindowDataset) -> dict:
    return {"clips": len(dataset.clips), "frames": sum(clip.frames for clip in dataset.clips), "windows": len(dataset),
            "players": sorted({clip.player for clip in dataset.clips if clip.player is not None})}


def train(settings: TrainSettings) -> dict:
    """Train one model and write OUT/<kind>.pt; returns the checkpoint's meta (the first process's:
    the others neither save nor report)."""
    started = time.monotonic()
    check_settings(settings)
    path = Path(settings.out) / TASKS[settings.kind].file
    distributed = distributed_from_environment()
    if settings.keep_going:
        starting_init_from = settings.init_from
        settings, finished = keep_going(settings, path, distributed.world_size)
        if finished is not None:
            if settings.progress and distributed.is_main:
                print(f"{path} has trained {finished['steps']} steps already (--steps {settings.steps}): "
                      "nothing to do")
            return dict(finished, unchanged=True)
        if settings.resume and settings.progress and distributed.is_main:
            print(f"continuing {path}" + (f" (started from {starting_init_from})" if starting_init_from else ""))
    resumed = resume_payload(settings, path) if settings.resume else None
    initial = init_payload(settings)
    drawn = resumed["meta"] if resumed else {}
    settings = replace(settings, balance_skills=first_given(settings.balance_skills, drawn.get("balance_skills"), 0.0),
                       kick_weight=first_given(settings.kick_weight, drawn.get("kick_weight"), 1.0))
    if resumed is None and path.exists() and not settings.force:
        raise UserError(f"{path} exists; pass --resume to continue it or --force to start over")
    device = choose_device(settings.device, distributed)
    show = settings.progress and distributed.is_main
    train_set, val_set = load_windows(Path(settings.data), settings.stride, show)
    task, config_name = make_task(settings, resumed or initial, train_set)

    if distributed.enabled:
        if device.type == "cuda":
            torch.cuda.set_device(device)
        dist.init_process_group("nccl" if device.type == "cuda" else "gloo")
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
    meta = {"data": str(settings.data), "data_generator": manifest_generator(Path(settings.data)),
            "train": dataset_meta(train_set), "validation": dataset_meta(val_set),
            "config_name": config_name, "seed": settings.seed, "batch_size": settings.batch_size,
            "processes": distributed.world_size, "learning_rate": learning_rate,
            "hardware": hardware(device, distributed), "torch": str(torch.__version__),
            "balance_skills": settings.balance_skills, "kick_weight": settings.kick_weight,
            "schedule_steps": schedule_steps}
    if initial:
        meta["init_from"] = {key: initial["meta"].get(key)
                             for key in ("steps", "wall_seconds", "val_loss", "init_from", "data_generator")}
        meta["init_from"]["path"] = str(settings.init_from)
    elif resumed and "init_from" in resumed["meta"]:
        meta["init_from"] = resumed["meta"]["init_from"]
    previous_seconds = resumed["meta"]["wall_seconds"] if resumed else 0.0
    # A run resumed after an interruption is made in pieces, perhaps on other machines: each
    # piece's steps, time and hardware are kept (a run from before this was recorded: one piece).
    pieces = recorded_pieces(resumed["meta"]) if resumed else []
    piece = {"from_step": state.step, "to_step": state.step, "seconds": 0.0, "hardware": meta["hardware"]}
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
            piece.update(to_step=state.step, seconds=time.monotonic() - started)
            meta.update(steps=state.step, train_loss=sum(recent) / len(recent), val_loss=val_losses.get("total"),
                        val_losses=val_losses, wall_seconds=previous_seconds + piece["seconds"],
                        pieces=[dict(each) for each in pieces + [piece]])
            save_checkpoint(path, checkpoint_payload(task, state, dict(meta)))
        if bar:
            val = f", val {val_losses['total']:.4f}" if val_losses else ""
            bar.update(note=f"loss {sum(recent) / len(recent):.4f}{val}")
    if bar:
        bar.close()
    if distributed.enabled:
        dist.barrier()
        dist.destroy_process_group()
    return meta
