"""`smgdiff data ...`: dataset tools. `check` loads a Soccer-X folder and says what is in it."""
import json
import sys
from pathlib import Path

import torch

from ..motion.clip import BALL_RADIUS, FPS
from ..motion.features import (ContactParams, ball_control_weight, ball_velocity, foot_ball_contacts,
                               foot_ground_contacts, frame_displacement)
from ..progress import Progress
from ..skeleton import FOOT_JOINTS
from ..skills import SKILLS
from ..data.soccerx import read_tree
from .options import add_group
from .synth import print_skill_counts, register_synth


def register(commands):
    data_commands = add_group(commands, "data", "dataset tools: make the built-in dataset, check a Soccer-X folder",
                              "Dataset tools. A dataset is a Soccer-X folder: <DIR>/clip/Part1 ... PartK, "
                              "one torch file per clip.")
    register_synth(data_commands)
    register_check(data_commands)


def register_check(data_commands):
    check = data_commands.add_parser(
        "check", help="load a Soccer-X folder and print what is in it",
        description="Load every clip under DIR/clip/Part*/ and print clip and frame counts per "
                    "skill, every skipped or broken file with its reason, and sanity figures of "
                    "the ground truth: foot slide during ground contact, contact rates, ball "
                    "speeds and the ball's lowest height. Exits with status 1 when no clip is "
                    "usable.")
    check.add_argument("folder", metavar="DIR", type=Path, help="the dataset folder (holds clip/)")
    check.add_argument("--json", metavar="OUT", type=Path,
                       help="also write the counts, reasons and figures to this JSON file")
    check.set_defaults(run=run_check)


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


def _skill_counts(clips) -> dict:
    counts = {skill: {"clips": 0, "frames": 0} for skill in SKILLS}
    for clip in clips:
        counts[clip.skill]["clips"] += 1
        counts[clip.skill]["frames"] += clip.frames
    return counts


def _print_figures(figures: dict):
    speed = figures["ball_speed_m_per_s"]
    slide = figures["foot_slide_cm_per_frame"]
    print(f"\nsanity figures (ground truth, {FPS} fps):")
    print("  foot slide during ground contact  "
          + (f"{slide:.3f} cm/frame (mean horizontal step of the 4 foot joints)" if slide is not None
             else "no foot-ground contact at all"))
    print(f"  frames with foot-ground contact   {100 * figures['foot_ground_contact_rate']:.1f} %")
    print(f"  frames with foot-ball contact     {100 * figures['foot_ball_contact_rate']:.1f} %")
    print(f"  frames with w_b > 0               {100 * figures['ball_controlled_rate']:.1f} %")
    print(f"  ball speed, m/s                   min {speed['min']:.2f}  median {speed['median']:.2f}  "
          f"p99 {speed['p99']:.2f}  max {speed['max']:.2f}")
    print(f"  ball lowest height                {figures['ball_lowest_height_m']:.3f} m in "
          f"{figures['ball_lowest_clip']} (ball radius {BALL_RADIUS} m)")


def run_check(args) -> int:
    report = read_tree(args.folder)
    counts = _skill_counts(report.clips)
    print(f"{args.folder}: {len(report.clips)} usable clips, {len(report.skipped)} skipped, "
          f"{len(report.broken)} broken\n")
    print_skill_counts(counts)
    for line in report.unusable_lines(args.folder):
        print(("\n" if not line.startswith(" ") else "") + line)
    figures = sanity_figures(report.clips) if report.clips else None
    if figures is not None:
        _print_figures(figures)
    if args.json:
        listed = {title: [{"file": str(path.relative_to(args.folder)), "reason": reason} for path, reason in files]
                  for title, files in (("skipped", report.skipped), ("broken", report.broken))}
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"skills": counts, **listed, "figures": figures}, indent=2) + "\n")
    if not report.clips:
        print(f"smgdiff: no usable clip in {args.folder}; see the reasons above", file=sys.stderr)
        return 1
    return 0
