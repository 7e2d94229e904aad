"""How the evaluator reads one rolled-out clip and its ground truth: the share of its windows it
takes for each skill, with the clip's foot slide and how often the ball sits on a foot.

`smgdiff sample` prints this under every GIF it writes, so whether a sample looks like its skill
is a number beside the picture, measured the way the evaluation measures it (the same windows,
stride and classifier), and the truth's line says how well the classifier reads that clip at all.
"""
from dataclasses import dataclass

import torch

from ..motion import contact
from ..motion.window import PAST
from ..motion.features import decode_features
from ..skeleton import Skeleton
from ..skills import SKILLS
from . import metrics
from .features import Evaluator, evaluator_input
from .harness import window_starts


@dataclass
class Reading:
    """The evaluator's reading of one clip's frames after the given ones."""

    windows: int                   # evaluator windows read
    shares: dict[str, float]       # skill -> share (0..1) of the windows read as that skill
    foot_slide: float              # smgdiff.motion.contact.foot_slide (dimensionless; NaN if the root never moves)
    foot_on_ball: float            # metrics.ball_touch_share (0..1; NaN with no ball under control)

    def share(self, skill: str) -> float:
        return self.shares.get(skill, 0.0)


def read_clip(evaluator: Evaluator, features: torch.Tensor, skeleton: Skeleton, given: int = PAST) -> Reading:
    """The reading of world features [F, 160] of one clip played by the body `skeleton`, on the
    frames after the `given` ones (the evaluation's windows: `evaluator.window` frames every
    harness.WINDOW_STRIDE). ValueError when they hold no window."""
    starts = window_starts(features.shape[0], evaluator.window, given)
    if not starts:
        raise ValueError(f"{features.shape[0]} frames hold no {evaluator.window}-frame window after the first {given}")
    windows = torch.stack([features[start:start + evaluator.window] for start in starts])
    _, logits = evaluator.embed(evaluator_input(windows, skeleton))
    read_as = torch.bincount(logits.argmax(-1), minlength=len(SKILLS)).float() / len(starts)
    decoded = decode_features(features[None, given:], skeleton)
    return Reading(len(starts), {skill: float(read_as[i]) for i, skill in enumerate(SKILLS)},
                   contact.foot_slide(decoded.joints),
                   metrics.ball_touch_share(decoded.joints, decoded.ball, decoded.ball_known))


def _percent(value: float) -> str:
    return "—" if value != value else f"{100 * value:.0f}%"


def _runner_up(reading: Reading, skill: str) -> str:
    others = {name: share for name, share in reading.shares.items() if name != skill and share > 0}
    if not others:
        return "—"
    name = max(others, key=others.get)
    return f"{name} {_percent(others[name])}"


def format_readings(readings: dict[str, Reading], skill: str) -> str:
    """A small table: one row per reading (e.g. generated, ground truth) of a `skill` clip."""
    label = max(len(name) for name in readings)
    read_as = f"read as {skill}"
    rows = [f"{'':{label}s}  {read_as}  most read otherwise  foot slide  foot on ball"]
    rows += [f"{name:{label}s}  {_percent(r.share(skill)):>{len(read_as)}s}  {_runner_up(r, skill):>19s}  "
             f"{r.foot_slide:10.4f}  {_percent(r.foot_on_ball):>12s}" for name, r in readings.items()]
    return "\n".join(rows)
