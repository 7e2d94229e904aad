"""What a checkpoint's meta records of its run, which the model card is written from: the data and
settings, the hardware, and the pieces an interrupted run was made in."""
import json
from pathlib import Path

import torch

from ..data.soccerx import MANIFEST
from ..data.windows import WindowDataset
from .settings import TrainSettings


def manifest_generator(data: Path) -> str | None:
    """What wrote the dataset, as its manifest says (the built-in set: "smgdiff-synth N"), else None."""
    path = data / MANIFEST
    return json.loads(path.read_text()).get("generator") if path.is_file() else None


def dataset_meta(dataset: WindowDataset) -> dict:
    return {"clips": len(dataset.clips), "frames": sum(clip.frames for clip in dataset.clips), "windows": len(dataset),
            "players": sorted({clip.player for clip in dataset.clips if clip.player is not None})}


def recorded_pieces(meta: dict) -> list[dict]:
    """The pieces a checkpoint's run was made in (see `train`). A run saved before pieces were
    recorded, or whose record does not end at its step (commit 66f61ee kept the first save's
    piece only), counts as one piece of its whole time on its hardware."""
    pieces = meta.get("pieces") or []
    if pieces and pieces[-1].get("to_step") == meta.get("steps"):
        return [dict(piece) for piece in pieces]
    return [{"from_step": 0, "to_step": meta.get("steps"), "seconds": meta.get("wall_seconds"),
             "hardware": meta.get("hardware")}]


def run_meta(settings: TrainSettings, train_set: WindowDataset, val_set: WindowDataset, config_name: str,
             processes: int, learning_rate: float, hardware: str, resumed: dict | None, initial: dict | None) -> dict:
    """The meta a run starts with (each save adds its step, losses and time)."""
    meta = {"data": str(settings.data), "data_generator": manifest_generator(Path(settings.data)),
            "train": dataset_meta(train_set), "validation": dataset_meta(val_set),
            "config_name": config_name, "seed": settings.seed, "batch_size": settings.batch_size,
            "processes": processes, "learning_rate": learning_rate,
            "hardware": hardware, "torch": str(torch.__version__),
            "balance_skills": settings.balance_skills, "kick_weight": settings.kick_weight,
            "schedule_steps": settings.schedule_steps or settings.steps}
    if initial:
        meta["init_from"] = {key: initial["meta"].get(key)
                             for key in ("steps", "wall_seconds", "val_loss", "init_from", "data_generator")}
        meta["init_from"]["path"] = str(settings.init_from)
    elif resumed and "init_from" in resumed["meta"]:
        meta["init_from"] = resumed["meta"]["init_from"]
    return meta


class Pieces:
    """A run resumed after an interruption is made in pieces, perhaps on other machines: each
    piece's steps, time and hardware are kept (a run from before this was recorded: one piece)."""

    def __init__(self, resumed: dict | None, step: int, hardware: str):
        self.previous_seconds = resumed["meta"]["wall_seconds"] if resumed else 0.0
        self.earlier = recorded_pieces(resumed["meta"]) if resumed else []
        self.current = {"from_step": step, "to_step": step, "seconds": 0.0, "hardware": hardware}

    def up_to(self, step: int, seconds: float) -> dict:
        """The meta's time keys once this piece has reached `step` after `seconds`."""
        self.current.update(to_step=step, seconds=seconds)
        return {"wall_seconds": self.previous_seconds + seconds,
                "pieces": [dict(each) for each in self.earlier + [self.current]]}
