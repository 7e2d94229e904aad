"""`smgdiff render ...`: pictures of motion people can look at."""
from pathlib import Path

from ..data.soccerx import UnusableClip, read_clip_in_tree
from ..errors import UserError
from ..motion.features import foot_ball_contacts, foot_ground_contacts
from ..render.figure import Track
from ..render.output import DEFAULT_STRIP_FRAMES, OUTPUT_SUFFIXES, render_frames
from .options import add_group


def register(commands):
    render_commands = add_group(commands, "render", "draw motion as an animated GIF or a PNG frame strip",
                                "Draw motion as stick figures: per track a side view and a top view that "
                                "follow the pelvis at a fixed scale (grid lines every metre), the ball at its "
                                "real size, feet on the ground and on the ball marked. Left limbs are blue, "
                                "right limbs orange.")
    clip = render_commands.add_parser(
        "clip", help="render one Soccer-X clip file",
        description="Render one Soccer-X clip file (.pt). OUT.gif plays it in real time (with "
                    "--stride K every K-th frame is kept and shown K times as long); OUT.png is a "
                    "strip of --strip evenly spaced frames. Example: smgdiff render clip "
                    "DATA/clip/Part1/NAME.pt --out NAME.gif --start 30 --frames 90")
    clip.add_argument("file", metavar="FILE", type=Path, help="a Soccer-X clip file (.pt)")
    clip.add_argument("--out", metavar="OUT", type=Path, required=True,
                      help="the picture to write: a .gif (animation) or a .png (frame strip)")
    clip.add_argument("--start", metavar="S", type=int, default=0, help="first frame to draw (default 0)")
    clip.add_argument("--frames", metavar="N", type=int,
                      help="how many frames to draw from --start (default: to the end of the clip)")
    clip.add_argument("--stride", metavar="K", type=int,
                      help="GIF only: keep every K-th frame, for smaller files (default 1)")
    clip.add_argument("--strip", metavar="K", type=int,
                      help="PNG only: how many evenly spaced frames the strip shows "
                           f"(default {DEFAULT_STRIP_FRAMES})")
    clip.set_defaults(run=run_clip)


def _check_options(args):
    suffix = args.out.suffix.lower()
    if suffix not in OUTPUT_SUFFIXES:
        raise UserError(f"--out {args.out}: give a .gif (animation) or a .png (frame strip) name")
    if suffix == ".png" and args.stride is not None:
        raise UserError("--stride is for GIF output; for a PNG strip choose its frame count with --strip")
    if suffix == ".gif" and args.strip is not None:
        raise UserError("--strip is for PNG output; for a smaller GIF use --stride")
    for option in ("start", "frames", "stride", "strip"):
        value, least = getattr(args, option), 0 if option == "start" else 1
        if value is not None and value < least:
            raise UserError(f"--{option} must be at least {least}, got {value}")
    if not args.file.is_file():
        raise UserError(f"{args.file}: no such file; give the path of a Soccer-X clip file (.pt)")
    if args.file.suffix != ".pt":
        raise UserError(f"{args.file}: not a Soccer-X clip file; those end in .pt")


def run_clip(args) -> int:
    _check_options(args)
    try:
        clip = read_clip_in_tree(args.file)
    except UnusableClip as error:
        raise UserError(f"cannot render {error}") from None
    if args.start >= clip.frames:
        raise UserError(f"--start {args.start} is past the end of {args.file.name} "
                        f"({clip.frames} frames, 0 to {clip.frames - 1})")
    end = clip.frames if args.frames is None else min(args.start + args.frames, clip.frames)
    # Contacts from the whole clip: the foot speed test needs the frame before --start.
    joints = clip.joint_positions()
    foot_ground = foot_ground_contacts(joints)
    foot_ball = foot_ball_contacts(joints, clip.ball_position, foot_ground)
    shown = slice(args.start, end)
    track = Track(joints[shown], clip.ball_position[shown], clip.name, clip.skill,
                  foot_ground[shown], foot_ball[shown])
    title = f"{args.file}  frames {args.start}-{end - 1} of {clip.frames}"
    out = render_frames(track, args.out, title=title, stride=args.stride or 1,
                        strip=args.strip or DEFAULT_STRIP_FRAMES, first_frame=args.start, progress=True)
    print(f"wrote {out} ({out.stat().st_size / 1024:.0f} KiB)")
    return 0
