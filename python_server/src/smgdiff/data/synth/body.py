"""Whole-body pose from the root path and the foot tracks: pelvis, legs by IK, spine, arms.

The legs are solved by two-bone IK to the foot tracks, so a planted foot stays exactly where it
was put. The pelvis is lowered where a leg could not reach otherwise. The pelvis bobs with the
gait, leans into speed, acceleration and turns, and twists with the legs; the chest counter-
rotates; the arms swing against the legs (derived from where the feet actually are).
"""
from dataclasses import dataclass

import numpy as np

from ...skeleton import JOINT_INDEX, NUM_JOINTS
from .gait import FOOT_HEIGHT, FootTrack, Step, cadence
from .path import Path
from .players import Player

J = JOINT_INDEX
ARM_DOWN = -1.25   # shoulder roll that brings a T-pose arm down beside the body, radians
ARM_UP = 1.15      # the same, arm raised above the shoulder


def rot_x(a):
    a = np.asarray(a, float)
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack([o, z, z, z, c, -s, z, s, c], -1).reshape(a.shape + (3, 3))


def rot_y(a):
    a = np.asarray(a, float)
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack([c, z, s, z, o, z, -s, z, c], -1).reshape(a.shape + (3, 3))


def rot_z(a):
    a = np.asarray(a, float)
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack([c, -s, z, s, c, z, z, z, o], -1).reshape(a.shape + (3, 3))


def _unit(v):
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)


def _bone_frame(bone, hinge):
    """Orthonormal frame with columns hinge, bone, hinge x bone."""
    return np.stack([hinge, bone, np.cross(hinge, bone)], -1)


def _rest_frame(offset):
    bone = _unit(offset)
    x = np.array([1.0, 0.0, 0.0])
    return _bone_frame(bone, _unit(x - (x @ bone) * bone))


@dataclass
class BodyStyle:
    """Per-frame overlays a skill script sets on top of the locomotion defaults."""

    arm_raise: np.ndarray       # [N, 2] 0 = arms swing, 1 = raised (left, right)
    arm_balance: np.ndarray     # [N, 2] 1 = held out to the side for balance
    pelvis_offset: np.ndarray   # [N] added to the pelvis height (crouch < 0)
    lean_offset: np.ndarray     # [N] added forward lean, radians (lean back < 0)
    root_offset: np.ndarray     # [N, 2] added to the root x/z (weight shifts)
    root_height: np.ndarray     # [N] absolute pelvis height where finite (jump flight)

    @staticmethod
    def neutral(frames: int) -> "BodyStyle":
        return BodyStyle(np.zeros((frames, 2)), np.zeros((frames, 2)), np.zeros(frames), np.zeros(frames),
                         np.zeros((frames, 2)), np.full(frames, np.nan))


def standing_height(bone_scale: float) -> float:
    """Pelvis height standing with the feet flat and the knees slightly soft."""
    return 0.95 * bone_scale + FOOT_HEIGHT - 0.025


def _step_phase(frames: int, steps: list[Step]) -> np.ndarray:
    """0 at each landing, rising to 1 at the next landing of either foot; 0 while standing still."""
    lands = np.array(sorted(s.land for s in steps))
    phase = np.zeros(frames)
    if len(lands) < 2:
        return phase
    t = np.arange(frames, dtype=float)
    index = np.searchsorted(lands, t, side="right") - 1
    inside = (index >= 0) & (index < len(lands) - 1)
    gap = lands[np.minimum(index + 1, len(lands) - 1)] - lands[np.maximum(index, 0)]
    inside &= gap < 30  # a pause of a second or more is standing, not a gait cycle
    phase[inside] = (t[inside] - lands[index[inside]]) / gap[inside]
    return phase


def solve_pose(path: Path, feet: list[FootTrack], steps: list[Step], offsets: np.ndarray, player: Player,
               style: BodyStyle) -> tuple[np.ndarray, np.ndarray, dict]:
    """Root translation [N, 3], local rotation matrices [N, 24, 3, 3] and solver diagnostics."""
    n = path.frames
    speed = path.speed
    forward = path.forward(np.arange(n))
    forward_speed = (path.velocity[:, 0] * forward[:, 0] + path.velocity[:, 1] * forward[:, 2])
    forward_accel = np.gradient(forward_speed) * 30.0

    # How far ahead of the pelvis each foot is, along the facing direction: drives twist and arms.
    root_ground = np.stack([path.position[:, 0], np.zeros(n), path.position[:, 1]], -1)
    reach = [((f.position - root_ground) * forward).sum(-1) for f in feet]
    step_length = np.maximum(speed / np.array([cadence(v, player) for v in speed]), 0.3)
    legs_apart = np.clip((reach[1] - reach[0]) / step_length, -1.0, 1.0)  # + when the right foot leads

    twist = 0.14 * legs_apart * np.clip(speed / 2.0, 0.0, 1.0)
    lean = player.lean * np.clip(0.03 + 0.022 * forward_speed + 0.02 * forward_accel, -0.2, 0.35) + style.lean_offset
    roll = -0.6 * np.arctan(speed * path.turn_rate / 9.81).clip(-0.5, 0.5)
    pelvis = rot_y(path.facing + twist) @ rot_x(lean * 0.6) @ rot_z(roll)

    walk_run = np.clip((speed - 1.8) / 0.8, 0.0, 1.0)
    phase = _step_phase(n, steps)
    duty = np.interp(speed, [0.0, 1.5, 2.3, 4.0, 7.0], [0.66, 0.6, 0.42, 0.36, 0.3])
    bob = (1 - walk_run) * (-0.022 * np.cos(2 * np.pi * phase)) + walk_run * (-0.035 * np.cos(2 * np.pi * (phase - duty)))
    bob *= (phase > 0) * player.bone_scale
    height = standing_height(player.bone_scale) - np.interp(speed, [0.0, 2.0, 7.0], [0.0, 0.02, 0.06]) + bob + style.pelvis_offset
    height = np.where(np.isfinite(style.root_height), style.root_height, height)

    root_xz = path.position + style.root_offset
    foot_rotation = [rot_y(f.yaw) @ rot_x(f.pitch) for f in feet]
    ankle_target = [f.position - (r @ offsets[J[foot]])
                    for f, r, foot in zip(feet, foot_rotation, ("l_foot", "r_foot"))]

    thigh = np.linalg.norm(offsets[J["l_knee"]])
    shin = np.linalg.norm(offsets[J["l_ankle"]])
    longest = (thigh + shin) * 0.997
    # A swinging foot the planned path leaves too far from its hip is drawn in towards it (the knee
    # folds, as a runner's heel comes up behind); only planted feet may lower the pelvis.
    nominal_root = np.stack([root_xz[:, 0], height, root_xz[:, 1]], -1)
    for hip, ankle, track in zip(("l_hip", "r_hip"), ankle_target, feet):
        hip_position = nominal_root + pelvis @ offsets[J[hip]]
        reach_vector = ankle - hip_position
        distance = np.linalg.norm(reach_vector, axis=-1)
        pull = ~track.planted & (distance > 0.95 * longest)
        ankle[pull] = hip_position[pull] + reach_vector[pull] * (0.95 * longest / distance[pull])[:, None]
        ankle[:, 1] = np.maximum(ankle[:, 1], FOOT_HEIGHT + 0.04)

    # Lower the pelvis where a planted leg would have to stretch past its length.
    limit = np.full(n, np.inf)
    for hip, ankle in zip(("l_hip", "r_hip"), ankle_target):
        hip_offset = pelvis @ offsets[J[hip]]
        dx = ankle[:, 0] - (root_xz[:, 0] + hip_offset[:, 0])
        dz = ankle[:, 2] - (root_xz[:, 1] + hip_offset[:, 2])
        limit = np.minimum(limit, ankle[:, 1] + np.sqrt(np.maximum(longest**2 - dx * dx - dz * dz, 0.0)) - hip_offset[:, 1])
    deficit = np.maximum(height - limit, 0.0)
    # Dip smoothly ahead of the frames that need it rather than by a sudden drop.
    widened = np.array([deficit[max(0, i - 4): i + 5].max() for i in range(n)])
    kernel = np.exp(-0.5 * (np.arange(-6, 7) / 2.5) ** 2)
    smoothed = np.convolve(np.pad(widened, 6, mode="edge"), kernel / kernel.sum(), mode="valid")
    height = np.minimum(height - smoothed, limit)
    root = np.stack([root_xz[:, 0], height, root_xz[:, 1]], -1)

    local = np.repeat(np.eye(3)[None, None], n, 0).repeat(NUM_JOINTS, 1)
    local[:, 0] = pelvis
    stretched = np.zeros(n, bool)
    for side, (hip, knee, ankle, foot) in enumerate((("l_hip", "l_knee", "l_ankle", "l_foot"),
                                                     ("r_hip", "r_knee", "r_ankle", "r_foot"))):
        hip_position = root + pelvis @ offsets[J[hip]]
        to_ankle = ankle_target[side] - hip_position
        distance = np.linalg.norm(to_ankle, axis=-1)
        stretched |= distance > (thigh + shin) * 0.9995
        distance = np.clip(distance, abs(thigh - shin) + 1e-3, (thigh + shin) * 0.9995)
        down = _unit(to_ankle)
        pole = _unit(rot_y(feet[side].yaw)[..., :, 2] + forward)
        bend = _unit(pole - (pole * down).sum(-1, keepdims=True) * down)
        cos_knee = (thigh**2 + distance**2 - shin**2) / (2 * thigh * distance)
        knee_position = hip_position + thigh * (down * cos_knee[:, None] + bend * np.sqrt(1 - cos_knee**2)[:, None])
        ankle_position = hip_position + down * distance[:, None]
        hinge = _unit(np.cross(bend, down))
        thigh_global = _bone_frame(_unit(knee_position - hip_position), hinge) @ _rest_frame(offsets[J[knee]]).T
        shin_global = _bone_frame(_unit(ankle_position - knee_position), hinge) @ _rest_frame(offsets[J[ankle]]).T
        local[:, J[hip]] = np.swapaxes(pelvis, -1, -2) @ thigh_global
        local[:, J[knee]] = np.swapaxes(thigh_global, -1, -2) @ shin_global
        local[:, J[ankle]] = np.swapaxes(shin_global, -1, -2) @ foot_rotation[side]

    chest_lean = lean * 0.4 / 3
    for spine in ("spine1", "spine2", "spine3"):
        local[:, J[spine]] = rot_y(-twist * 0.4) @ rot_x(chest_lean)
    local[:, J["neck"]] = rot_x(-lean * 0.35)
    local[:, J["head"]] = rot_y(-twist * 0.3) @ rot_x(-lean * 0.25)

    swing_amplitude = player.arm_swing * np.interp(speed, [0.0, 1.5, 4.0, 7.0], [0.04, 0.35, 0.7, 0.9])
    elbow_flex = np.interp(speed, [0.0, 1.5, 3.0, 7.0], [0.25, 0.35, 1.2, 1.45])
    for side, (shoulder, elbow) in enumerate((("l_shoulder", "l_elbow"), ("r_shoulder", "r_elbow"))):
        forward_amount = legs_apart if side == 0 else -legs_apart  # opposite to the same-side leg
        raised, balance = style.arm_raise[:, side], style.arm_balance[:, side]
        roll_angle = ARM_DOWN + (ARM_UP - ARM_DOWN) * raised + (-0.3 - ARM_DOWN) * balance * (1 - raised)
        shoulder_rotation = rot_x(-swing_amplitude * forward_amount * (1 - raised)) @ rot_z(roll_angle)
        elbow_rotation = rot_y(-(elbow_flex * (1 - raised) + 0.3 * raised))
        if side == 1:  # mirror the left-side rotation across the body's midplane
            mirror = np.diag([-1.0, 1.0, 1.0])
            shoulder_rotation = mirror @ shoulder_rotation @ mirror
            elbow_rotation = mirror @ elbow_rotation @ mirror
        local[:, J[shoulder]] = shoulder_rotation
        local[:, J[elbow]] = elbow_rotation
    return root, local, {"stretched_frames": int(stretched.sum())}
