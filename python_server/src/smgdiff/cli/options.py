"""Options that several commands share, each declared once: one name, one help text, one default.

The commands take what the user typed and hand the layers below plain values and config objects
(GuidanceConfig, SkillGuidance); nothing below this package sees argparse.
"""
import argparse
import os
from pathlib import Path

import torch

from ..errors import UserError
from ..models.batching import BATCH_SIZES
from ..models.fastpath import EXECUTION_PATHS, default_execution
from ..models.guidance import GuidanceConfig
from ..models.pipeline import SkillGuidance, check_skill_guidance
from ..motion.played_ball import BALL_RULES, DEFAULT_BALL_RULE
from ..skills import SKILLS

DEFAULT_MODEL = Path("models/demo")
DEFAULT_DATA = Path("data/builtin")


def add_group(commands, name: str, help: str, description: str):
    """A command made of subcommands (`smgdiff bench model|server|train`); returns where they go."""
    parser = commands.add_parser(name, help=help, description=description)
    return parser.add_subparsers(dest=f"{name}_command", metavar="SUBCOMMAND", required=True)


def add_model(parser) -> None:
    parser.add_argument("--model", metavar="DIR", type=Path, default=DEFAULT_MODEL,
                        help=f"model folder with trajectory.pt and motion.pt (default {DEFAULT_MODEL})")


def add_data(parser) -> None:
    parser.add_argument("--data", metavar="DIR", type=Path, default=DEFAULT_DATA,
                        help=f"a Soccer-X folder (holds clip/Part*/; default {DEFAULT_DATA}, the built-in set "
                             "`make data` writes)")


def add_seed(parser) -> None:
    parser.add_argument("--seed", metavar="S", type=int, default=0, help="random seed (default 0)")


def add_threads(parser) -> None:
    parser.add_argument("--threads", metavar="T", type=int,
                        help="torch intra-op threads (default: torch's choice, OMP_NUM_THREADS if set, else one "
                             "per core)")


def apply_threads(args) -> int:
    """Sets torch's intra-op threads from `--threads` (when given); returns the count in use."""
    if args.threads is not None:
        if args.threads < 1:
            raise UserError(f"--threads must be at least 1, got {args.threads}")
        torch.set_num_threads(args.threads)
    return torch.get_num_threads()


def add_ball_rule(parser) -> None:
    parser.add_argument("--ball-rule", choices=BALL_RULES, default=DEFAULT_BALL_RULE,
                        help=f"how the ball is played (default {DEFAULT_BALL_RULE}: free-ball physics always moves it "
                             "and the model touches it only where a foot is at it; carried: the model's own ball "
                             "while it has it, physics once it lets go; python_server/docs/ball-physics.md has the "
                             "measurements)")


def add_no_cleanup(parser, what: str) -> None:
    """--no-cleanup; `what` says what the command does with the frames ("send", "show")."""
    parser.add_argument("--no-cleanup", action="store_true",
                        help=f"{what} the model's raw frames, without the motion cleanup (seam inertialization, "
                             "pose and ball smoothing, foot lock) that `smgdiff serve` applies by default")


def add_no_guidance(parser) -> None:
    parser.add_argument("--no-guidance", action="store_true",
                        help="sample without contact guidance (CGM; default: with it, as the server does)")


def add_contact_guidance(parser, can_turn_off: bool = True) -> None:
    """`--contact-guidance-skills S,..`, and `--no-guidance` where it can be turned off."""
    if can_turn_off:
        add_no_guidance(parser)
    parser.add_argument("--contact-guidance-skills", metavar="S,..", type=contact_guidance_skills,
                        help="the skills whose generations contact guidance guides, comma-separated, or 'all' "
                             "(default: every skill but the dribble, chosen on the validation players; 'all' is the paper's rule)")


def contact_guidance_skills(text: str) -> tuple:
    """`shoot,trick` -> ("shoot", "trick"); "all" -> every skill."""
    names = tuple(name.strip() for name in text.split(",") if name.strip())
    if names == ("all",):
        return SKILLS
    if not names:
        raise argparse.ArgumentTypeError("give the skills to guide, comma-separated, or all")
    try:
        return GuidanceConfig(skills=names).skills
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"{error} (or all)") from None


def contact_guidance(args) -> GuidanceConfig | None:
    """The GuidanceConfig of `add_contact_guidance`'s options (None: --no-guidance)."""
    if getattr(args, "no_guidance", False):
        return None
    return GuidanceConfig() if args.contact_guidance_skills is None else GuidanceConfig(skills=args.contact_guidance_skills)


def _checked(hint: str = "", **setting) -> None:
    """check_skill_guidance for one command-line value, its error (and `hint`) as argparse's."""
    try:
        check_skill_guidance(**setting)
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"{error}{hint}") from None


def skill_guidance_weight(text: str) -> float:
    value = float(text)
    _checked(weight=value)
    return value


def skill_names(text: str) -> tuple:
    """`shoot,trick` -> ("shoot", "trick"); "all" or "" -> () (every skill)."""
    names = tuple(name.strip() for name in text.split(",") if name.strip())
    if names == ("all",):
        return ()
    _checked(" (or all)", skills=names)
    return names


def guidance_share(text: str) -> float:
    value = float(text)
    _checked(share=value)
    return value


def add_skill_guidance(parser) -> None:
    """`--skill-guidance W`, `--skill-guidance-skills S,..` and `--skill-guidance-share F` for the
    commands that sample (serve, sample, eval, bench model) and for `models ship`."""
    parser.add_argument("--skill-guidance", metavar="W", type=skill_guidance_weight,
                        help="classifier-free guidance weight on the skill: 1 turns it off, more makes each "
                             "skill more itself and costs one more denoiser pass per guided step (default: "
                             "the model's own, in its card)")
    parser.add_argument("--skill-guidance-skills", metavar="S,..", type=skill_names,
                        help="the skills that get skill guidance, comma-separated, or 'all' (default: the model's own)")
    parser.add_argument("--skill-guidance-share", metavar="F", type=guidance_share,
                        help="the share of the denoising steps, the noisiest first, that skill guidance runs on, "
                             "in (0, 1] (default: the model's own)")


def skill_guidance(args) -> SkillGuidance:
    """The SkillGuidance of `add_skill_guidance`'s options (a field not given: the model's own)."""
    return SkillGuidance(args.skill_guidance, args.skill_guidance_skills, args.skill_guidance_share)


def add_execution(parser, several: bool = False) -> None:
    """`--execution PATH` (`several`: one or more, a benchmark's side by side)."""
    parser.add_argument("--execution", choices=EXECUTION_PATHS, nargs="+" if several else None, metavar="PATH",
                        help=("execution paths, side by side, each on its own server process: " if several else "")
                             + "how the network passes run: eager; padded (padded to the fixed batch sizes "
                             f"{' '.join(map(str, BATCH_SIZES))}; on a GPU replayed from CUDA graphs); compile (padded "
                             "and torch.compile, every batch size compiled at start, tens of seconds each on a CPU, "
                             f"less from Inductor's cache). Default: {default_execution('cpu')} on a CPU (measured "
                             f"fastest served), {default_execution('cuda')} on a GPU")


def executions(args, device: str) -> tuple:
    """The distinct paths `--execution` names (one, unless `several`), or the default on `device`."""
    if not args.execution:
        return (default_execution(device),)
    return tuple(dict.fromkeys(args.execution if isinstance(args.execution, list) else [args.execution]))


def add_device(parser, graphs_choices=("on", "off")) -> None:
    """`--device cpu|cuda` and `--cuda-graphs` (`graphs_choices`: a benchmark adds "both")."""
    parser.add_argument("--device", choices=("cpu", "cuda"), default="cpu",
                        help="where the network passes run (default cpu; cuda: the first CUDA GPU torch sees, "
                             "the rest of each generation stays on the CPU)")
    parser.add_argument("--cuda-graphs", choices=graphs_choices, default="on",
                        help="with --device cuda on a padded path (padded, compile): replay each fixed batch "
                             "size's network passes from a CUDA graph captured at start (default on)"
                             + ("; both: time each path with and without" if "both" in graphs_choices else ""))


def check_device(args) -> str:
    """`--device`, or a UserError saying what was asked and what torch found when it asks for a
    GPU that is not there."""
    if args.device == "cuda" and not torch.cuda.is_available():
        if torch.version.cuda is None:
            found = f"this torch ({torch.__version__}) is built without CUDA"
        else:
            found = f"torch {torch.__version__} (built for CUDA {torch.version.cuda}) finds no CUDA GPU"
            visible = os.environ.get("CUDA_VISIBLE_DEVICES")
            found += f" (CUDA_VISIBLE_DEVICES={visible!r})" if visible is not None else ""
        raise UserError(f"--device cuda asks for a CUDA GPU, but {found}; use --device cpu")
    return args.device
