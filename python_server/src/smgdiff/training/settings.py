"""The settings of one training run (`smgdiff train KIND`'s options, or one run of a recipe) and
their checks."""
from dataclasses import dataclass
from pathlib import Path

from ..errors import UserError
from .tasks import TASKS, MotionTask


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
