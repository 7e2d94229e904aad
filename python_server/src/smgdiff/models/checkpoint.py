"""Checkpoints: one file that is enough to serve a model.

A checkpoint is a torch-saved dict of plain data (loaded with weights_only=True):
  kind            "trajectory", "motion" or "cm" (the CM baseline: a motion denoiser with its
                  own condition, smgdiff.models.cm)
  config          the model config as a dict
  feature_stats   {"mean", "std"} [160] (normalisation of motion features)
  trajectory_stats {"mean", "std"} [4]
  ema             EMA weights (used for inference)
  model           raw weights and optimizer / step / schedule state for --resume (optional)
  meta            data path, seed, steps, losses, timing: what the model card reports
It is written to a temporary file beside the target and renamed, so a crash never leaves half
a checkpoint.
"""
from pathlib import Path

import torch

from ..atomic import atomic_torch_save
from ..motion.stats import FeatureStats
from ..errors import UserError
from ..safe_load import UnreadableFile, load_torch_file
from ..skills import SKILLS
from .motion import MotionConfig, build_motion_denoiser
from .trajectory import TrajectoryConfig, TrajectoryModel

KINDS = ("trajectory", "motion", "cm")


def save_checkpoint(path, payload: dict) -> None:
    if payload.get("kind") not in KINDS:
        raise ValueError(f"checkpoint kind must be one of {KINDS}")
    atomic_torch_save(payload, path)


def load_checkpoint(path, kind: str | None = None) -> dict:
    path = Path(path)
    if not path.is_file():
        raise UserError(f"no checkpoint at {path}; train one with `smgdiff train {kind or 'motion'} "
                        "--data DIR --out DIR` or use the shipped models/demo")
    try:
        payload = load_torch_file(path)
    except UnreadableFile as unreadable:
        raise UserError(f"{path} is not a readable checkpoint: {unreadable.reason}") from None
    if not isinstance(payload, dict) or payload.get("kind") not in KINDS:
        raise UserError(f"{path} is not an SMGDiff checkpoint (no 'kind' of {KINDS})")
    if kind is not None and payload["kind"] != kind:
        raise UserError(f"{path} holds a {payload['kind']} model, but a {kind} model is needed here")
    return payload


def make_payload(kind: str, config: dict, feature_stats: FeatureStats, trajectory_stats: FeatureStats,
                 ema: dict, meta: dict, model: dict | None = None) -> dict:
    """A checkpoint payload of plain data (the layout above); `model` is the resume state."""
    payload = {"kind": kind, "config": config,
               "feature_stats": {"mean": feature_stats.mean.cpu(), "std": feature_stats.std.cpu()},
               "trajectory_stats": {"mean": trajectory_stats.mean.cpu(), "std": trajectory_stats.std.cpu()},
               "ema": ema, "meta": meta}
    if model is not None:
        payload["model"] = model
    return payload


def stats_of(payload: dict, key: str) -> FeatureStats:
    return FeatureStats(payload[key]["mean"], payload[key]["std"])


# Parameters added to a model after checkpoints of it were shipped. Each is initialised so that
# the model computes what it did without it (the motion denoiser's noisy-token skill embedding
# starts at zero; the null skill token is used only where training drops the skill), so a
# checkpoint without them loads with their initial values.
ADDED_LATER = {"motion": ("embed.null_skill", "embed.noisy_skill.weight")}


def load_weights(model: torch.nn.Module, state: dict, kind: str) -> tuple[str, ...]:
    """Load `state` into `model`; parameters in ADDED_LATER[kind] that `state` lacks keep their
    initial values. Returns the names it filled that way; any other mismatch raises."""
    filled = tuple(name for name in ADDED_LATER.get(kind, ()) if name not in state)
    missing, unexpected = model.load_state_dict(state, strict=False)
    wrong = sorted(set(missing) - set(filled)) + sorted(unexpected)
    if wrong:
        raise UserError(f"the checkpoint's {kind} weights do not fit its config: "
                        f"missing or unexpected {', '.join(wrong[:6])}")
    return filled


def model_from_checkpoint(payload: dict, weights: str = "ema") -> torch.nn.Module:
    """The model of a checkpoint, with its EMA (default) or raw weights, in eval mode (a CM
    checkpoint's is a motion denoiser too, its config says which condition it takes)."""
    config = (TrajectoryConfig if payload["kind"] == "trajectory" else MotionConfig)(**payload["config"])
    if config.skills != len(SKILLS):
        # A skill's index is its row in the skill embedding: a model of another skill table
        # would play some skill as another, or fail on the first index it lacks.
        raise UserError(f"the checkpoint's {payload['kind']} model knows {config.skills} skills and the skill "
                        f"table has {len(SKILLS)} ({', '.join(SKILLS)}); train models for this table "
                        "(python_server/docs/extending.md, 'Add a skill')")
    model = TrajectoryModel(config) if payload["kind"] == "trajectory" else build_motion_denoiser(config)
    state = payload["ema"] if weights == "ema" else payload["model"]["weights"]
    load_weights(model, state, payload["kind"])
    return model.eval()
