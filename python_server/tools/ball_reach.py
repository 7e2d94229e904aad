#!/usr/bin/env python3
"""How far the built-in data's balls head, and when the automatic ball return brings a new one.

The figures behind the out-of-play rule of the automatic ball return
(smgdiff.motion.played_ball.out_of_play, OUT_OF_PLAY_DISTANCE; python_server/docs/ball-physics.md,
"A new ball"):

- the data: on every frame of the chosen players' clips (by the split in the dataset's manifest)
  with the ball on the pitch, where that ball comes to rest (smgdiff.motion.physics.resting_point,
  the rolling deceleration the server plays), measured from the pelvis, per skill played with
  the ball (shoot: its frames up to the strike);
- the shots: each of those players' shots carried on by free-ball physics from its release until
  it lies on the pitch, and the corners of the generator's range (15-30 m/s, 0.06-0.42 rad up):
  the frames from the strike until then, and how far from the striker it then comes to rest;
- with --lead: the data's dribble lead (smgdiff.motion.ball_checks.dribble_lead) on the segments
  `smgdiff eval ball` scores (the same --subset and seed, the same bootstrap): its data row's
  figure without running a model;
- with --model: a scripted session through the controller (dribble 2 s ahead, shoot 1.5 s, then
  stand; seed 0, ball_return "auto"): the strike, the first frame the ball is out of play, the
  frame the new ball shows, and the frame the rule before (only a ball at rest out of reach) would
  have started the delay on.

    PYTHONPATH=python_server/src .venv/bin/python python_server/tools/ball_reach.py
    PYTHONPATH=python_server/src .venv/bin/python python_server/tools/ball_reach.py --lead --subset 90
    PYTHONPATH=python_server/src .venv/bin/python python_server/tools/ball_reach.py --model models/demo
"""
import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

from smgdiff.errors import UserError
from smgdiff.motion.clip import BALL_RADIUS, FPS
from smgdiff.motion.features import ball_in_reach
from smgdiff.motion.physics import advance_free_ball, on_the_ground, resting_point
from smgdiff.motion.played_ball import ON_PITCH, OUT_OF_PLAY_DISTANCE, lies_still, out_of_play
from smgdiff.skills import OFF_BALL_SKILLS

STRIKE_RISE = 8.0            # m/s in one frame: a strike (smgdiff.motion.ball_checks.STRIKE_SPEED_RISE)
SHOT_SPEEDS = (15.0, 30.0)   # m/s, the built-in generator's shots (smgdiff.data.synth.scripts)
SHOT_ELEVATIONS = (0.06, 0.42)   # rad up, the same
SETTLE_LIMIT = 20 * FPS      # frames a shot's ball is followed at most


def clips_of(data: Path, split: str):
    """The clips of the `split` players (the group `smgdiff.data.splits` gives, as training and
    eval use), each with its segments from the built-in set's manifest."""
    from smgdiff.data.soccerx import read_tree
    from smgdiff.data.splits import load_split
    manifest_path = data / "manifest.json"
    if not manifest_path.is_file():
        raise UserError(f"{manifest_path} is missing (the segments are named there); make the built-in set "
                        "with `make data`")
    segments = {entry["name"]: entry["segments"] for entry in json.loads(manifest_path.read_text())["clips"]}
    split_of = load_split(data, read_tree(data, progress=False).clips)
    clips = split_of.group(split)
    if not clips:
        raise UserError(f"{data} has no {split} players")
    missing = [clip.name for clip in clips if clip.name not in segments]
    if missing:
        raise UserError(f"{manifest_path} names no segments for {len(missing)} clips, e.g. {missing[0]}; "
                        "rewrite the set with `make data`")
    return [(clip, segments[clip.name]) for clip in clips], len(split_of.players(split))


def strike_frame(ball: np.ndarray) -> int | None:
    """The last frame before the ball's largest one-frame speed rise, if that is a strike."""
    speed = np.linalg.norm(np.diff(ball, axis=0), axis=1) * FPS
    rise = np.diff(speed)
    if len(rise) == 0 or rise.max() <= STRIKE_RISE:
        return None
    return int(rise.argmax()) + 1


def settled(position: np.ndarray, velocity: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(frames until each ball [S, 3] lies on the pitch for good, -1 if not within SETTLE_LIMIT;
    where it then comes to rest [S, 3])."""
    frames, rest = np.full(len(position), -1), np.full(position.shape, np.nan)
    for frame in range(SETTLE_LIMIT):
        down = on_the_ground(position, velocity) & (frames < 0)
        frames[down] = frame
        rest[down] = resting_point(position[down], velocity[down])
        if (frames >= 0).all():
            break
        position, velocity = advance_free_ball(position, velocity)
    return frames, rest


def data_figures(data: Path, split: str, out=print) -> None:
    clips, players = clips_of(data, split)
    heads, shots = {}, []
    for clip, segments in clips:
        ball = clip.ball_position.double().numpy()
        pelvis = clip.joint_positions()[:, 0].double().numpy()
        velocity = np.zeros_like(ball)
        velocity[1:] = (ball[1:] - ball[:-1]) * FPS       # into each frame
        pitch = (ball[:, 1] <= ON_PITCH) & on_the_ground(ball * [1, 0, 1] + [0, BALL_RADIUS, 0], velocity)
        distance = np.linalg.norm((resting_point(ball, velocity) - pelvis)[:, [0, 2]], axis=1)
        strike = strike_frame(ball) if any(skill == "shoot" for skill, _, _ in segments) else None
        for skill, start, stop in segments:
            if skill in OFF_BALL_SKILLS:
                continue
            if skill == "shoot" and strike is not None:
                stop = min(stop, strike + 1)
            frames = np.arange(max(start, 1), stop)
            frames = frames[pitch[frames]]
            heads.setdefault(skill, []).append((distance[frames], clip.name))
        if strike is not None:
            release = ball[strike + 1]
            shots.append((release, (ball[strike + 2] - release) * FPS, pelvis[strike]))
    out(f"{len(clips)} clips of the {players} {split} players of {data}; where a ball on the pitch comes to rest, "
        "m from the pelvis (median / 99th percentile / largest, the clip with the largest):")
    for skill, rows in heads.items():
        values = np.concatenate([values for values, _ in rows])
        worst = max(rows, key=lambda row: row[0].max(initial=-np.inf))
        out(f"  {skill:9s} {len(values):6d} frames  {np.median(values):6.2f} / {np.quantile(values, 0.99):6.2f} / "
            f"{values.max():6.2f}  ({worst[1]})")
    # the shots of the data, and the generator's range: carried on from the release
    if shots:
        starts = np.array([release for release, _, _ in shots])
        frames, rest = settled(starts, np.array([velocity for _, velocity, _ in shots]))
        away = np.linalg.norm((rest - np.array([pelvis for _, _, pelvis in shots]))[:, [0, 2]], axis=1)
        out(f"their {len(shots)} shots, carried on from the release until the ball lies on the pitch: "
            f"{frames.min() + 1}-{frames.max() + 1} frames after the strike, coming to rest "
            f"{away.min():.1f}-{away.max():.1f} m from the striker's pelvis")
    else:
        out("their clips hold no shot")
    speeds, elevations = np.meshgrid(np.linspace(*SHOT_SPEEDS, 16), np.linspace(*SHOT_ELEVATIONS, 13))
    speeds, elevations = speeds.ravel(), elevations.ravel()
    velocity = np.stack([np.zeros_like(speeds), speeds * np.sin(elevations), speeds * np.cos(elevations)], -1)
    frames, rest = settled(np.tile([0.0, BALL_RADIUS, 0.0], (len(speeds), 1)), velocity)
    away = np.hypot(rest[:, 0], rest[:, 2])
    slowest, nearest = int(frames.argmax()), int(away.argmin())
    out(f"the generator's range ({SHOT_SPEEDS[0]:.0f}-{SHOT_SPEEDS[1]:.0f} m/s, {SHOT_ELEVATIONS[0]}-"
        f"{SHOT_ELEVATIONS[1]} rad up, from the ball): on the pitch {frames.min() + 1}-{frames.max() + 1} frames after "
        f"the strike (the latest: {speeds[slowest]:.0f} m/s at {elevations[slowest]:.2f} rad), at rest "
        f"{away.min():.1f}-{away.max():.1f} m off (the nearest: {speeds[nearest]:.0f} m/s at "
        f"{elevations[nearest]:.2f} rad); OUT_OF_PLAY_DISTANCE is {OUT_OF_PLAY_DISTANCE} m")


def lead_figures(data: Path, split: str, subset: int | None, out=print) -> None:
    from smgdiff.data.soccerx import read_tree
    from smgdiff.data.splits import load_split
    from smgdiff.data.windows import PAST
    from smgdiff.eval.harness import SEGMENT_FRAMES, segment_conditions
    from smgdiff.eval.intervals import mean_interval, resamples
    from smgdiff.eval.scoring import BOOTSTRAP_SEED, RESAMPLES, dribble_figures, physics_path
    clips = load_split(data, read_tree(data, progress=False).clips).group(split)
    conditions = segment_conditions(clips, SEGMENT_FRAMES, subset, seed=0)
    figures = dribble_figures(conditions.skill, *physics_path(conditions.features, conditions.skeleton,
                                                              conditions.ball_path, PAST))
    indices = resamples(len(conditions.skill), RESAMPLES, BOOTSTRAP_SEED)
    dribbles = int((~figures["dribble_lead"].isnan()).sum())
    line = ", ".join(f"{name} {interval.value:.3f} [{interval.low:.3f}, {interval.high:.3f}] m"
                     for name, interval in ((name, mean_interval(values, indices)) for name, values in figures.items()))
    out(f"the data's dribble lead on {len(conditions)} segments of the {split} players "
        f"({dribbles} dribbles; `smgdiff eval ball --split {split} --subset {subset or 0}` scores the same): {line}")


def first_run_end(flags: list[bool], frames: int) -> int | None:
    """The first frame that ends `frames` consecutive True flags, or None."""
    run = 0
    for frame, flag in enumerate(flags):
        run = run + 1 if flag else 0
        if flag and run >= frames:
            return frame
    return None


def scripted(model: Path, feel, until=None):
    """The scripted session on `model`: dribble 2 s ahead, shoot 1.5 s, then stand for up to
    SETTLE_LIMIT frames, frame by frame -> (ball [T, 3], out of play [T], at rest out of reach [T],
    the frames that showed a new ball), each after the frame played; `until(resting, new)` ends it."""
    from smgdiff.control.controller import Control, Engine
    from smgdiff.motion.layout import Slices
    torch.set_num_threads(1)
    controller = Engine.load(model).new_controller(seed=0, feel=feel)
    script = [(60, Control((0.0, 1.0), 0.6, "dribble")), (45, Control((0.0, 1.0), 0.8, "shoot")),
              (SETTLE_LIMIT, Control((0.0, 0.0), 0.0, "stand"))]
    balls, gone, resting, new = [], [], [], []
    for frames, control in script:
        for _ in range(frames):
            chunk = controller.step(control)
            new += [chunk.start_frame + index for index in chunk.new_balls]
            root = controller.history[-1, Slices.ROOT_POS].double().numpy()
            position, velocity = controller.ball_position, controller.ball_velocity
            balls.append(chunk.ball[0])
            gone.append(bool(out_of_play(position, velocity, root)))
            resting.append(bool(lies_still(position, velocity)) and not bool(
                ball_in_reach(torch.from_numpy(position)[None], torch.from_numpy(root)[None])))
            if until is not None and until(resting, new):
                return np.array(balls, np.float64), gone, resting, new
    return np.array(balls, np.float64), gone, resting, new


def served_figures(model: Path, delay: float, out=print) -> None:
    from smgdiff.control.feel import ControlFeel
    waited = round(delay * FPS)
    # ball_return off: the frames are those of "auto" up to its new ball; both rules read off them
    ball, gone, resting, _ = scripted(model, ControlFeel(), lambda resting, _: first_run_end(resting, waited) is not None)
    strike, out_of_play_from = strike_frame(ball), gone.index(True) if True in gone else None
    now, before = first_run_end(gone, waited), first_run_end(resting, waited)
    resting_from = resting.index(True) if True in resting else None
    _, _, _, shown = scripted(model, ControlFeel(ball_return="auto", ball_return_delay=delay),
                              lambda resting, new: bool(new) or len(resting) > now + 2)
    out(f"{model}, seed 0, ball_return_delay {delay} s: strike on frame {strike}; the ball out of play from frame "
        f"{out_of_play_from} (it lies on the pitch {(out_of_play_from - strike) / FPS:.2f} s after the strike, "
        f"{np.linalg.norm(ball[out_of_play_from, [0, 2]] - ball[strike, [0, 2]]):.1f} m from the strike); "
        f"ball_return auto shows the new ball on frame {shown[0] if shown else None} "
        f"({(shown[0] - strike) / FPS:.2f} s after the strike; counted from the frames: {now + 1}); "
        f"the rule before (at rest out of reach only): at rest from frame {resting_from}, "
        f"the new ball on frame {before + 1} ({(before + 1 - strike) / FPS:.2f} s after the strike)")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=Path("data/builtin"), help="the built-in set (default: %(default)s)")
    parser.add_argument("--split", default="validation", choices=("train", "validation", "test"),
                        help="whose clips (default: %(default)s: every choice is made on them)")
    parser.add_argument("--lead", action="store_true", help="also the data's dribble lead on eval ball's segments")
    parser.add_argument("--subset", type=int, default=90,
                        help="with --lead: segments, drawn evenly over the skills, as eval ball's --subset "
                             "(default: %(default)s; 0: every one)")
    parser.add_argument("--model", type=Path, help="also play the scripted session on this model directory")
    parser.add_argument("--delay", type=float, default=1.0, help="ball_return_delay, s (default: %(default)s)")
    args = parser.parse_args(argv)
    try:
        data_figures(args.data, args.split)
        if args.lead:
            lead_figures(args.data, args.split, args.subset or None)
        if args.model:
            served_figures(args.model, args.delay)
    except UserError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
