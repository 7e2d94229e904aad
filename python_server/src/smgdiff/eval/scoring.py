"""Scores with intervals: every metric per item (a test segment, or a window of the recorded
inputs), then its mean over the items with a 95% bootstrap interval, and each method's paired
difference from SMGDiff under the same resamples (smgdiff.eval.intervals).

An item's figure is the metric of smgdiff.eval.metrics (or smgdiff.motion.ball_checks) computed on
that item alone, so a table's figure is the mean over items of the per-item figures: each
segment counts once (segments have the same length, so for per-frame measures this is the
pooled mean up to the frames a measure skips). FID is the exception: it is a statistic of all
the windows together (smgdiff.eval.fid), resampled by item as well.
"""
import math
from dataclasses import dataclass

import torch

from ..motion import contact
from ..motion.features import decode_features
from ..motion.layout import Slices
from ..motion.trajectory import trajectory_from_features
from ..skeleton import Skeleton
from ..skills import SKILL_INDEX, SKILLS
from ..motion import ball_checks
from . import fid as fid_metric, metrics
from .intervals import mean_interval, paired_difference, percentile_interval, resamples, separable

GROUND_TRUTH = "Ground truth"
# Resamples of the bootstrap; the same seed for every method, so the comparisons are paired.
RESAMPLES = 1000
BOOTSTRAP_SEED = 0


@dataclass
class WindowSet:
    """Evaluator features and predictions of windows, with the skill each was made for and the
    item it belongs to."""

    features: torch.Tensor    # [W, D]
    logits: torch.Tensor      # [W, skills]
    skill: torch.Tensor       # [W]
    item: torch.Tensor        # [W] index of the item (segment) the window was cut from


@dataclass
class ItemScores:
    """One method's (or the ground truth's) figures per item, and its windows for FID."""

    values: dict[str, torch.Tensor]       # metric -> [N] float64, NaN where an item has nothing to measure
    skill: torch.Tensor                   # [N] skill of each item
    windows: WindowSet
    counts: dict[str, int]                # totals that are counts, not means (contact events, ...)


def per_item(measure, *tensors: torch.Tensor) -> torch.Tensor:
    """[N] float64: `measure` (a metric pooled over whatever it is given) on each item alone."""
    return torch.tensor([float(measure(*(tensor[i:i + 1] for tensor in tensors))) for i in range(len(tensors[0]))],
                        dtype=torch.float64)


def per_item_windows(measure, windows: WindowSet, items: int, *tensors: torch.Tensor) -> torch.Tensor:
    """[N] float64: `measure` (a metric over windows) on each item's windows alone; `tensors` are
    per-window ([W, ...]), NaN for an item without windows."""
    return torch.tensor([float(measure(*(tensor[windows.item == i] for tensor in tensors))) if bool((windows.item == i).any())
                         else math.nan for i in range(items)], dtype=torch.float64)


def physics_path(motion: torch.Tensor, skeleton: Skeleton, ball_path: torch.Tensor | None, given: int = 10):
    """(joints [N, F', 24, 3], ball [N, F', 3], known [N, F'], float64) the ball checks
    (smgdiff.motion.ball_checks) read of `motion` [N, F, 160]: from the last given frame on (the
    first generated frame's change of velocity needs the frame before it), the ball `ball_path`
    (NaN where not known; None: the features' ball, known only within the control radius)."""
    first = max(given - 1, 0)
    path = decode_features(motion[:, first:], skeleton)
    ball = (ball_path[:, first:] if ball_path is not None else path.ball).double()
    known = torch.isfinite(ball).all(dim=-1)
    return path.joints.double(), torch.nan_to_num(ball), known


def dribble_figures(skill: torch.Tensor, joints: torch.Tensor, ball: torch.Tensor, known: torch.Tensor) -> dict:
    """{"dribble_lead", "dribble_lead_at_touch"}: ball_checks.dribble_lead of the items [N] played
    as a dribble (`skill` [N]), NaN for the others."""
    lead = ball_checks.dribble_lead(joints, ball, known)
    dribbles = skill == SKILL_INDEX["dribble"]
    return {f"dribble_{name}": torch.where(dribbles, value, torch.full_like(value, math.nan))
            for name, value in (("lead", lead["lead"]), ("lead_at_touch", lead["at_touch"]))}


def score_items(motion: torch.Tensor, skill: torch.Tensor, skeleton: Skeleton, windows: WindowSet,
                wished: torch.Tensor, ball_path: torch.Tensor | None, other_windows: torch.Tensor | None = None,
                given: int = 10) -> ItemScores:
    """Every per-item metric of `motion` [N, F, 160] on its frames after the `given` ones.

    skill [N]; skeleton: the bodies ([N, 24, 3] offsets or the default); windows: the evaluator's
    windows of `motion`; wished [N, F, 4]: the trajectory asked for; ball_path [N, F, 3]: the
    ball's world centre on every frame, NaN where not known (None: the features' ball, known
    only within the control radius); other_windows [W, D]: the features of a second sample's same
    windows (diversity; None: 0)."""
    items = len(motion)
    decoded = decode_features(motion[:, given:], skeleton)
    joints, ball, known = decoded.joints, decoded.ball, decoded.ball_known
    trajectory = trajectory_from_features(motion)[:, given:]
    target = wished[:, given:]
    path_joints, path_ball, path_known = physics_path(motion, skeleton, ball_path, given)
    ghost, checked = ball_checks.ghost_touches(path_joints, path_ball, path_known)
    flight = ball_checks.free_flight_deviation(path_joints, path_ball, path_known)
    strikes = ball_checks.strike_figures(path_joints, path_ball, path_known)
    shots = skill == SKILL_INDEX["shoot"]
    strike_jump = per_item(metrics.strike_speed_jump, motion[:, given:, Slices.BALL_VEL])
    contacts = [contact.contact_error(joints[i:i + 1], ball[i:i + 1], known[i:i + 1]) for i in range(items)]
    values = {
        "camdm_foot_slide": metrics.camdm_foot_slide_per_clip(joints),
        "foot_slide": per_item(contact.foot_slide, joints),
        "acceleration": per_item(metrics.acceleration, joints),
        "diversity": (per_item_windows(metrics.diversity, windows, items, windows.features, other_windows)
                      if other_windows is not None else torch.zeros(items, dtype=torch.float64)),
        "trajectory_error": per_item(metrics.trajectory_error, trajectory, target),
        "orientation_error": per_item(metrics.orientation_error, trajectory, target),
        "root_error": per_item(metrics.root_position_error, trajectory, target),
        "skill_accuracy": per_item_windows(metrics.skill_accuracy, windows, items, windows.logits, windows.skill),
        "contact_error": torch.tensor([error for error, _ in contacts], dtype=torch.float64),
        "ball_touch_share": per_item(metrics.ball_touch_share, joints, ball, known),
        "foot_penetration": per_item(metrics.foot_penetration, joints),
        "ball_penetration": per_item(metrics.ball_penetration, ball, known),
        "ball_acceleration": per_item(metrics.ball_acceleration, ball, known),
        "strike_speed_jump": torch.where(shots, strike_jump, torch.full_like(strike_jump, math.nan)),
        "ghost_touch_rate": ghost / checked.where(checked > 0, torch.full_like(checked, math.nan)),
        "flight_deviation": flight["max_deviation"],
        "flight_over_2cm": flight["over_2cm"] / flight["stretches"].where(flight["stretches"] > 0,
                                                                         torch.full_like(flight["stretches"], math.nan)),
        "ball_on_foot": ball_checks.ball_on_foot_share(path_joints, path_ball, path_known),
        "touch_distance": ball_checks.touch_distance(path_joints, path_ball, path_known),
        **{f"strike_{name}": torch.where(shots, value.double(), torch.full_like(value.double(), math.nan))
           for name, value in strikes.items()},
        **dribble_figures(skill, path_joints, path_ball, path_known),
    }
    counts = {"contact_events": sum(events for _, events in contacts),
              "ghost_touches": int(ghost.nansum()), "checked_frames": int(checked.nansum()),
              "flight_stretches": int(flight["stretches"].nansum())}
    return ItemScores({name: value.double() for name, value in values.items()}, skill, windows, counts)


# Per-skill tables: these metrics, each over the items of one skill.
PER_SKILL = ("skill_accuracy", "camdm_foot_slide", "ball_on_foot", "ghost_touch_rate")


def summarise(scores: dict[str, ItemScores], reference: WindowSet, space: "fid_metric.FeatureSpace",
              baseline: str, paired_reference: bool = True, seed: int = BOOTSTRAP_SEED,
              count: int = RESAMPLES) -> dict[str, dict]:
    """{name: figures} for every scored row: each metric's mean with its interval, its paired
    difference from `baseline` (the SMGDiff row) and whether that is separable (0 outside the
    interval), FID likewise, and the per-skill figures. The same resamples of the items serve every
    row. With `paired_reference` the reference windows are the items' own ground truth and are
    resampled with them (protocol 1); else the reference stays whole (protocol 2)."""
    indices = resamples(len(next(iter(scores.values())).skill), count, seed)
    real = fid_metric.Windows(space.project(reference.features), reference.skill, reference.item)
    windows = {name: fid_metric.Windows(space.project(row.windows.features), row.windows.skill, row.windows.item)
               for name, row in scores.items()}

    def fid_of(rows: torch.Tensor, name: str) -> torch.Tensor:
        """[R] FID of row `name` on each resample [R, N] of the items."""
        mine = windows[name]
        theirs = fid_metric.item_weights(real, rows) if paired_reference else torch.ones(len(rows), len(real.skill))
        return fid_metric.weighted_fid(mine, fid_metric.item_weights(mine, rows), real, theirs)

    everything = torch.arange(indices.shape[1])[None]
    base_value, base_replicates = float(fid_of(everything, baseline)[0]), fid_of(indices, baseline)
    out = {}
    for name, row in scores.items():
        figures = {}
        for metric, values in row.values.items():
            figure = mean_interval(values, indices).to_dict()
            if name != baseline:
                difference = paired_difference(values, scores[baseline].values[metric], indices)
                figure["vs_baseline"] = {**difference.to_dict(), "separable": separable(difference)}
            figures[metric] = figure
        value, replicates = float(fid_of(everything, name)[0]), fid_of(indices, name)
        figures["fid"] = percentile_interval(value, replicates).to_dict()
        if name != baseline:
            difference = percentile_interval(value - base_value, replicates - base_replicates)
            figures["fid"]["vs_baseline"] = {**difference.to_dict(), "separable": separable(difference)}
        per_skill_fid = fid_metric.fid_per_skill(windows[name].features, row.windows.skill, real.features, real.skill)
        out[name] = {"figures": figures, "counts": row.counts, "per_skill": per_skill_figures(row, seed, count),
                     "fid_per_skill": {SKILLS[skill]: value for skill, value in per_skill_fid.items()}}
    return out


def per_skill_figures(row: ItemScores, seed: int, count: int) -> dict[str, dict[str, dict]]:
    """{metric: {skill: mean with interval over that skill's items}} for the PER_SKILL metrics."""
    figures = {metric: {} for metric in PER_SKILL}
    for index, skill in enumerate(SKILLS):
        mine = row.skill == index
        if int(mine.sum()) == 0:
            continue
        indices = resamples(int(mine.sum()), count, seed)
        for metric in PER_SKILL:
            figures[metric][skill] = mean_interval(row.values[metric][mine], indices).to_dict()
    return figures
