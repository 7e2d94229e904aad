"""`smgdiff bench model`: latency of one generation, the unit of work the server runs per player.

One generation = Pipeline.future_trajectory (TGM, one pass) + Pipeline.future_motion (condition
encoding + the denoising steps), timed end to end under torch.no_grad (as the server runs it) with
p50 and p99 over repeated runs after warm-up. The `paper` model has random weights: its cost does not depend on
them. It shares the fast model's TGM, so the ratio is the motion denoiser's.
"""
import time
from dataclasses import dataclass
from pathlib import Path

import torch

from ..control.controller import Engine
from ..models.checkpoint import load_checkpoint, make_payload
from ..models.diffusion import ALLOWED_STEPS
from ..models.fastpath import PADDED_PATHS
from ..models.guidance import GuidanceConfig
from ..models.motion import MotionConfig, build_motion_denoiser
from ..models.pipeline import MOTION_FILE, TRAJECTORY_FILE, Pipeline, SkillGuidance
from ..models.trajectory import TrajectoryConfig, TrajectoryModel
from ..motion.cleanup import FootLockState, MotionCleanup
from ..motion.layout import FEATURE_DIM
from ..motion.stats import FeatureStats
from ..motion.trajectory import TRAJECTORY_DIM
from ..skills import SKILLS
from ..timing import load_average, machine, percentile
from .served import run_served_rows

BUDGET_MS = 12.0          # one generation for one player (DESIGN.md, performance stance)
STEPS = 8
BATCHES = (1, 8, 32)
DEFAULT_PATHS = ("eager", "compile")
ROW = "{:<6} {:<8} {:>5} {:>5} {:>9} {:>9} {:>8}"


def unit_stats(dim: int) -> FeatureStats:
    return FeatureStats(torch.zeros(dim), torch.ones(dim))


def untrained_payloads(motion_config: MotionConfig, trajectory_config: TrajectoryConfig,
                       feature_stats: FeatureStats | None = None,
                       trajectory_stats: FeatureStats | None = None) -> tuple[dict, dict]:
    """(trajectory, motion) checkpoint payloads of randomly initialised models, with the given
    statistics or unit ones."""
    stats = (feature_stats or unit_stats(FEATURE_DIM), trajectory_stats or unit_stats(TRAJECTORY_DIM))
    meta = {"untrained": True}
    trajectory = make_payload("trajectory", trajectory_config.to_dict(), *stats,
                              TrajectoryModel(trajectory_config).state_dict(), meta)
    motion = make_payload("motion", motion_config.to_dict(), *stats,
                          build_motion_denoiser(motion_config).state_dict(), meta)
    return trajectory, motion


@dataclass
class Latency:
    p50: float        # ms
    p99: float        # ms
    first: float      # s, the first call (includes compiling on the compiled path)


def costliest_skill(pipeline: Pipeline) -> int:
    """The index of a skill the pipeline guides on (skill guidance costs a pass), else 0."""
    guided = pipeline.guided_skill_indices()
    return guided[0] if guided else 0


def _mean_inputs(pipeline: Pipeline, batch: int, first_skill: int | None = None):
    """(skill, past frames, past trajectory, waypoints, generator) for `batch` players, at the data
    means; the skills run through all six from `first_skill` (None: the costliest)."""
    config = pipeline.denoiser.config
    first_skill = costliest_skill(pipeline) if first_skill is None else first_skill
    skill = (torch.arange(batch) + first_skill) % config.skills
    past = pipeline.feature_stats.mean.expand(batch, config.past_frames, -1)
    past_trajectory = pipeline.trajectory_stats.mean.expand(batch, config.past_frames, -1)
    waypoints = pipeline.trajectory_stats.mean.expand(batch, pipeline.trajectory_model.config.waypoints, -1)
    return skill, past, past_trajectory, waypoints, torch.Generator(pipeline.device).manual_seed(0)


def _latency(run, repeats: int, warmup: int) -> Latency:
    """p50 and p99 ms of `run` (returning its seconds) over `repeats` calls after `warmup`, and the first call's s."""
    first = run()
    for _ in range(warmup):
        run()
    times = sorted(1000 * run() for _ in range(repeats))
    return Latency(percentile(times, 0.5), percentile(times, 0.99), first)


def time_generation(pipeline: Pipeline, batch: int, repeats: int, warmup: int, first_skill: int | None = None) -> Latency:
    """Latency of future_trajectory + future_motion at `batch` players, inputs at the data means,
    skills from `first_skill` on (None: a guided one first, so batch 1 is the costliest case)."""
    skill, past, past_trajectory, waypoints, generator = _mean_inputs(pipeline, batch, first_skill)

    def generate() -> float:
        start = time.perf_counter()
        # no_grad, not inference_mode: contact guidance takes gradients inside the sampler.
        with torch.no_grad():
            trajectory = pipeline.future_trajectory(skill, waypoints, past_trajectory, generator)
            pipeline.future_motion(skill, past, trajectory, generator)
        if pipeline.device.type == "cuda":
            torch.cuda.synchronize(pipeline.device)
        return time.perf_counter() - start

    return _latency(generate, repeats, warmup)


def time_cleanup(pipeline: Pipeline, batch: int, repeats: int, warmup: int) -> Latency:
    """Latency of the motion cleanup (the server's, after each generation) of `batch` generations
    the pipeline made from the data means, continuing a previous generation, with the skills
    `_mean_inputs` gives (at batch 1 the costliest, which is a smoothed one)."""
    skill, past, past_trajectory, waypoints, generator = _mean_inputs(pipeline, batch)
    with torch.no_grad():
        trajectory = pipeline.future_trajectory(skill, waypoints, past_trajectory, generator).cpu()
        future = pipeline.future_motion(skill, past, trajectory, generator).cpu()
    past = past.cpu()
    cleanup = MotionCleanup()
    state, continuation = FootLockState.free(batch), future[:, :2].clone()

    def clean() -> float:
        start = time.perf_counter()
        cleanup(future, past, trajectory, state, continuation, skill.cpu())
        return time.perf_counter() - start

    return _latency(clean, repeats, warmup)


def served_configurations(device: str, paths, cuda_graphs=(True,)) -> list[tuple[str, str, bool | None]]:
    """(label, execution path, CUDA graphs: None for the pipeline's default) of each served engine
    to time: on a GPU each padded path once per setting in `cuda_graphs` (its label ends in
    "+graphs" with them)."""
    configurations = []
    for path in paths:
        if device == "cuda" and path in PADDED_PATHS:
            configurations += [(path + "+graphs" if graphs else path, path, graphs) for graphs in cuda_graphs]
        else:
            configurations.append((path, path, None))
    return configurations


def _served(trajectory, motion, device, configurations, repeats, warmup, skill_guidance, out) -> dict:
    """The served rows of one engine per configuration, side by side; a padded engine is warmed up
    (compiled, captured) at every fixed batch size first, as the server does at start."""
    engines = {}
    for label, path, graphs in configurations:
        engine = engines[label] = served_engine(trajectory, motion, device, path, skill_guidance, graphs)
        if path in PADDED_PATHS:
            began = time.perf_counter()
            engine.pipeline.warm_up(lambda done, total, size, seconds: out(
                f"  {label}: batch {size} ready ({done}/{total}) in {seconds:.1f} s"))
            out(f"served {label}: the batch sizes {', '.join(map(str, engine.pipeline.batch_sizes))} "
                f"{'compiled' if path == 'compile' else 'warmed up'} at start in {time.perf_counter() - began:.1f} s")
    out("")
    return {("served",) + key: served for key, served in run_served_rows(engines, repeats, warmup, out=out).items()}


def describe(config: MotionConfig) -> str:
    return f"{config.architecture}, width {config.width}, {config.layers} layers, ff {config.ff}"


def fast_payloads(model_dir: Path | None) -> tuple[dict, dict, str]:
    """The given model folder, or (None) a random MotionConfig() + TrajectoryConfig() model."""
    if model_dir is None:
        trajectory, motion = untrained_payloads(MotionConfig(), TrajectoryConfig())
        return trajectory, motion, f"random init MotionConfig() ({describe(MotionConfig())}), no model folder"
    motion = load_checkpoint(model_dir / MOTION_FILE, "motion")
    return (load_checkpoint(model_dir / TRAJECTORY_FILE, "trajectory"), motion,
            f"{model_dir} ({describe(MotionConfig(**motion['config']))})")


def served_engine(trajectory: dict, motion: dict, device: str, path: str, skill_guidance: SkillGuidance,
                  cuda_graphs: bool | None = None) -> Engine:
    """The engine the server runs (contact guidance and cleanup on, as `smgdiff serve` has them)."""
    return Engine(Pipeline(trajectory, motion, device, execution=path, contact_guidance=GuidanceConfig(),
                           skill_guidance=skill_guidance, cuda_graphs=cuda_graphs))


def describe_device(device: str) -> str:
    """The device in words, a GPU by its name."""
    if device == "cuda":
        return f"cuda ({torch.cuda.get_device_name()}, CUDA {torch.version.cuda})"
    return device


def run_model_bench(model_dir: Path | None = None, device: str = "cpu", repeats: int = 200, warmup: int = 20,
                    paths=DEFAULT_PATHS, out=print, skill_guidance: SkillGuidance = SkillGuidance(),
                    served_only: bool = False, cuda_graphs=(True,)) -> dict:
    """Print the tables; returns {(model, path, steps, batch): Latency}, and the served rows as
    {("served", label, skill or "mixed", batch): Served} (label: the path, "+graphs" with CUDA
    graphs). `skill_guidance`: the skill guidance both models sample with (fields left None: the
    fast model's own). `served_only`: the served rows alone. `cuda_graphs`: on a GPU, the settings
    the padded paths' served rows are timed with (the other tables take the first)."""
    trajectory, motion, fast_label = fast_payloads(model_dir)
    configurations = served_configurations(device, paths, cuda_graphs)
    if served_only:
        out("smgdiff bench model --served-only: the whole served generation, by stage")
        out(f"machine  {machine()}")
        out(f"torch    {torch.__version__}, device {describe_device(device)}, {torch.get_num_threads()} threads")
        out(f"fast     {fast_label}")
        return _served(trajectory, motion, device, configurations, repeats, warmup, skill_guidance, out)
    _, paper_motion = untrained_payloads(MotionConfig.paper(), TrajectoryConfig())
    out("smgdiff bench model: one generation = TGM + condition encoding + T denoising steps "
        "(Pipeline.future_trajectory + future_motion)")
    out(f"machine  {machine()}")
    out(f"torch    {torch.__version__}, device {describe_device(device)}, {torch.get_num_threads()} threads, no_grad, "
        f"{repeats} timed runs after {warmup} warm-up runs")
    out(f"fast     {fast_label}")
    out(f"paper    random init MotionConfig.paper() ({describe(MotionConfig.paper())}), the fast model's TGM")
    out("first s: the first call, which compiles on the compiled path (padded paths: the first call of each "
        "fixed batch size)")
    results = {}

    def measure(model: str, pipeline: Pipeline, path: str, steps: int, batch: int, first_skill=None) -> Latency:
        pipeline.set_steps(steps)
        latency = results[model, path, steps, batch] = time_generation(pipeline, batch, repeats, warmup, first_skill)
        out(ROW.format(model, path, steps, batch, f"{latency.p50:.2f}", f"{latency.p99:.2f}", f"{latency.first:.1f}"))
        return latency

    graphs = None if cuda_graphs[0] else False
    pipelines = {path: {"fast": Pipeline(trajectory, motion, device, execution=path, skill_guidance=skill_guidance,
                                         cuda_graphs=graphs)}
                 for path in paths}
    # The paper model samples as the fast one does: with the fast model's skill guidance, if any.
    own = pipelines[paths[0]]["fast"]
    for path in paths:
        pipelines[path]["paper"] = Pipeline(trajectory, paper_motion, device, execution=path,
                                            skill_guidance=own.skill_guidance_settings(), cuda_graphs=graphs)
    out(f"skill guidance {own.describe_skill_guidance()} for both" +
        (" (one stacked pass of twice the batch on each guided step)" if own.skill_guidance != 1.0 else ""))
    # With guidance on some skills only, one more batch-1 row times a skill without it.
    guided = own.guided_skill_indices()
    unguided = [index for index in range(len(SKILLS)) if index not in guided] if guided else []
    first = costliest_skill(own)
    out(f"skills   a batch's players take the skills {', '.join(SKILLS[first:] + SKILLS[:first])} in turn, so batch 1 "
        f"is {SKILLS[first]}" + (f"; fast-u rows: batch 1 of {SKILLS[unguided[0]]}, which gets no skill guidance"
                                  if unguided else ""))
    out("\n" + ROW.format("model", "path", "steps", "batch", "p50 ms", "p99 ms", "first s"))
    for path in paths:
        fast = measure("fast", pipelines[path]["fast"], path, STEPS, 1)
        paper = measure("paper", pipelines[path]["paper"], path, STEPS, 1)
        if unguided:
            measure("fast-u", pipelines[path]["fast"], path, STEPS, 1, unguided[0])
        out(f"ratio paper/fast, {path}: p50 {paper.p50 / fast.p50:.1f}x, p99 {paper.p99 / fast.p99:.1f}x")
    out("\nsteps (fast, batch 1)")
    for steps in ALLOWED_STEPS:
        for path in paths:
            measure("fast", pipelines[path]["fast"], path, steps, 1)
    out(f"\nbatch (fast, {STEPS} steps)")
    for batch in BATCHES:
        for path in paths:
            measure("fast", pipelines[path]["fast"], path, STEPS, batch)
    out("\nmotion cleanup after each generation (smgdiff.motion.cleanup, CPU, eager; the server adds it)")
    for batch in BATCHES:
        latency = results["cleanup", "eager", 0, batch] = time_cleanup(pipelines[paths[0]]["fast"], batch, repeats,
                                                                       warmup)
        out(ROW.format("clean", "eager", "-", batch, f"{latency.p50:.2f}", f"{latency.p99:.2f}", f"{latency.first:.1f}"))
    results.update(_served(trajectory, motion, device, configurations, repeats, warmup, skill_guidance, out))
    best = min(paths, key=lambda path: results["fast", path, STEPS, 1].p99)
    p99 = results["fast", best, STEPS, 1].p99
    verdict = "within" if p99 <= BUDGET_MS else "over"
    out(f"\nbudget: fast, {best}, {STEPS} steps, batch 1: p99 {p99:.2f} ms, {verdict} the {BUDGET_MS:g} ms budget "
        f"({load_average()} at end)")
    return results
