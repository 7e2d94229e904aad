"""`smgdiff sample`: roll a model out along a test clip's trajectory and draw it beside the truth."""
from pathlib import Path

import torch

from ..data.lookup import clip_of_skill, find_clip
from ..data.soccerx import UnusableClip
from ..errors import UserError
from ..eval.features import EVALUATOR_FILE, Evaluator
from ..eval.reading import format_readings, read_clip
from ..models.diffusion import ALLOWED_STEPS
from ..models.pipeline import Pipeline
from ..models.rollout import rollout
from ..motion.cleanup import CleanupConfig
from ..motion.clip import Clip
from ..motion.features import decode_features, encode_clip, foot_ball_contacts, foot_ground_contacts
from ..motion.trajectory import trajectory_from_features
from ..motion.window import FUTURE, PAST
from ..render import Track, render_frames
from ..render.output import OUTPUT_SUFFIXES
from ..skills import SKILL_INDEX, SKILLS
from .options import add_ball_rule, add_contact_guidance, add_data, add_model, add_no_cleanup, add_seed, add_skill_guidance, \
    contact_guidance, skill_guidance

MAX_FRAMES = 300     # default length cap: 10 s, a GIF that still opens quickly
DEFAULT_EVALUATOR = Path("models/eval")


def register(commands):
    sample = commands.add_parser(
        "sample", help="generate motion along a clip's trajectory, drawn beside the ground truth",
        description="Roll the motion model out autoregressively along a clip's true trajectory: start "
                    "from the clip's first 10 frames, generate 45 frames, keep the first K, slide the "
                    "past window and repeat until N frames. Writes OUT.gif (animation) or OUT.png "
                    "(frame strip) with the generated motion and the ground truth side by side.",
        epilog="Examples: smgdiff sample --model models/demo --data data/builtin "
               "--clip synth_000001_trick --out trick.gif; smgdiff sample --model models/demo "
               "--data data/builtin --skill shoot --out shoot.gif")
    add_model(sample)
    add_data(sample)
    which = sample.add_mutually_exclusive_group(required=True)
    which.add_argument("--skill", choices=SKILLS,
                       help="the first test-player clip of this skill (the data's manifest names the test players)")
    which.add_argument("--clip", metavar="ID",
                        help="clip name: its file name without .pt (test players' clips show "
                             "motion the model has not seen)")
    sample.add_argument("--out", metavar="OUT", type=Path, required=True, help="a .gif or .png to write")
    sample.add_argument("--frames", metavar="N", type=int,
                        help=f"frames to show, the first 10 copied from the clip; at most the clip's "
                             f"length (default: that, capped at {MAX_FRAMES})")
    sample.add_argument("--keep", metavar="K", type=int, default=15,
                        help=f"frames kept of each {FUTURE} generated (default 15)")
    add_seed(sample)
    add_contact_guidance(sample)
    add_skill_guidance(sample)
    sample.add_argument("--model-ball", action="store_true",
                        help="draw the model's own ball rows instead of the ball as the server plays it (the "
                             "default: see --ball-rule)")
    add_ball_rule(sample)
    add_no_cleanup(sample, "show")
    sample.add_argument("--steps", metavar="T", type=int, choices=ALLOWED_STEPS,
                        help="denoising steps (default: the model's, 8)")
    sample.add_argument("--trajectory", choices=("true", "tgm"), default="true",
                        help="follow the clip's true trajectory (default), or let the TGM generate "
                             "each trajectory from the true one's waypoints")
    sample.add_argument("--evaluator", metavar="DIR", type=Path,
                        help=f"after writing, print how this skill classifier reads the generated clip and the "
                             f"truth (share of its windows taken for the clip's skill, as the evaluation counts "
                             f"them), with foot slide and how often the ball sits on a foot (default: "
                             f"{DEFAULT_EVALUATOR} when it holds {EVALUATOR_FILE})")
    sample.add_argument("--no-reading", action="store_true", help="skip that reading")
    sample.set_defaults(run=run_sample)


def check_options(args):
    if args.out.suffix.lower() not in OUTPUT_SUFFIXES:
        raise UserError(f"--out {args.out}: give a .gif (animation) or a .png (frame strip) name")
    if args.frames is not None and args.frames <= PAST:
        raise UserError(f"--frames must be more than {PAST} (the first {PAST} are the clip's own), got {args.frames}")
    if not 1 <= args.keep <= FUTURE:
        raise UserError(f"--keep must be in 1..{FUTURE}, got {args.keep}")


def truth_track(clip: Clip, frames: int) -> Track:
    joints = clip.joint_positions()
    foot_ground = foot_ground_contacts(joints)
    foot_ball = foot_ball_contacts(joints, clip.ball_position, foot_ground)
    return Track(joints[:frames], clip.ball_position[:frames], "ground truth", clip.skill,
                 foot_ground[:frames], foot_ball[:frames])


def generated_track(features: torch.Tensor, clip: Clip) -> Track:
    """Decoded generated features; the ball shows where w_b > 0, contacts are the model's labels."""
    decoded = decode_features(features, clip.skeleton)
    return Track(decoded.joints, decoded.ball, "generated", clip.skill, decoded.foot_ground, decoded.foot_ball)


def reading_evaluator(args) -> Evaluator | None:
    """The evaluator that reads the sample: --evaluator's (an error if it is not one), else the
    shipped one when it is there; None with --no-reading or none found."""
    if args.no_reading:
        return None
    if args.evaluator is not None:
        return Evaluator.load(args.evaluator)
    return Evaluator.load(DEFAULT_EVALUATOR) if (DEFAULT_EVALUATOR / EVALUATOR_FILE).is_file() else None


def print_reading(evaluator: Evaluator | None, generated: torch.Tensor, truth: torch.Tensor, clip: Clip) -> None:
    """How `evaluator` reads the generated features [F, 160] and the clip's own `truth` [F, 160]."""
    if evaluator is None:
        print(f"no evaluator at {DEFAULT_EVALUATOR}: pass --evaluator DIR to see how the sample reads")
        return
    frames = generated.shape[0]
    try:
        readings = {"generated": read_clip(evaluator, generated, clip.skeleton),
                    "ground truth": read_clip(evaluator, truth, clip.skeleton)}
    except ValueError:
        print(f"{frames} frames hold no {evaluator.window}-frame evaluator window after the first {PAST}: "
              f"nothing to read (ask for more --frames)")
        return
    print(f"the evaluator's reading of frames {PAST}-{frames - 1} ({readings['generated'].windows} windows of "
          f"{evaluator.window} frames):")
    print(format_readings(readings, clip.skill))


def run_sample(args) -> int:
    check_options(args)
    evaluator = reading_evaluator(args)
    guidance = contact_guidance(args)
    pipeline = Pipeline.load(args.model, steps=args.steps, contact_guidance=guidance, skill_guidance=skill_guidance(args))
    if not args.data.is_dir():
        raise UserError(f"--data {args.data} is not a folder; pass a Soccer-X folder (holding clip/Part1, ...)")
    try:
        clip = find_clip(args.data, args.clip or clip_of_skill(args.data, args.skill))
    except UnusableClip as error:
        raise UserError(f"cannot sample {error}") from None
    if clip.frames <= PAST:
        raise UserError(f"clip {clip.name} has {clip.frames} frames; sampling needs more than {PAST}")
    frames = min(args.frames or MAX_FRAMES, clip.frames)
    print(f"sampling {clip.name} ({clip.skill}, player {clip.player or 'unnamed'}): {frames} frames")
    features = encode_clip(clip)[None]
    generator = torch.Generator(pipeline.device).manual_seed(args.seed)
    generated = rollout(pipeline, features[:, :PAST], trajectory_from_features(features),
                        torch.tensor([SKILL_INDEX[clip.skill]]), frames, args.keep, generator,
                        use_tgm=args.trajectory == "tgm", progress=True,
                        cleanup=None if args.no_cleanup else CleanupConfig(), skeleton=clip.skeleton,
                        played_ball=not args.model_ball, ball_start=clip.ball_position[PAST - 1][None].float(),
                        ball_rule=args.ball_rule)[0]
    ball_note = ", the model's own ball" if args.model_ball else f", {args.ball_rule} ball"
    title = (f"{clip.name}: {frames} frames, keep {args.keep} of {FUTURE}, {pipeline.sampler.schedule.steps} "
             f"steps, seed {args.seed}, {args.trajectory} trajectory, "
             f"CGM {'off' if guidance is None else 'on ' + guidance.describe_skills()}, "
             f"skill guidance {pipeline.describe_skill_guidance()}, "
             f"cleanup {'off' if args.no_cleanup else 'on'}{ball_note}")
    out = render_frames([generated_track(generated, clip), truth_track(clip, frames)], args.out,
                        title=title, progress=True)
    print(f"wrote {out} ({out.stat().st_size / 1024:.0f} KiB)")
    if not args.no_reading:
        print_reading(evaluator, generated, features[0, :frames], clip)
    return 0
