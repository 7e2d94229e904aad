"""`smgdiff data ...`: dataset tools. `check` loads a Soccer-X folder and says what is in it."""
import json
import sys
from pathlib import Path

from ..data.check import sanity_figures, skill_counts
from ..data.soccerx import read_tree
from ..motion.clip import BALL_RADIUS, FPS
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
    counts = skill_counts(report.clips)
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
