"""Clip assembly: phases -> path -> steps and touches -> feet, body and ball -> a Soccer-X clip."""
from dataclasses import dataclass

import numpy as np
import torch

from ...motion.clip import FPS, Clip
from ...rotations import matrix_to_axis_angle
from ...skeleton import JOINT_INDEX, Skeleton
from ...skills import SKILL_TABLE
from . import scripts
from .ball import simulate_ball
from .body import solve_pose
from .gait import foot_tracks
from .path import Segment, integrate
from .players import Player
from .scripts import Builder, Phase

ROLLING_DECELERATION = (0.5, 1.0)   # m/s^2 on grass, drawn per clip
PREROLL = FPS
FOOT_JOINT = (JOINT_INDEX["l_foot"], JOINT_INDEX["r_foot"])

# What a clip can be: a single skill (its weight in the skill table), or a transition (the clip
# is labelled with the skill it ends in, and the manifest keeps the per-frame segments). Weights
# give the default mix; their order is the order the plan draws from.
TRANSITION_WEIGHTS = {
    "stand>dribble": 0.04, "dribble>stand": 0.03, "move>stand": 0.03, "stand>move": 0.02, "shoot>celebrate": 0.04,
}
CLIP_KINDS = {**{skill.name: skill.clip_weight for skill in SKILL_TABLE}, **TRANSITION_WEIGHTS}


@dataclass
class ClipInfo:
    skill: str
    kind: str
    variant: str
    segments: list          # [(skill, start_frame, end_frame)]
    events: list            # [(what, frame)] for scripted moves
    touches: int
    stretched_frames: int   # frames where a leg could not reach its target (0 is the goal)


def _phases(kind: str, rng, player: Player, ball_at_stand: bool) -> list[Phase]:
    names = kind.split(">")
    phases = []
    for index, skill in enumerate(names):
        first, last = index == 0, index == len(names) - 1
        if skill == "move":
            phases.append(Phase("move", scripts.move_segments(rng, player, rng.uniform(5, 16) if first and last else rng.uniform(3, 7)), ball=False))
        elif skill == "dribble":
            phases.append(Phase("dribble", scripts.dribble_segments(rng, player, rng.uniform(6, 16) if first and last else rng.uniform(3, 7))))
        elif skill == "stand":
            phases.append(Phase("stand", scripts.stand_segments(rng, player, rng.uniform(3, 9) if first and last else rng.uniform(2, 5)),
                                ball=ball_at_stand and "move" not in names))
        elif skill == "trick":
            move = str(rng.choice(scripts.TRICK_MOVES))
            segments, away = scripts.trick_segments(rng, player, move)
            phase = Phase("trick", segments, variant=move)
            phase.away = away
            phases.append(phase)
        elif skill == "shoot":
            run_up = rng.random() < 0.4   # a run-up to a still ball, else a shot out of a dribble
            phase = Phase("shoot", scripts.shoot_segments(rng, player, run_up), variant="run_up" if run_up else "dribble")
            phases.append(phase)
        elif skill == "celebrate":
            variant = str(rng.choice(scripts.CELEBRATIONS))
            phases.append(Phase("celebrate", scripts.celebrate_segments(rng, player, variant), variant=variant, ball=False))
    return phases


def _script_start(phase: Phase) -> float:
    """Frame where a scripted phase's move begins: after its approach segments."""
    approach = {"trick": 2, "shoot": 1, "celebrate": 2}[phase.skill]
    return phase.start + sum(s.seconds for s in phase.segments[:approach]) * FPS


def build_clip(name: str, kind: str, player: Player, rng: np.random.Generator) -> tuple[Clip, ClipInfo]:
    ball_at_stand = rng.random() < 0.6
    phases = _phases(kind, rng, player, ball_at_stand)
    # A second of lead-in, cut off at the end, so the clip starts mid-motion with the feet and the
    # ball already in a natural rhythm (as a mocap clip cut from a longer take does).
    first = phases[0].segments[0]
    segments, frame = [Segment(PREROLL / FPS, first.speed, 0.0, first.facing_offset)], PREROLL
    for phase in phases:
        phase.start = frame
        frame += int(round(sum(s.seconds for s in phase.segments) * FPS))
        phase.end = frame
        segments += phase.segments
    first_speed = min(first.speed, player.top_speed)
    start = rng.uniform(-20, 20, size=2)
    path = integrate(segments, float(rng.uniform(-np.pi, np.pi)), player.top_speed, frame, first_speed, start)

    builder = Builder(path, player, rng)
    events, windows = [], []
    for phase in phases:
        if phase.skill == "trick":
            at = _script_start(phase)
            hook = {"stepover": scripts.do_stepover, "dragback": scripts.do_dragback, "elastico": scripts.do_elastico}[phase.variant]
            event = hook(builder, at, phase.away)
            events.append((phase.variant, int(event)))
            windows.append((int(at - 0.8 * FPS), int(event + 0.35 * FPS)))
        elif phase.skill == "shoot":
            at = _script_start(phase)
            event = scripts.do_shot(builder, at)
            events.append(("strike", int(event)))
            windows.append((int(at - 0.8 * FPS), path.frames))
        elif phase.skill == "stand":
            scripts.do_weight_shifts(builder, phase.start, phase.end)
        elif phase.skill == "celebrate" and phase.variant == "jump":
            at = _script_start(phase)
            events.append(("jump", scripts.do_jump(builder, at)))
        builder.locomote(phase.end)
    builder.locomote(path.frames + FPS)

    def dribbling(phase: Phase) -> bool:
        return phase.skill in ("dribble", "trick") or (phase.skill == "shoot" and phase.variant == "dribble")
    for phase in phases:
        if dribbling(phase):
            scripts.do_dribble_touches(builder, phase.start, phase.end, exclude=windows)
    touches = sorted(builder.touches, key=lambda t: t.frame)
    deceleration = float(rng.uniform(*ROLLING_DECELERATION))
    ball_phase = any(p.ball for p in phases)
    if touches and touches[-1].velocity is None:
        last = touches[-1]
        ends_standing = phases[-1].skill == "stand"
        heading = path.facing[last.frame]
        speed = 0.6 if ends_standing else path.speed[last.frame] + 0.8
        touches[-1].velocity = speed * np.array([np.sin(heading), 0.0, np.cos(heading)])
    incoming = None
    if touches and dribbling(phases[0]):  # the clip starts mid-dribble: the ball rolls into the first touch
        incoming = np.append(path.velocity[touches[0].frame], 0.0)[[0, 2, 1]] * 1.05
    if ball_phase:
        rest = path.ground(0) + 0.4 * path.forward(0) + 0.08 * path.left(0)
    else:  # no ball in play: it lies far off on the pitch
        away = rng.uniform(-np.pi, np.pi)
        rest = path.ground(0) + rng.uniform(25, 40) * np.array([np.sin(away), 0.0, np.cos(away)])
    rest[1] = scripts.BALL_RADIUS
    feet = foot_tracks(path.frames, builder.steps, builder.feet_at_start)
    skeleton = Skeleton.default().scaled(player.bone_scale)
    root, local, diagnostics = solve_pose(path, feet, builder.steps, skeleton.offsets.double().numpy(), player, builder.style)
    # Put each touch against the foot where the solved body really has it (IK may have drawn a
    # swinging foot in a little from its plan), so foot and ball meet exactly.
    joints, _ = skeleton.forward_kinematics(torch.from_numpy(local), torch.from_numpy(root))
    for touch in touches:
        foot_point = joints[touch.frame, FOOT_JOINT[touch.foot]].numpy()
        touch.position = scripts.ball_beside(foot_point, path.facing[touch.frame], touch.foot, touch.part)
    ball = simulate_ball(path.frames, touches, deceleration, rest_position=rest, incoming_velocity=incoming)
    keep = slice(PREROLL, None)
    poses = matrix_to_axis_angle(torch.from_numpy(local[keep])).float()
    clip = Clip(name=name, skill=phases[-1].skill, root_translation=torch.from_numpy(root[keep]).float(), poses=poses,
                ball_position=torch.from_numpy(ball.position[keep]).float(),
                ball_orientation=torch.from_numpy(ball.orientation[keep]).float(), skeleton=skeleton, player=player.player_id)
    info = ClipInfo(phases[-1].skill, kind, "+".join(p.variant for p in phases if p.variant),
                    [(p.skill, max(p.start - PREROLL, 0), p.end - PREROLL) for p in phases],
                    [(what, at - PREROLL) for what, at in events],
                    sum(t.frame >= PREROLL for t in touches), diagnostics["stretched_frames"])
    return clip, info
