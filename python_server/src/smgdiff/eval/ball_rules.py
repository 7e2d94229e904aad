"""`smgdiff eval ball`: the ways of playing the ball (smgdiff.motion.played_ball.BALL_RULES) side by side.

SMGDiff as the server runs it (TGM, motion denoiser, contact guidance, cleanup) on the chosen
split's segments of the true-trajectory protocol, once per ball rule, every rule with the same
noise. The rule changes the motion too (the next generation's past carries the played ball), so
the table has the motion's headline figures (FID, foot slide, skill accuracy, trajectory error)
beside the physics checks (smgdiff.motion.ball_checks), each with its 95% interval and a mark where
its paired difference from the default rule excludes 0, and the ball on a foot per skill. Also the
time the rule takes to play the frames of one generation for one player. Choose on the validation
players (`--split validation`).
"""
import dataclasses
import math
import time

import torch

from ..data.windows import PAST
from ..models.pipeline import Pipeline
from ..motion.played_ball import BALL_RULES, DEFAULT_BALL_RULE, PlayedBalls
from ..progress import Progress
from ..skills import SKILLS
from .features import Evaluator
from .fid import DEFAULT_DIMENSION as FID_DIMENSIONS
from .fid import fit_feature_space
from .harness import (EvalSettings, clip_window_set, cost_of, embed_windows, load_split, run_and_score, score,
                      segment_conditions)
from .methods import KEEP, Method, sampling_view
from .report import PHYSICS_COLUMNS, per_skill_table, table
from .scoring import GROUND_TRUTH
from .scoring import summarise as summarise_rows

HEADLINE_COLUMNS = (("FID", "fid", "{:.3f}"), ("Foot slide (CAMDM)", "camdm_foot_slide", "{:.3f}"),
                    ("Skill acc ↑", "skill_accuracy", "percent"), ("Traj err (°)", "trajectory_error", "{:.2f}"))
NOT_FOR_TRUTH = {"fid", "trajectory_error"}
TIMING_REPEATS = 50


# (row, ball rule, changes to the contact guidance; None: none): every rule as the server runs it,
# the default rule with contact guidance pulling the feet to the played ball instead of the
# model's own (GuidanceConfig.target), and the default rule without contact guidance.
VARIANTS = (*((f"{rule} ball" + (" (default)" if rule == DEFAULT_BALL_RULE else ""), rule, {})
              for rule in BALL_RULES),
            (f"{DEFAULT_BALL_RULE} ball, CGM to the played ball", DEFAULT_BALL_RULE, {"target": "played"}),
            (f"{DEFAULT_BALL_RULE} ball, w/o CGM", DEFAULT_BALL_RULE, None))


def playing_ms(rule: str, motion: torch.Tensor, repeats: int = TIMING_REPEATS) -> float:
    """Median ms to play KEEP frames of `motion` [1, F, 160] (one player) by `rule`: the ball's
    share of one generation's cost in the server."""
    times = []
    for _ in range(repeats):
        balls = PlayedBalls(motion[:, PAST - 1], rule=rule)
        began = time.perf_counter()
        balls.start_generation(motion[:, PAST - 1])
        balls.play(motion[:, PAST:PAST + KEEP])
        times.append(1000 * (time.perf_counter() - began))
    return sorted(times)[len(times) // 2]


def compare_ball_rules(settings: EvalSettings, variants=VARIANTS, out=print) -> dict:
    """Print the tables; returns {"rows": the summarised figures of the ground truth and each rule,
    "playing_ms": {rule: ms}, ...}."""
    started = time.monotonic()
    pipeline = Pipeline.load(settings.model, skill_guidance=settings.skill_guidance)
    evaluator = Evaluator.load(settings.evaluator)
    split = load_split(settings)
    conditions = segment_conditions(split.group(settings.split), settings.segment_frames, settings.subset,
                                    settings.seed)
    steps = pipeline.denoiser.config.steps
    methods = [Method(name, sampling_view(pipeline, steps, None if changes is None else
                                          dataclasses.replace(settings.guidance, **changes)),
                      steps=steps, ball_rule=rule) for name, rule, changes in variants]
    bar = Progress(len(methods) * math.ceil(len(conditions) / settings.batch) * cost_of(methods[0]),
                   "ball rules") if settings.progress else None
    scores = {GROUND_TRUTH: score(conditions.features, conditions, evaluator, conditions.trajectory,
                                  conditions.ball_path)}
    for method in methods:
        scores[method.name], _ = run_and_score(method, 1, conditions, evaluator, settings, bar)
    if bar:
        bar.close()
    space = fit_feature_space(clip_window_set(evaluator, split.train).features, FID_DIMENSIONS)
    reference = embed_windows(evaluator, conditions.features, conditions)
    rows = summarise_rows(scores, reference, space, methods[0].name)
    playing = {rule: playing_ms(rule, conditions.features[:1]) for rule in BALL_RULES}
    listed = list(rows.items())
    skills = [skill for index, skill in enumerate(SKILLS) if bool((conditions.skill == index).any())]
    out(f"smgdiff eval ball: {len(conditions)} segments of {conditions.frames} frames of the {settings.split} "
        f"players, SMGDiff as served (TGM + {steps} steps + CGM + cleanup), one sample, the same noise for every "
        f"rule; * = paired difference from {methods[0].name} outside its 95% interval")
    for line in (*table(listed, HEADLINE_COLUMNS, NOT_FOR_TRUTH), "", *table(listed, PHYSICS_COLUMNS), "",
                 "Ball on foot per skill:", *per_skill_table(listed, "ball_on_foot", "percent", skills), "",
                 "Ghost touches per skill:", *per_skill_table(listed, "ghost_touch_rate", "percent2", skills), ""):
        out(line)
    out("ms to play one generation's " + str(KEEP) + " frames for one player (median of "
        f"{TIMING_REPEATS}, one thread): " + ", ".join(f"{rule} {ms:.2f}" for rule, ms in playing.items()))
    out(f"({time.monotonic() - started:.0f} s)")
    return {"rows": rows, "playing_ms": playing, "conditions": len(conditions), "split": settings.split,
            "names": conditions.names, "wall_seconds": time.monotonic() - started}
