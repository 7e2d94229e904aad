"""`smgdiff eval contacts`: what contact guidance (CGM) buys and costs, per way of taking its step.

The full pipeline (TGM + motion denoiser) runs on the test players' segments of the true-trajectory
protocol without CGM and with each combination of gradient (with respect to the predicted x0, or
through the denoiser with respect to x_t), step rule (DSG, Polyak) and event rule (the paper's
ball acceleration alone, or also the model's own foot-ball contact label); every variant draws
the same noise. For each: the mean foot-ball distance at contact events, the number of events, the
foot slide (guidance moves legs, which can make them slide) and the time of one generation for
one player.
"""
import dataclasses
import math
import time

import torch

from ..data.windows import PAST
from ..models.pipeline import Pipeline
from ..motion.features import decode_features
from ..progress import Progress
from . import metrics
from .harness import Conditions, EvalSettings, cost_of, generation_latencies, load_conditions, run_method
from .methods import NO_DRIBBLES, Method, sampling_view

# (name, changes to the default GuidanceConfig; None: no guidance). "label" events also need the
# model's own foot-ball contact prediction; "accel" events are the paper's, ball acceleration alone;
# "smooth" events are the paper's on the ball smoothed as the cleanup shows it (event_sigma);
# "all items" guides generations that begin without the ball in reach too (the paper's rule;
# the others guide only those that begin with it, only_with_ball); "no dribble" leaves dribbles
# unguided (GuidanceConfig.skills).
VARIANTS = (("no CGM", None),
            ("x0 polyak label", {"wrt": "x0", "step_rule": "polyak", "require_contact_label": True}),
            ("x0 dsg label", {"wrt": "x0", "step_rule": "dsg", "require_contact_label": True}),
            ("x_t polyak label", {"wrt": "x_t", "step_rule": "polyak", "require_contact_label": True}),
            ("x_t dsg label", {"wrt": "x_t", "step_rule": "dsg", "require_contact_label": True}),
            ("x0 polyak accel", {"wrt": "x0", "step_rule": "polyak", "require_contact_label": False}),
            ("x0 polyak all items", {"wrt": "x0", "step_rule": "polyak", "only_with_ball": False}),
            ("x0 polyak no dribble", {"wrt": "x0", "step_rule": "polyak", "skills": NO_DRIBBLES}),
            ("x0 dsg accel", {"wrt": "x0", "step_rule": "dsg", "require_contact_label": False}),
            ("x_t polyak accel", {"wrt": "x_t", "step_rule": "polyak", "require_contact_label": False}),
            ("x_t dsg accel", {"wrt": "x_t", "step_rule": "dsg", "require_contact_label": False}),
            ("x0 polyak smooth", {"wrt": "x0", "step_rule": "polyak", "event_sigma": 2.0}),
            ("x_t polyak smooth", {"wrt": "x_t", "step_rule": "polyak", "event_sigma": 2.0}))
ROW = "{:<19} {:>16} {:>8} {:>11} {:>10} {:>10}"


def measure(motion: torch.Tensor, conditions: Conditions) -> dict:
    """Contact error (m) and events, and foot slide, of the generated frames of `motion`."""
    decoded = decode_features(motion[:, PAST:], conditions.skeleton)
    error, events = metrics.contact_error(decoded.joints, decoded.ball, decoded.ball_known)
    return {"contact_error": error, "contact_events": events, "foot_slide": metrics.foot_slide(decoded.joints)}


def compare_contacts(settings: EvalSettings, out=print) -> dict:
    """Print the table; returns {variant: figures} and the ground truth's figures."""
    started = time.monotonic()
    pipeline = Pipeline.load(settings.model, **settings.skill_guidance)
    conditions = load_conditions(settings)
    steps = pipeline.denoiser.config.steps
    default = settings.guidance
    methods = [Method(name, sampling_view(pipeline, steps, None if changes is None else
                                          dataclasses.replace(default, **changes)), steps=steps)
               for name, changes in VARIANTS]
    chunks = math.ceil(len(conditions) / settings.batch)
    bar = Progress(len(methods) * chunks * cost_of(methods[0]), "contacts") if settings.progress else None
    figures = {method.name: measure(run_method(method, conditions, 1, settings.seed, settings.batch, bar).samples[0],
                                    conditions) for method in methods}
    if bar:
        bar.close()
    for name, latency in generation_latencies(methods, conditions, settings.seed, settings.timing_repeats).items():
        figures[name].update(p50_ms=latency["p50"], p99_ms=latency["p99"])
    truth = measure(conditions.features, conditions)
    baseline = figures["no CGM"]["p50_ms"]
    out(f"smgdiff eval contacts: {len(conditions)} segments of {conditions.frames} frames of the "
        f"{settings.split} players, TGM + {steps} steps, CGM on the last {default.last_steps} steps "
        f"(w_r {default.step_weight}); current default: {default.wrt} {default.step_rule} "
        f"{'label' if default.require_contact_label else 'accel'}. Events: 'accel' = ball acceleration above "
        f"{default.acceleration_threshold:g} m/s^2 (the paper's), 'label' = that and the model's own foot-ball contact")
    out(ROW.format("variant", "contact err (cm)", "events", "foot slide", "ms p50", "+ms CGM"))
    out(ROW.format("ground truth", f"{100 * truth['contact_error']:.2f}", truth["contact_events"],
                   f"{truth['foot_slide']:.3f}", "", ""))
    for name, row in figures.items():
        out(ROW.format(name, f"{100 * row['contact_error']:.2f}", row["contact_events"], f"{row['foot_slide']:.3f}",
                       f"{row['p50_ms']:.1f}", "" if name == "no CGM" else f"{row['p50_ms'] - baseline:+.1f}"))
    out(f"({time.monotonic() - started:.0f} s; ms: one generation for one player, one thread, eager)")
    return {"variants": figures, "ground_truth": truth, "guidance": default.to_dict(),
            "conditions": len(conditions), "wall_seconds": time.monotonic() - started}

