"""What `smgdiff data check` measures of a dataset: clip and frame counts per skill, and figures a
healthy dataset has in a known range (foot slide, contact rates, ball speeds and height)."""
import torch

from ..motion.features import (ContactParams, ball_control_weight, ball_velocity, foot_ball_contacts,
                               foot_ground_contacts, frame_displacement)
from ..progress import Progress
from ..skeleton import FOOT_JOINTS
from ..skills import SKILLS


def sanity_figures(clips, params: ContactParams = ContactParams()) -> dict:
    """Figures a healthy dataset has in a known range, with the contact labels of the features."""
    frames = ground_frames = ball_frames = controlled_frames = 0
    slide = contact_joint_frames = 0.0
    speeds, lowest, lowest_clip = [], float("inf"), None
    with Progress(len(clips), "measuring") as bar:
        for clip in clips:
            joints = clip.joint_positions()
            ground = foot_ground_contacts(joints, params)
            touching = foot_ball_contacts(joints, clip.ball_position, ground, params)
            weight = ball_control_weight(clip.ball_position, clip.root_translation, params.control_radius)
            horizontal_step = frame_displacement(joints[:, FOOT_JOINTS][..., [0, 2]])
            slide += float((horizontal_step * ground).sum())
            contact_joint_frames += float(ground.sum())
            ground_frames += int((ground.amax(-1) > 0).sum())
            ball_frames += int((touching.amax(-1) > 0).sum())
            controlled_frames += int((weight > 0).sum())
            frames += clip.frames
            speeds.append(ball_velocity(clip.ball_position).norm(dim=-1))
            clip_lowest = float(clip.ball_position[:, 1].min())
            if clip_lowest < lowest:
                lowest, lowest_clip = clip_lowest, clip.name
            bar.update(note=clip.name)
    speeds = torch.cat(speeds).double()
    return {
        "frames": frames,
        "foot_slide_cm_per_frame": 100 * slide / contact_joint_frames if contact_joint_frames else None,
        "foot_ground_contact_rate": ground_frames / frames,
        "foot_ball_contact_rate": ball_frames / frames,
        "ball_controlled_rate": controlled_frames / frames,
        "ball_speed_m_per_s": {"min": float(speeds.min()), "median": float(speeds.median()),
                               "p99": float(torch.quantile(speeds, 0.99)), "max": float(speeds.max())},
        "ball_lowest_height_m": lowest,
        "ball_lowest_clip": lowest_clip,
    }


def skill_counts(clips) -> dict:
    """{skill: {"clips": n, "frames": n}} of `clips`, every skill of the table listed."""
    counts = {skill: {"clips": 0, "frames": 0} for skill in SKILLS}
    for clip in clips:
        counts[clip.skill]["clips"] += 1
        counts[clip.skill]["frames"] += clip.frames
    return counts
