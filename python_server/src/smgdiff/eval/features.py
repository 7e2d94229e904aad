"""The evaluator: a skill classifier over 60-frame windows whose penultimate features FID uses.

As CAMDM measures: a 1D convolution stack over time, then an MLP; the MLP's hidden layer (the
input of the last linear layer) is the feature vector. Input per frame: the 24 joint positions
and the ball relative to the root at the window's first frame (on the ground, facing +Z: the
canonical frame), so a window shows how the body moves through space, not where on the pitch
or which way round it happens. The ball is the features' weighted relative ball and w_b, which
fade to 0 as the ball leaves the player's reach: a window far from the ball looks the same
whatever the ball does.

A checkpoint (models/eval/evaluator.pt) is a dict of plain data loaded with weights_only:
kind "evaluator", config, weights (input normalisation included) and meta (training figures).
"""
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
from torch import nn

from ..atomic import atomic_torch_save
from ..errors import UserError
from ..safe_load import UnreadableFile, load_torch_file
from ..motion.canonical import to_canonical
from ..motion.features import decode_features
from ..motion.layout import Slices
from ..skeleton import NUM_JOINTS, Skeleton
from ..skills import SKILLS

EVALUATOR_FILE = "evaluator.pt"
KIND = "evaluator"
INPUT_CHANNELS = NUM_JOINTS * 3 + 3 + 1   # joint positions, relative ball, w_b


@dataclass
class EvaluatorConfig:
    window: int = 60                       # frames per window (2 s)
    channels: tuple = (64, 96, 128)        # convolution widths; the 2nd and 3rd halve the time
    kernel: int = 5
    feature_dim: int = 128                 # penultimate features (FID, diversity)
    skills: int = len(SKILLS)
    dropout: float = 0.2

    def to_dict(self) -> dict:
        return {**asdict(self), "channels": list(self.channels)}


def evaluator_input(features: torch.Tensor, skeleton: Skeleton) -> torch.Tensor:
    """World features [..., T, 160] of windows -> evaluator input [..., T, INPUT_CHANNELS]: joint
    positions (FK on `skeleton`), relative ball and w_b, in the canonical frame of frame 0."""
    canonical, _ = to_canonical(features, 0)
    joints = decode_features(canonical, skeleton).joints
    return torch.cat([joints.flatten(-2), canonical[..., Slices.BALL_REL], canonical[..., Slices.BALL_WEIGHT]], dim=-1)


class SkillClassifier(nn.Module):
    def __init__(self, config: EvaluatorConfig):
        super().__init__()
        self.config = config
        layers, width = [], INPUT_CHANNELS
        for index, channels in enumerate(config.channels):
            layers += [nn.Conv1d(width, channels, config.kernel, stride=1 if index == 0 else 2,
                                 padding=config.kernel // 2), nn.ReLU()]
            width = channels
        self.convolutions = nn.Sequential(*layers)
        self.hidden = nn.Sequential(nn.Linear(width, config.feature_dim), nn.ReLU())
        self.classify = nn.Sequential(nn.Dropout(config.dropout), nn.Linear(config.feature_dim, config.skills))
        # Input normalisation travels with the weights (set from the training windows).
        self.register_buffer("input_mean", torch.zeros(INPUT_CHANNELS))
        self.register_buffer("input_std", torch.ones(INPUT_CHANNELS))

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """Evaluator input [B, T, C] -> penultimate features [B, feature_dim]."""
        x = ((x - self.input_mean) / self.input_std).transpose(1, 2)
        # Averaging over time after the convolutions: a skill is what happens, wherever in the window.
        return self.hidden(self.convolutions(x).mean(dim=-1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Evaluator input [B, T, C] -> skill logits [B, skills]."""
        return self.classify(self.features(x))


def save_evaluator(path, model: SkillClassifier, meta: dict) -> None:
    atomic_torch_save({"kind": KIND, "config": model.config.to_dict(), "weights": model.state_dict(),
                       "meta": meta}, path)


class Evaluator:
    """A trained classifier, ready to embed windows of any motion."""

    def __init__(self, model: SkillClassifier, meta: dict | None = None):
        self.model, self.meta = model.eval(), meta or {}

    @staticmethod
    def load(folder) -> "Evaluator":
        path = Path(folder) / EVALUATOR_FILE
        if not path.is_file():
            raise UserError(f"no evaluator at {path}; train one with `smgdiff train evaluator --data DIR "
                            f"--out {folder}` or use the shipped models/eval")
        try:
            payload = load_torch_file(path)
        except UnreadableFile as unreadable:
            raise UserError(f"{path} is not a readable evaluator: {unreadable.reason}") from None
        if not isinstance(payload, dict) or payload.get("kind") != KIND:
            raise UserError(f"{path} is not an evaluator checkpoint (no kind '{KIND}')")
        config = EvaluatorConfig(**{**payload["config"], "channels": tuple(payload["config"]["channels"])})
        model = SkillClassifier(config)
        model.load_state_dict(payload["weights"])
        return Evaluator(model, payload["meta"])

    @property
    def window(self) -> int:
        return self.model.config.window

    @torch.no_grad()
    def embed(self, inputs: torch.Tensor, batch: int = 512) -> tuple[torch.Tensor, torch.Tensor]:
        """Evaluator inputs [N, T, C] -> (features [N, feature_dim], logits [N, skills])."""
        features = torch.cat([self.model.features(inputs[i:i + batch]) for i in range(0, len(inputs), batch)])
        return features, self.model.classify(features)
