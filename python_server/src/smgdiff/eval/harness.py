"""The evaluation harness: test conditions, every method run on the same ones, the metrics.

Protocol "true trajectories" (the paper's): a condition is a 130-frame segment of a test
player's clip. Every method starts from its first 10 frames and generates the other 120 (8
generations of which the first 15 frames are played, as the controller plays them) given the
segment's skill and the waypoints of its true trajectory; the trajectory and orientation errors
are against that true trajectory, FID against the segments' own ground truth.

Randomness: every condition has its own generator per sample, seeded from (seed, sample,
condition id), the same for every method, so a condition's result does not depend on the batch it
ran in or on the subset, and methods differ by what they do, not by the noise they drew. The
metrics (FID included) come from sample 0 of every method; a second sample of the stochastic
methods gives diversity.
"""
import math
import random
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from ..bench.latency import summarise
from ..data.soccerx import read_tree
from ..data import splits as data_splits
from ..data.splits import GROUPS, Split
from ..data.windows import PAST
from ..errors import UserError
from ..models.diffusion import ALLOWED_STEPS
from ..models.guidance import GuidanceConfig
from ..models.pipeline import Pipeline
from ..models.rollout import generations_needed
from ..motion.clip import Clip
from ..motion.features import decode_features, encode_clip
from ..motion.layout import Slices
from ..motion.trajectory import trajectory_from_features
from ..progress import Progress
from ..skeleton import Skeleton
from ..skills import SKILL_INDEX, SKILLS
from . import metrics
from .features import Evaluator, evaluator_input
from .methods import KEEP, Method, comparison_methods, step_methods
from .motion_matching import MotionDatabase

GENERATIONS = 8
SEGMENT_FRAMES = PAST + GENERATIONS * KEEP   # 130: 10 given + 120 generated
WINDOW_STRIDE = 15                            # frames between the evaluator windows of a segment
# All 144 segments of the built-in test players: the default `smgdiff eval` took 4 minutes on the
# 2-core development machine with other jobs on both cores (README, Evaluation); 15 is the limit.
DEFAULT_SUBSET = 144
DIVERSITY_SAMPLES = 2
TIMING_REPEATS = 20
TIMING_WARMUP = 3


@dataclass
class Conditions:
    """Test cases: ground-truth world features, skill and body of each."""

    features: torch.Tensor        # [N, F, 160] world
    skill: torch.Tensor           # [N]
    skeleton: Skeleton            # offsets [N, 24, 3]: each case's own body
    names: list[str]              # "<clip>@<first frame>"
    ids: list[int]                # stable numbers (seeds), whatever subset or batch
    # [N, 3] world ball centre at the last given frame (the clip's own): the features hold no
    # position for a ball beyond the control radius, and a rollout plays it from there
    ball: torch.Tensor | None = None

    def __len__(self) -> int:
        return len(self.names)

    @property
    def frames(self) -> int:
        return self.features.shape[1]

    @property
    def trajectory(self) -> torch.Tensor:
        return trajectory_from_features(self.features)

    def part(self, index: slice) -> "Conditions":
        return Conditions(self.features[index], self.skill[index], Skeleton(self.skeleton.offsets[index]),
                          self.names[index], self.ids[index], None if self.ball is None else self.ball[index])


def stratified_subset(skills: list[int], count: int, seed: int) -> list[int]:
    """`count` indices drawn round-robin over the skills (seeded order within each), so a small
    subset still has every skill; sorted."""
    by_skill: dict[int, list[int]] = {}
    for index, skill in enumerate(skills):
        by_skill.setdefault(skill, []).append(index)
    rng = random.Random(seed)
    for indices in by_skill.values():
        rng.shuffle(indices)
    chosen, queues = [], [by_skill[skill] for skill in sorted(by_skill)]
    while len(chosen) < count and any(queues):
        for queue in queues:
            if queue and len(chosen) < count:
                chosen.append(queue.pop())
    return sorted(chosen)


def segment_conditions(clips: list[Clip], frames: int = SEGMENT_FRAMES, subset: int | None = None,
                       seed: int = 0) -> Conditions:
    """Non-overlapping `frames`-frame segments of the clips (a clip's tail shorter than that is
    left out), all or a stratified `subset` of them."""
    segments = [(clip, start) for clip in clips for start in range(0, clip.frames - frames + 1, frames)]
    if not segments:
        raise UserError(f"no clip has {frames} frames; the evaluation needs clips of at least {frames} frames")
    ids = list(range(len(segments)))
    if subset is not None:
        ids = stratified_subset([SKILL_INDEX[clip.skill] for clip, _ in segments], subset, seed)
    encoded = {}
    chosen = [segments[i] for i in ids]
    for clip, _ in chosen:
        if clip.name not in encoded:
            encoded[clip.name] = encode_clip(clip)
    return Conditions(torch.stack([encoded[clip.name][start:start + frames] for clip, start in chosen]),
                      torch.tensor([SKILL_INDEX[clip.skill] for clip, _ in chosen]),
                      Skeleton(torch.stack([clip.skeleton.offsets for clip, _ in chosen])),
                      [f"{clip.name}@{start}" for clip, start in chosen], ids,
                      torch.stack([clip.ball_position[start + PAST - 1] for clip, start in chosen]).float())


def item_generators(seed: int, sample: int, ids: list[int]) -> list[torch.Generator]:
    """One generator per condition, seeded from (seed, sample, condition id)."""
    return [torch.Generator().manual_seed(int(np.random.SeedSequence([seed, sample, i]).generate_state(1)[0]))
            for i in ids]


@dataclass
class WindowSet:
    """Evaluator features and predictions of windows, with the skill each was made for."""

    features: torch.Tensor    # [W, D]
    logits: torch.Tensor      # [W, skills]
    skill: torch.Tensor       # [W]


def window_starts(frames: int, window: int, given: int = PAST, stride: int = WINDOW_STRIDE) -> list[int]:
    """First frames of the evaluator windows over the generated frames (from `given` on)."""
    return list(range(given, frames - window + 1, stride))


def embed_windows(evaluator: Evaluator, motion: torch.Tensor, conditions: Conditions, given: int = PAST) -> WindowSet:
    """Every window of every case of `motion` [N, F, 160] after its `given` frames, in case-major
    order (so row i of two samples of the same conditions is the same window)."""
    starts = torch.tensor(window_starts(motion.shape[1], evaluator.window, given))
    if len(starts) == 0:
        raise UserError(f"segments of {motion.shape[1]} frames hold no {evaluator.window}-frame window "
                        f"after the {given} given frames")
    windows = motion[:, starts[:, None] + torch.arange(evaluator.window)]
    features, logits = evaluator.embed(evaluator_input(windows, conditions.skeleton).flatten(0, 1))
    return WindowSet(features, logits, conditions.skill.repeat_interleave(len(starts)))


def score(motion: torch.Tensor, conditions: Conditions, evaluator: Evaluator, reference: WindowSet,
          wished: torch.Tensor, other_sample: torch.Tensor | None = None, given: int = PAST) -> dict:
    """Every metric of `motion` [N, F, 160] made for `conditions`, on the frames after the `given`
    ones: FID (mean over skills) and per skill against `reference` windows, diversity against
    `other_sample` (0 without one), and the motion, trajectory (against `wished` [N, F, 4]) and
    contact metrics."""
    decoded = decode_features(motion[:, given:], conditions.skeleton)
    joints, ball, known = decoded.joints, decoded.ball, decoded.ball_known
    trajectory, target = trajectory_from_features(motion)[:, given:], wished[:, given:]
    windows = embed_windows(evaluator, motion, conditions, given)
    per_skill = metrics.fid_per_skill(windows.features, windows.skill, reference.features, reference.skill)
    contact_error, contact_events = metrics.contact_error(joints, ball, known)
    pair = embed_windows(evaluator, other_sample, conditions, given).features if other_sample is not None else None
    return {
        "fid": sum(per_skill.values()) / len(per_skill) if per_skill else math.nan,
        "fid_per_skill": {SKILLS[skill]: value for skill, value in per_skill.items()},
        "foot_slide": metrics.foot_slide(joints),
        "acceleration": metrics.acceleration(joints),
        "diversity": metrics.diversity(windows.features, pair) if pair is not None else 0.0,
        "trajectory_error": metrics.trajectory_error(trajectory, target),
        "orientation_error": metrics.orientation_error(trajectory, target),
        "root_error": metrics.root_position_error(trajectory, target),
        "skill_accuracy": metrics.skill_accuracy(windows.logits, windows.skill),
        "skill_accuracy_per_skill": {SKILLS[s]: value for s, value in
                                     metrics.per_skill(windows.logits, windows.skill, metrics.skill_accuracy).items()},
        "foot_slide_per_skill": {SKILLS[s]: value for s, value in
                                 metrics.per_skill(joints, conditions.skill, lambda j, _: metrics.foot_slide(j)).items()},
        "contact_error": contact_error,
        "contact_events": contact_events,
        "ball_touch_share": metrics.ball_touch_share(joints, ball, known),
        "foot_penetration": metrics.foot_penetration(joints),
        "ball_penetration": metrics.ball_penetration(ball, known),
        "ball_acceleration": metrics.ball_acceleration(ball, known),
        "strike_speed_jump": metrics.strike_speed_jump(motion[conditions.skill == SKILL_INDEX["shoot"], given:,
                                                              Slices.BALL_VEL]),
    }


def cost_of(method: Method) -> int:
    """Relative cost of one generation, for the progress bar's estimate: the denoising steps,
    plus the condition encoding and trajectory that every generation pays."""
    return (method.steps or 0) + 2


@dataclass
class Run:
    """One method's samples on all conditions."""

    samples: list[torch.Tensor]          # [N, F, 160] world, one per sample
    seconds: float                       # wall time of all of them


def run_method(method: Method, conditions: Conditions, samples: int, seed: int, batch: int,
               bar: Progress | None = None) -> Run:
    started, outputs = time.perf_counter(), []
    for sample in range(samples):
        parts = []
        for first in range(0, len(conditions), batch):
            part = conditions.part(slice(first, first + batch))
            parts.append(method.generate(part.features[:, :PAST], part.trajectory, part.skill, conditions.frames,
                                         item_generators(seed, sample, part.ids), part.skeleton, part.ball))
            if bar:
                bar.update(cost_of(method), note=f"{method.name}, sample {sample + 1}")
        outputs.append(torch.cat(parts))
    return Run(outputs, time.perf_counter() - started)


def generation_latencies(methods: list[Method], conditions: Conditions, seed: int, repeats: int = TIMING_REPEATS,
                         warmup: int = TIMING_WARMUP) -> dict[str, dict]:
    """{method name: wall time in ms of one generation for one player (batch 1, the first
    condition): p50, p99, max and mean over `repeats` runs after `warmup`}. Each repeat times
    every method once in turn, so a change in the machine's load falls on all of them alike."""
    one = conditions.part(slice(0, 1))
    start, trajectory = one.features[:, :PAST], one.trajectory

    def generate(method: Method) -> float:
        began = time.perf_counter()
        method.generate(start, trajectory, one.skill, PAST + KEEP, item_generators(seed, 0, one.ids))
        return 1000 * (time.perf_counter() - began)

    for method in methods:
        for _ in range(warmup):
            generate(method)
    times = {method.name: [] for method in methods}
    for _ in range(repeats):
        for method in methods:
            times[method.name].append(generate(method))
    return {name: summarise(values) for name, values in times.items()}


@dataclass
class EvalSettings:
    model: Path
    data: Path
    evaluator: Path = Path("models/eval")
    split: str = "test"
    subset: int | None = DEFAULT_SUBSET      # None: every segment
    seed: int = 0
    batch: int = 36                           # conditions per model call
    steps: tuple[int, ...] = ALLOWED_STEPS    # rows of the runtime table
    segment_frames: int = SEGMENT_FRAMES
    timing_repeats: int = TIMING_REPEATS
    guidance: GuidanceConfig = field(default_factory=GuidanceConfig)
    skill_guidance: dict = field(default_factory=dict)   # Pipeline keywords (skill_guidance=2.0, ...); {}: the model's own
    progress: bool = True


def load_split(settings: EvalSettings) -> Split:
    """The dataset's clips in train, validation and test groups, split as for training."""
    if settings.split not in GROUPS:
        raise UserError(f"--split must be one of {', '.join(GROUPS)}, got {settings.split!r}")
    if settings.subset is not None and settings.subset < 2:
        raise UserError(f"--subset must be at least 2 (FID needs two windows a skill), got {settings.subset}")
    report = read_tree(settings.data, progress=settings.progress)
    if not report.clips:
        raise UserError(f"no usable clips in {settings.data}; `smgdiff data check {settings.data}` says why")
    return data_splits.load_split(Path(settings.data), report.clips)


def load_conditions(settings: EvalSettings) -> Conditions:
    """The conditions of the chosen split's players."""
    return segment_conditions(load_split(settings).group(settings.split), settings.segment_frames,
                              settings.subset, settings.seed)


def run_and_score(method: Method, samples: int, conditions: Conditions, evaluator: Evaluator, reference: WindowSet,
                  settings: "EvalSettings", bar: Progress | None) -> dict:
    """Generate `samples` samples of every condition and score the first (diversity from the second)."""
    run = run_method(method, conditions, samples, settings.seed, settings.batch, bar)
    result = score(run.samples[0], conditions, evaluator, reference, conditions.trajectory,
                   run.samples[1] if samples > 1 else None)
    generations = samples * len(conditions) * generations_needed(conditions.frames, KEEP)
    result["batched_ms_per_generation"] = 1000 * run.seconds / generations
    return result


@dataclass
class Setup:
    """What both protocols use, loaded once: the models, the evaluator, the split, the methods."""

    pipeline: Pipeline
    evaluator: Evaluator
    split: Split
    methods: list[Method]        # the comparison (SMGDiff first)
    step_methods: list[Method]   # SMGDiff at the other step counts of settings.steps


def prepare(settings: EvalSettings) -> Setup:
    unknown = [steps for steps in settings.steps if steps not in ALLOWED_STEPS]
    if unknown:
        raise UserError(f"diffusion steps must be among {ALLOWED_STEPS}, got {unknown}")
    pipeline = Pipeline.load(settings.model, **settings.skill_guidance)
    evaluator = Evaluator.load(settings.evaluator)
    split = load_split(settings)
    if settings.progress:
        print(f"building the motion matching database from {len(split.train)} training clips")
    trained_steps = pipeline.denoiser.config.steps
    return Setup(pipeline, evaluator, split,
                 comparison_methods(pipeline, MotionDatabase(split.train), settings.guidance),
                 step_methods(pipeline, tuple(s for s in settings.steps if s != trained_steps), settings.guidance))


def evaluate_true_trajectories(settings: EvalSettings, setup: Setup) -> dict:
    """The paper's protocol on every method; returns the results (what eval.json holds, less the
    machine): per-method metrics, the ground truth's own figures, the runtime table."""
    started = time.monotonic()
    evaluator, methods, extra_steps = setup.evaluator, setup.methods, setup.step_methods
    conditions = segment_conditions(setup.split.group(settings.split), settings.segment_frames, settings.subset,
                                    settings.seed)
    if settings.progress:
        print(f"{len(conditions)} conditions of {conditions.frames} frames of the {settings.split} players")
    smgdiff, trained_steps = methods[0], setup.pipeline.denoiser.config.steps
    samples = {method.name: DIVERSITY_SAMPLES if method.stochastic else 1 for method in methods}
    work = sum(samples[m.name] * cost_of(m) for m in methods) + sum(cost_of(m) for m in extra_steps)
    bar = Progress(math.ceil(len(conditions) / settings.batch) * work, "evaluating") if settings.progress else None
    reference = embed_windows(evaluator, conditions.features, conditions)
    results = {m.name: run_and_score(m, samples[m.name], conditions, evaluator, reference, settings, bar) for m in methods}
    step_fids = {m.steps: run_and_score(m, 1, conditions, evaluator, reference, settings, bar)["fid"] for m in extra_steps}
    if bar:
        bar.close()
        print(f"timing one generation of each method, {settings.timing_repeats} times")
    latencies = generation_latencies(methods + extra_steps, conditions, settings.seed, settings.timing_repeats)
    for method in methods:
        results[method.name].update(latency_p50_ms=latencies[method.name]["p50"],
                                    latency_p99_ms=latencies[method.name]["p99"])
    if trained_steps in settings.steps:
        step_fids[trained_steps] = results[smgdiff.name]["fid"]
    step_latency = {m.steps: latencies[m.name] for m in extra_steps} | {trained_steps: latencies[smgdiff.name]}
    runtime = [{"steps": steps, "fid": step_fids[steps], "p50_ms": step_latency[steps]["p50"],
                "p99_ms": step_latency[steps]["p99"]} for steps in sorted(step_fids)]
    return {
        "protocol": "true_trajectories",
        "conditions": {"count": len(conditions), "frames": conditions.frames, "given_frames": PAST,
                       "generations": generations_needed(conditions.frames, KEEP), "frames_per_generation": KEEP,
                       "per_skill": {SKILLS[s]: int((conditions.skill == s).sum()) for s in range(len(SKILLS))},
                       "names": conditions.names},
        "methods": results, "runtime": runtime, "guidance": settings.guidance.to_dict(),
        "skill_guidance": setup.pipeline.describe_skill_guidance(),
        "ground_truth": score(conditions.features, conditions, evaluator, reference, conditions.trajectory),
        "wall_seconds": time.monotonic() - started,
    }
