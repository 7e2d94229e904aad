"""`smgdiff eval contacts`: what contact guidance (CGM) buys and costs, per way of taking its step.

The full pipeline (TGM + motion denoiser) runs on the test players' segments of the true-trajectory
protocol without CGM and with each combination of gradient (with respect to the predicted x0, or
through the denoiser with respect to x_t), step rule (DSG, Polyak) and event rule (the paper's
ball acceleration alone, or also the model's own foot-ball contact label); every variant draws
the same noise. For each: the mean foot-ball distance at contact events and their number (the
guidance's own objective), the foot slide (guidance moves legs, which can make them slide), the
physical measures of contact that nothing optimises (smgdiff.motion.ball_checks: the distance at
touches where the ball's velocity really changes, how often a foot is at the ball, ghost
touches; each with its 95% interval over the segments) and the time of one generation for one
player. Choose a variant on the validation players (`--split validation`).
"""
import dataclasses
import math
import time

import torch

from ..motion import contact
from ..motion.window import PAST
from ..models.pipeline import Pipeline
from ..motion.features import decode_features
from ..progress import Progress
from ..motion import ball_checks
from .harness import Conditions, EvalSettings, cost_of, generation_latencies, load_conditions, run_method
from .intervals import mean_interval, resamples
from ..skills import SKILLS
from .methods import Method, sampling_view

# (name, changes to the default GuidanceConfig; None: no guidance). "label" events also need the
# model's own foot-ball contact prediction; "accel" events are the paper's, ball acceleration alone;
# "smooth" events are the paper's on the ball smoothed as the cleanup shows it (event_sigma);
# "all items" guides generations that begin without the ball in reach too (the paper's rule;
# the others guide only those that begin with it, only_with_ball); "every skill" guides dribbles
# too (the paper's rule; the default leaves them out, GuidanceConfig.skills).
VARIANTS = (("no CGM", None),
            ("x0 polyak label", {"wrt": "x0", "step_rule": "polyak", "require_contact_label": True}),
            ("x0 dsg label", {"wrt": "x0", "step_rule": "dsg", "require_contact_label": True}),
            ("x_t polyak label", {"wrt": "x_t", "step_rule": "polyak", "require_contact_label": True}),
            ("x_t dsg label", {"wrt": "x_t", "step_rule": "dsg", "require_contact_label": True}),
            ("x0 polyak accel", {"wrt": "x0", "step_rule": "polyak", "require_contact_label": False}),
            ("x0 polyak all items", {"wrt": "x0", "step_rule": "polyak", "only_with_ball": False}),
            ("x0 polyak every skill", {"wrt": "x0", "step_rule": "polyak", "skills": SKILLS}),
            ("x0 dsg accel", {"wrt": "x0", "step_rule": "dsg", "require_contact_label": False}),
            ("x_t polyak accel", {"wrt": "x_t", "step_rule": "polyak", "require_contact_label": False}),
            ("x_t dsg accel", {"wrt": "x_t", "step_rule": "dsg", "require_contact_label": False}),
            ("x0 polyak smooth", {"wrt": "x0", "step_rule": "polyak", "event_sigma": 2.0}),
            ("x_t polyak smooth", {"wrt": "x_t", "step_rule": "polyak", "event_sigma": 2.0}))
ROW = "{:<19} {:>16} {:>8} {:>11} {:>19} {:>22} {:>20} {:>8} {:>8}"


def _interval(figure: dict, scale: float, form: str) -> str:
    """A mean with its interval, e.g. '4.2 [2.9, 5.8]'; a dash where nothing was measured."""
    if figure["value"] is None or math.isnan(figure["value"]):
        return "—"
    low, high = (form.format(scale * figure[bound]) for bound in ("low", "high"))
    return f"{form.format(scale * figure['value'])} [{low}, {high}]"


def measure(motion: torch.Tensor, conditions: Conditions, ball_path: torch.Tensor) -> dict:
    """Contact error (m) and events, and foot slide, of the generated frames of `motion`, and the
    physical measures of contact (smgdiff.motion.ball_checks, on the played ball `ball_path`
    [N, F, 3]), each a mean over segments with its 95% interval: the distance from the nearest
    foot to the ball's surface where the ball's velocity changes beyond physics, the share of
    frames with a foot at the ball, and ghost touches. The contact error is the guidance's own
    objective; the physical ones are not."""
    decoded = decode_features(motion[:, PAST:], conditions.skeleton)
    error, events = contact.contact_error(decoded.joints, decoded.ball, decoded.ball_known)
    path = decode_features(motion[:, PAST - 1:], conditions.skeleton).joints.double()
    ball = ball_path[:, PAST - 1:].double()
    known = torch.isfinite(ball).all(dim=-1)
    ball = torch.nan_to_num(ball)
    ghost, checked = ball_checks.ghost_touches(path, ball, known)
    indices = resamples(len(motion))
    physical = {"touch_distance": ball_checks.touch_distance(path, ball, known),
                "ball_on_foot": ball_checks.ball_on_foot_share(path, ball, known),
                "ghost_touch_rate": ghost / checked.where(checked > 0, torch.full_like(checked, math.nan))}
    return {"contact_error": error, "contact_events": events, "foot_slide": contact.foot_slide(decoded.joints),
            **{name: mean_interval(values, indices).to_dict() for name, values in physical.items()}}


def compare_contacts(settings: EvalSettings, out=print) -> dict:
    """Print the table; returns {variant: figures} and the ground truth's figures."""
    started = time.monotonic()
    pipeline = Pipeline.load(settings.model, skill_guidance=settings.skill_guidance)
    conditions = load_conditions(settings)
    steps = pipeline.denoiser.config.steps
    default = settings.guidance
    methods = [Method(name, sampling_view(pipeline, steps, None if changes is None else
                                          dataclasses.replace(default, **changes)), steps=steps)
               for name, changes in VARIANTS]
    chunks = math.ceil(len(conditions) / settings.batch)
    bar = Progress(len(methods) * chunks * cost_of(methods[0]), "contacts") if settings.progress else None
    figures = {}
    for method in methods:
        run = run_method(method, conditions, 1, settings.seed, settings.batch, bar)
        figures[method.name] = measure(run.samples[0], conditions, run.ball_paths[0])
    if bar:
        bar.close()
    for name, latency in generation_latencies(methods, conditions, settings.seed, settings.timing_repeats).items():
        figures[name].update(p50_ms=latency["p50"], p99_ms=latency["p99"])
    truth = measure(conditions.features, conditions, conditions.ball_path)
    baseline = figures["no CGM"]["p50_ms"]
    out(f"smgdiff eval contacts: {len(conditions)} segments of {conditions.frames} frames of the "
        f"{settings.split} players, TGM + {steps} steps, CGM on the last {default.last_steps} steps "
        f"(w_r {default.step_weight}); current default: {default.wrt} {default.step_rule} "
        f"{'label' if default.require_contact_label else 'accel'}. Events: 'accel' = ball acceleration above "
        f"{default.acceleration_threshold:g} m/s^2 (the paper's), 'label' = that and the model's own foot-ball contact")
    out(ROW.format("variant", "contact err (cm)", "events", "foot slide", "touch dist (cm)", "ball on foot",
                   "ghost touches", "ms p50", "+ms CGM"))
    for name, row in {"ground truth": truth, **figures}.items():
        out(ROW.format(name, f"{100 * row['contact_error']:.2f}", row["contact_events"], f"{row['foot_slide']:.3f}",
                       _interval(row["touch_distance"], 100, "{:.1f}"), _interval(row["ball_on_foot"], 100, "{:.1f}%"),
                       _interval(row["ghost_touch_rate"], 100, "{:.2f}%"),
                       f"{row['p50_ms']:.1f}" if "p50_ms" in row else "",
                       "" if name in ("no CGM", "ground truth") else f"{row['p50_ms'] - baseline:+.1f}"))
    out(f"({time.monotonic() - started:.0f} s; ms: one generation for one player, one thread, eager)")
    return {"variants": figures, "ground_truth": truth, "guidance": default.to_dict(),
            "conditions": len(conditions), "wall_seconds": time.monotonic() - started}

