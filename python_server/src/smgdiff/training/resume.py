"""Where a run starts: fresh, from another checkpoint's weights (--init-from), from its own
checkpoint (--resume), or as `--continue` decides for a recipe that may be cut short: resume an
unfinished run of the same settings, leave a finished one alone, refuse anything else."""
from dataclasses import dataclass, replace
from pathlib import Path

from ..errors import UserError
from ..models.checkpoint import load_checkpoint
from .settings import TrainSettings
from .tasks import TASKS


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


def first_given(*values):
    return next(value for value in values if value is not None)


def init_payload(settings: TrainSettings) -> dict | None:
    """The checkpoint --init-from names (its kind checked), or None."""
    if settings.init_from is None:
        return None
    return load_checkpoint(settings.init_from, kind=settings.kind)


@dataclass
class Start:
    settings: TrainSettings    # what to run with: --continue resolved, draws as the resumed run's
    resumed: dict | None       # the checkpoint this run continues (--resume)
    initial: dict | None       # the checkpoint whose weights a new run starts from (--init-from)
    finished: dict | None      # with --continue, the meta of a run that has trained its steps already


def plan_start(settings: TrainSettings, path: Path, processes: int, show: bool) -> Start:
    """Where the run writing `path` starts (see the module docstring)."""
    if settings.keep_going:
        starting_init_from = settings.init_from
        settings, finished = keep_going(settings, path, processes)
        if finished is not None:
            if show:
                print(f"{path} has trained {finished['steps']} steps already (--steps {settings.steps}): "
                      "nothing to do")
            return Start(settings, None, None, finished)
        if settings.resume and show:
            print(f"continuing {path}" + (f" (started from {starting_init_from})" if starting_init_from else ""))
    resumed = resume_payload(settings, path) if settings.resume else None
    initial = init_payload(settings)
    drawn = resumed["meta"] if resumed else {}
    settings = replace(settings, balance_skills=first_given(settings.balance_skills, drawn.get("balance_skills"), 0.0),
                       kick_weight=first_given(settings.kick_weight, drawn.get("kick_weight"), 1.0))
    if resumed is None and path.exists() and not settings.force:
        raise UserError(f"{path} exists; pass --resume to continue it or --force to start over")
    return Start(settings, resumed, initial, None)
