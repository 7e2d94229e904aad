"""Protocol "recorded inputs": every method drives the per-player controller through the shipped
recorded input streams (tests/recordings/*.jsonl), as a player would drive it.

Each method is put in the controller's Engine in place of the shipped pipeline: the controller
turns the recorded input into wished paths and waypoints, asks the method for a trajectory and
motion, HFTE-blends and plays them, exactly as the server does. There is no ground truth here:
the wish is what the input asked for, FID compares with the test players' windows of the skill
asked for. Results are measured on 60-frame windows (every 15 frames, none across a reset),
each labelled with the skill asked for over most of it.
"""
from collections import Counter
from pathlib import Path

import numpy as np
import torch

from ..control.controller import Control, Engine
from ..errors import UserError
from ..motion.features import encode
from ..progress import Progress
from ..rotations import quaternion_to_matrix
from ..server.protocol import Config, Reset
from ..server.protocol import Control as ControlMessage
from ..server.recording import Recording, read_recording
from ..skeleton import Skeleton
from ..skills import SKILL_INDEX
from .harness import DIVERSITY_SAMPLES, WINDOW_STRIDE, Conditions, EvalSettings, Setup, clip_window_set, score
from .methods import Method
from .scoring import summarise as summarise_rows

RECORDINGS = Path("tests/recordings")


def recording_files(folder: Path) -> list[Path]:
    files = sorted(Path(folder).glob("*.jsonl"))
    if not files:
        raise UserError(f"recordings are missing: no recorded input streams (*.jsonl) in {folder}; pass "
                        "--recordings DIR, or --protocol true for the true-trajectory protocol alone")
    return files


def controller_seed(seed: int, sample: int, recording_seed: int) -> int:
    """The controller's seed for sample `sample` of a recording (or of one of its resets) whose own
    seed is `recording_seed`: each sample plays differently, every method alike."""
    return int(np.random.SeedSequence([seed, sample, recording_seed]).generate_state(1)[0] % 2**31)


def play(method: Method, recording: Recording, seed: int,
         sample: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, list[str], list[int]]:
    """Drive a controller whose engine runs the method's model and cleanup through the recording.
    Returns the frames played as world features [T, 160], the ball's world centre on each [T, 3]
    (the features hold none beyond the control radius), the wished root trajectory of each frame
    [T, 4] (the wish of the generation that made it), the skill asked for at each frame and the
    frames where a reset teleported the player."""
    engine = Engine(method.model, cleanup=method.cleanup, ball_rule=method.ball_rule)
    controller = engine.new_controller(seed=controller_seed(seed, sample, recording.header.seed))
    if recording.header.feel:
        controller.configure(recording.header.feel)
    roots, rotations, balls, wished, skills, resets = [], [], [], [], [], []
    for event in recording.events:
        message = event.message
        if isinstance(message, ControlMessage):
            chunk = controller.step(Control(tuple(message.direction), message.intensity, message.skill), message.frames)
            roots.append(chunk.root)
            rotations.append(chunk.rotations)
            balls.append(chunk.ball)
            plan = chunk.trajectory
            for index in range(chunk.count):
                # A step's frames come from the generation its chunk names, or the one before it
                # for frames played before that generation began.
                frame = chunk.start_frame + index
                ahead = frame - plan["frame"]
                wished.append(plan["wished"][ahead] if ahead >= 0 else wished[-1])
            skills += [message.skill] * chunk.count
        elif isinstance(message, Config):
            controller.configure(message.feel)
        elif isinstance(message, Reset):
            controller.reset(None if message.seed is None else controller_seed(seed, sample, message.seed))
            resets.append(len(skills))
    root = torch.from_numpy(np.concatenate(roots)).double()
    features = encode(root, quaternion_to_matrix(torch.from_numpy(np.concatenate(rotations)).double()),
                      torch.from_numpy(np.concatenate(balls)).double(), Skeleton.default()).float()
    ball = torch.from_numpy(np.concatenate(balls)).float()
    return features, ball, torch.from_numpy(np.stack(wished)).float(), skills, resets


def recorded_windows(frames: int, window: int, resets: list[int]) -> list[int]:
    """First frames of the windows that do not cross a reset."""
    bounds = [0, *resets, frames]
    return [start for first, last in zip(bounds[:-1], bounds[1:]) for start in range(first, last - window + 1, WINDOW_STRIDE)]


def sample_windows(method: Method, recordings: list[Recording], seed: int, sample: int, window: int,
                   bar: Progress | None = None) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """One play of every recording by `method`, cut into windows: features [W, window, 160], the
    ball's world centre [W, window, 3], the wished trajectory [W, window, 4] and the skill asked
    for most of each window [W]."""
    windows, balls, wishes, asked = [], [], [], []
    for recording in recordings:
        features, ball, wished, skills, resets = play(method, recording, seed, sample)
        for start in recorded_windows(len(features), window, resets):
            span = slice(start, start + window)
            windows.append(features[span])
            balls.append(ball[span])
            wishes.append(wished[span])
            asked.append(SKILL_INDEX[Counter(skills[span]).most_common(1)[0][0]])
        if bar:
            bar.update(note=f"sample {sample + 1}, {recording.header.name}")
    return torch.stack(windows), torch.stack(balls), torch.stack(wishes), torch.tensor(asked)


def evaluate_recorded_inputs(settings: EvalSettings, setup: Setup, folder: Path = RECORDINGS) -> dict:
    """Every method through every recording; returns per-method metrics."""
    recordings = [read_recording(path) for path in recording_files(folder)]
    evaluator = setup.evaluator
    reference = clip_window_set(evaluator, setup.split.group(settings.split))
    methods = [method for method in setup.methods if not method.true_trajectory]
    samples = {method.name: DIVERSITY_SAMPLES if method.stochastic else 1 for method in methods}
    bar = Progress(sum(samples.values()) * len(recordings), "recorded inputs") if settings.progress else None
    rows = {}
    for method in methods:
        plays = [sample_windows(method, recordings, settings.seed, sample, evaluator.window, bar)
                 for sample in range(samples[method.name])]
        windows, ball, wished, skills = plays[0]
        rows[method.name] = score(windows, Conditions(windows, skills, Skeleton.default(), [], []), evaluator,
                                  wished, ball, plays[1][0] if len(plays) > 1 else None, given=0)
    if bar:
        bar.close()
    results = summarise_rows(rows, reference, setup.space, methods[0].name, paired_reference=False)
    names = [recording.header.name for recording in recordings]
    return {"protocol": "recorded_inputs", "recordings": names, "windows": len(skills), "methods": results,
            "note": f"Every method drives the per-player controller through the {len(recordings)} recorded input "
                    f"streams of `{folder}` ({', '.join(names)}); {len(skills)} windows of {evaluator.window} "
                    "frames, each window one item of the bootstrap. No ground truth: errors are against the wished "
                    "path, FID against the real windows of the skill asked for (the evaluated split's players; "
                    "not resampled)."}
