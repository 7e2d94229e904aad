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

from ..timing import summarise
from ..data.soccerx import read_tree
from ..data import splits as data_splits
from ..data.splits import GROUPS, Split
from ..motion.window import PAST
from ..errors import UserError
from ..models.cm import CM_FILE, load_cm
from ..models.diffusion import ALLOWED_STEPS
from ..models.guidance import GuidanceConfig
from ..models.pipeline import MOTION_FILE, TRAJECTORY_FILE, Pipeline, SkillGuidance
from ..models.rollout import generations_needed
from ..motion.clip import Clip
from ..motion.features import encode_clip
from ..motion.trajectory import trajectory_from_features
from ..progress import Progress
from ..skeleton import Skeleton
from ..skills import SKILL_INDEX, SKILLS
from .features import Evaluator, evaluator_input
from .fid import DEFAULT_DIMENSION as FID_DIMENSIONS
from .fid import FeatureSpace, Windows, fit_feature_space, floors
from .methods import KEEP, Method, comparison_methods, sampling_view, step_methods
from .motion_matching import MotionDatabase
from .scoring import GROUND_TRUTH, ItemScores, WindowSet, score_items
from .scoring import summarise as summarise_rows
from .training import TEST_STRIDE, clip_windows

DEFAULT_CM = Path("models/cm")
GENERATIONS = 8
SEGMENT_FRAMES = PAST + GENERATIONS * KEEP   # 130: 10 given + 120 generated
WINDOW_STRIDE = 15                            # frames between the evaluator windows of a segment
# Every segment of the evaluated players (the built-in set's test players hold 256); a smaller
# stratified subset is for quick looks, its intervals are wider.
DEFAULT_SUBSET = None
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
    # [N, F, 3] the clip's ball centre on every frame: the features hold no position for a ball
    # beyond the control radius (the ground truth's, for the physics checks)
    ball_path: torch.Tensor | None = None

    def __len__(self) -> int:
        return len(self.names)

    @property
    def frames(self) -> int:
        return self.features.shape[1]

    @property
    def ball(self) -> torch.Tensor | None:
        """[N, 3] the ball's world centre at the last given frame, where a rollout plays it from."""
        return None if self.ball_path is None else self.ball_path[:, PAST - 1]

    @property
    def trajectory(self) -> torch.Tensor:
        return trajectory_from_features(self.features)

    def part(self, index: slice) -> "Conditions":
        return Conditions(self.features[index], self.skill[index], Skeleton(self.skeleton.offsets[index]),
                          self.names[index], self.ids[index],
                          None if self.ball_path is None else self.ball_path[index])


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
                      torch.stack([clip.ball_position[start:start + frames] for clip, start in chosen]).float())


def item_generators(seed: int, sample: int, ids: list[int]) -> list[torch.Generator]:
    """One generator per condition, seeded from (seed, sample, condition id)."""
    return [torch.Generator().manual_seed(int(np.random.SeedSequence([seed, sample, i]).generate_state(1)[0]))
            for i in ids]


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
    return WindowSet(features, logits, conditions.skill.repeat_interleave(len(starts)),
                     torch.arange(len(motion)).repeat_interleave(len(starts)))


def score(motion: torch.Tensor, conditions: Conditions, evaluator: Evaluator, wished: torch.Tensor,
          ball_path: torch.Tensor | None = None, other_sample: torch.Tensor | None = None,
          given: int = PAST) -> ItemScores:
    """Every per-item metric (smgdiff.eval.scoring) of `motion` [N, F, 160] made for
    `conditions`, on the frames after the `given` ones; diversity against `other_sample` (0
    without one), trajectories against `wished` [N, F, 4], the physics checks on `ball_path`
    [N, F, 3] (None: the features' ball)."""
    windows = embed_windows(evaluator, motion, conditions, given)
    other = embed_windows(evaluator, other_sample, conditions, given).features if other_sample is not None else None
    return score_items(motion, conditions.skill, conditions.skeleton, windows, wished, ball_path, other, given)


def cost_of(method: Method) -> int:
    """Relative cost of one generation, for the progress bar's estimate: the denoising steps,
    plus the condition encoding and trajectory that every generation pays."""
    return (method.steps or 0) + 2


@dataclass
class Run:
    """One method's samples on all conditions."""

    samples: list[torch.Tensor]          # [N, F, 160] world, one per sample
    ball_paths: list[torch.Tensor]       # [N, F, 3] the ball's world centre, one per sample
    seconds: float                       # wall time of all of them


def run_method(method: Method, conditions: Conditions, samples: int, seed: int, batch: int,
               bar: Progress | None = None) -> Run:
    started, outputs, paths = time.perf_counter(), [], []
    for sample in range(samples):
        parts = []
        for first in range(0, len(conditions), batch):
            part = conditions.part(slice(first, first + batch))
            parts.append(method.generate(part.features[:, :PAST], part.trajectory, part.skill, conditions.frames,
                                         item_generators(seed, sample, part.ids), part.skeleton, part.ball))
            if bar:
                bar.update(cost_of(method), note=f"{method.name}, sample {sample + 1}")
        outputs.append(torch.cat([motion for motion, _ in parts]))
        paths.append(torch.cat([path for _, path in parts]))
    return Run(outputs, paths, time.perf_counter() - started)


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
    skill_guidance: SkillGuidance = SkillGuidance()   # fields left None: the model's own
    progress: bool = True
    # The trained CM baseline's folder (smgdiff.models.cm); None, or the default folder without
    # one: the CM row stands in with SMGDiff's denoiser
    cm: Path | None = DEFAULT_CM
    # Another model pair's folder, run as the row "SMGDiff (folder)" beside the model's (None: none)
    against: Path | None = None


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


def run_and_score(method: Method, samples: int, conditions: Conditions, evaluator: Evaluator,
                  settings: "EvalSettings", bar: Progress | None) -> tuple[ItemScores, float]:
    """Generate `samples` samples of every condition and score the first (diversity from the
    second); returns the scores and the batched ms per generation."""
    run = run_method(method, conditions, samples, settings.seed, settings.batch, bar)
    scores = score(run.samples[0], conditions, evaluator, conditions.trajectory, run.ball_paths[0],
                   run.samples[1] if samples > 1 else None)
    generations = samples * len(conditions) * generations_needed(conditions.frames, KEEP)
    return scores, 1000 * run.seconds / generations


@dataclass
class Setup:
    """What both protocols use, loaded once: the models, the evaluator and its fixed feature
    space for FID, the split, the methods."""

    pipeline: Pipeline
    evaluator: Evaluator
    split: Split
    methods: list[Method]        # the comparison (SMGDiff first)
    step_methods: list[Method]   # SMGDiff at the other step counts of settings.steps
    space: FeatureSpace          # fitted on the training players' real windows
    train_windows: WindowSet     # the training players' real windows (the train-vs-test FID floor)


def clip_window_set(evaluator: Evaluator, clips: list[Clip]) -> WindowSet:
    """The evaluator's windows of real clips (one every TEST_STRIDE frames), each clip its own
    item: the training players' for FID's floor, the evaluated players' for protocol 2's reference."""
    inputs, skills, items = clip_windows(clips, evaluator.window, TEST_STRIDE, with_clip_index=True)
    features, logits = evaluator.embed(inputs)
    return WindowSet(features, logits, skills, items)


def load_baseline_cm(settings: EvalSettings):
    """The trained CM baseline of settings.cm; None (the stand-in row) when none is asked for, or
    when the default folder holds none (said on stdout): another folder must hold one."""
    if settings.cm is None:
        return None
    if Path(settings.cm) == DEFAULT_CM and not (DEFAULT_CM / CM_FILE).is_file():
        if settings.progress:
            print(f"no trained CM baseline in {DEFAULT_CM} (`make train-cm` makes one): its row is SMGDiff's "
                  "denoiser on CAMDM's hand-made trajectory")
        return None
    return load_cm(settings.cm)


def against_method(settings: EvalSettings) -> Method:
    """The row of settings.against: that pair as SMGDiff's row runs (its own denoising steps, the
    same contact guidance and skill guidance options), so the two differ only in their weights
    and configs."""
    folder = Path(settings.against)
    missing = [name for name in (TRAJECTORY_FILE, MOTION_FILE) if not (folder / name).is_file()]
    if missing:
        raise UserError(f"--against {folder}: it holds no {' or '.join(missing)} (name a model folder, e.g. "
                        "models/demo)")
    other = Pipeline.load(folder, skill_guidance=settings.skill_guidance)
    steps = other.denoiser.config.steps
    return Method(f"SMGDiff ({folder})", sampling_view(other, steps, settings.guidance), steps=steps)


def prepare(settings: EvalSettings) -> Setup:
    """Load what both protocols need."""
    unknown = [steps for steps in settings.steps if steps not in ALLOWED_STEPS]
    if unknown:
        raise UserError(f"diffusion steps must be among {ALLOWED_STEPS}, got {unknown}")
    pipeline = Pipeline.load(settings.model, skill_guidance=settings.skill_guidance)
    evaluator = Evaluator.load(settings.evaluator)
    split = load_split(settings)
    if settings.progress:
        print(f"building the motion matching database from {len(split.train)} training clips")
    trained_steps = pipeline.denoiser.config.steps
    train_windows = clip_window_set(evaluator, split.train)
    methods = comparison_methods(pipeline, MotionDatabase(split.train), settings.guidance, load_baseline_cm(settings))
    if settings.against is not None:
        methods.insert(1, against_method(settings))
    return Setup(pipeline, evaluator, split, methods,
                 step_methods(pipeline, tuple(s for s in settings.steps if s != trained_steps), settings.guidance),
                 fit_feature_space(train_windows.features, FID_DIMENSIONS), train_windows)


def evaluate_true_trajectories(settings: EvalSettings, setup: Setup) -> dict:
    """The paper's protocol on every method; returns the results (what eval.json holds, less the
    machine): per-method figures with intervals and paired differences from SMGDiff, the ground
    truth's own figures, FID's real-against-real floors, the runtime table."""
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
    runs = {m.name: run_and_score(m, samples[m.name], conditions, evaluator, settings, bar) for m in methods}
    step_runs = {m.name: run_and_score(m, 1, conditions, evaluator, settings, bar)[0] for m in extra_steps}
    if bar:
        bar.close()
        print(f"timing one generation of each method, {settings.timing_repeats} times")
    latencies = generation_latencies(methods + extra_steps, conditions, settings.seed, settings.timing_repeats)
    truth = score(conditions.features, conditions, evaluator, conditions.trajectory, conditions.ball_path)
    rows = {GROUND_TRUTH: truth, **{name: scores for name, (scores, _) in runs.items()}, **step_runs}
    summary = summarise_rows(rows, reference, setup.space, smgdiff.name)
    results = {name: {**summary[name], "batched_ms_per_generation": ms, "latency_p50_ms": latencies[name]["p50"],
                      "latency_p99_ms": latencies[name]["p99"]} for name, (_, ms) in runs.items()}
    step_rows = {m.steps: m.name for m in extra_steps} | {trained_steps: smgdiff.name}
    runtime = [{"steps": steps, "fid": summary[name]["figures"]["fid"], "p50_ms": latencies[name]["p50"],
                "p99_ms": latencies[name]["p99"]} for steps, name in sorted(step_rows.items())
               if steps in settings.steps]
    return {
        "protocol": "true_trajectories",
        "conditions": {"count": len(conditions), "frames": conditions.frames, "given_frames": PAST,
                       "generations": generations_needed(conditions.frames, KEEP), "frames_per_generation": KEEP,
                       "per_skill": {SKILLS[s]: int((conditions.skill == s).sum()) for s in range(len(SKILLS))},
                       "names": conditions.names},
        "methods": results, "runtime": runtime, "guidance": settings.guidance.to_dict(),
        "skill_guidance": setup.pipeline.describe_skill_guidance(),
        "ground_truth": summary[GROUND_TRUTH],
        "fid_floor": fid_floors(setup, reference),
        "wall_seconds": time.monotonic() - started,
    }


def fid_floors(setup: Setup, reference: WindowSet) -> dict:
    """FID's real-against-real floors in the report's feature space (smgdiff.eval.fid.floors):
    two disjoint halves of the reference windows' items against each other, and the training
    players' real windows against the reference: what "no difference" reads as."""
    space = setup.space
    return floors(Windows(space.project(reference.features), reference.skill, reference.item),
                  space.project(setup.train_windows.features), setup.train_windows.skill)
