"""`smgdiff eval [contacts]`: the paper's tables, and the contact guidance comparison."""
import time
from pathlib import Path

from ..data.splits import GROUPS
from ..errors import UserError
from ..eval.ball_rules import compare_ball_rules
from ..eval.contacts import compare_contacts
from ..eval.features import EVALUATOR_FILE
from ..eval.harness import DEFAULT_SUBSET, EvalSettings, evaluate_true_trajectories, prepare
from ..eval.recorded import RECORDINGS, evaluate_recorded_inputs, recording_files
from ..eval.report import machine_info, summary_lines, write_json, write_report
from .options import (DEFAULT_DATA, DEFAULT_MODEL, add_contact_guidance, add_data, add_model, add_seed,
                      add_skill_guidance, add_threads, apply_threads, contact_guidance, skill_guidance)

EVAL_DEFAULTS = EvalSettings(model=DEFAULT_MODEL, data=DEFAULT_DATA)
SEEDS = ("true trajectories: condition i, sample s draws from its own generator seeded with "
         "numpy SeedSequence([seed, s, i]), the same for every method; recorded inputs: the controller "
         "of sample s of a recording is seeded with SeedSequence([seed, s, recording seed]), and at a "
         "reset with SeedSequence([seed, s, reset seed]); intervals: 1000 bootstrap resamples of the items "
         "drawn by a torch generator seeded 0, the same rows for every method (smgdiff.eval.scoring)")


def add_condition_options(parser, subset: int | None):
    """The options that choose the model, the data and the test conditions (both commands)."""
    add_model(parser)
    add_data(parser)
    parser.add_argument("--split", choices=GROUPS, default=EVAL_DEFAULTS.split,
                        help="whose clips the conditions come from: the held-out test players (default: what "
                             "is reported), the validation players (every tuning choice is made on them) or "
                             "the training players (to see how much is memorised)")
    parser.add_argument("--subset", metavar="N", type=int, default=subset,
                        help=f"use N segments, drawn evenly over the skills (default {subset or 'all'}; "
                             "0 for every segment)")
    add_seed(parser)
    parser.add_argument("--batch", metavar="B", type=int, default=EVAL_DEFAULTS.batch,
                        help=f"conditions per model call (default {EVAL_DEFAULTS.batch})")
    add_skill_guidance(parser)
    add_contact_guidance(parser, can_turn_off=False)
    add_threads(parser)


def register(commands):
    evaluation = commands.add_parser(
        "eval", help="the paper's metrics for SMGDiff, its ablations and baselines (eval.md, eval.json)",
        description="Evaluate the model against its ablations (w/o TGM, w/o CGM, ...), the CM baseline "
                    "(CAMDM's condition) and motion matching, all on the same conditions and noise, and "
                    "time 2/4/8/16/32 denoising steps. Protocol 1 (the paper's): segments of the chosen "
                    "split's players (test by default; validation for tuning); each method gets the first "
                    "10 frames, the skill and the waypoints of the true trajectory. Protocol 2: every "
                    "method drives the per-player controller through the recorded input streams in "
                    f"{RECORDINGS}. Every figure comes with a 95% bootstrap interval over the segments "
                    "and a mark where its paired difference from SMGDiff excludes 0; FID with its "
                    "real-against-real floor; ball physics checks. Writes OUT/eval.md (the tables) and "
                    "OUT/eval.json (every figure and interval, the split, seeds, machine, commit).",
        epilog="Example: smgdiff eval --model models/demo --data data/builtin --out reports. "
               "`smgdiff eval contacts --help` for the contact guidance comparison.")
    add_condition_options(evaluation, DEFAULT_SUBSET)
    evaluation.add_argument("--evaluator", metavar="DIR", type=Path, default=EVAL_DEFAULTS.evaluator,
                            help=f"folder with {EVALUATOR_FILE} (default {EVAL_DEFAULTS.evaluator}; "
                                 "`smgdiff train evaluator` makes one)")
    evaluation.add_argument("--cm", metavar="DIR", type=Path, default=EVAL_DEFAULTS.cm,
                            help=f"the trained CM baseline's folder (cm.pt; default {EVAL_DEFAULTS.cm}, made by "
                                 "`make train-cm`; without one there the CM row is SMGDiff's denoiser on CAMDM's "
                                 "hand-made trajectory)")
    evaluation.add_argument("--against", metavar="DIR", type=Path,
                            help="another model pair (trajectory.pt and motion.pt), run as one more row, "
                                 "'SMGDiff (DIR)', on the same conditions and noise with the same settings, so "
                                 "its paired difference from --model is marked: the check before a retrained "
                                 "pair replaces the shipped one (run it on --split validation)")
    evaluation.add_argument("--out", metavar="DIR", type=Path, default=Path("reports"),
                            help="folder for eval.md and eval.json (default reports)")
    evaluation.add_argument("--protocol", choices=("true", "recorded", "both"), default="both",
                            help="true trajectories, recorded input streams, or both (default)")
    evaluation.add_argument("--recordings", metavar="DIR", type=Path, default=RECORDINGS,
                            help=f"folder of *.jsonl recorded input streams (default {RECORDINGS})")
    evaluation.set_defaults(run=run_eval)
    subcommands = evaluation.add_subparsers(dest="eval_command", metavar="SUBCOMMAND")
    contacts = subcommands.add_parser(
        "contacts", help="foot-ball distance at contacts with and without contact guidance, and its cost",
        description="Run the full pipeline on the test players' segments without contact guidance "
                    "(CGM) and with each gradient (wrt the predicted x0, or through the denoiser wrt "
                    "x_t), step rule (dsg, polyak) and event rule (ball acceleration alone, as the paper, "
                    "or also the model's foot-ball contact label); print the mean foot-ball distance at contact "
                    "events, their number, foot slide and ms per generation, so the defaults can be "
                    "chosen from numbers. Options go after `contacts`.",
        epilog="Example: smgdiff eval contacts --model models/demo --data data/builtin")
    add_condition_options(contacts, DEFAULT_SUBSET)
    contacts.add_argument("--json", metavar="OUT", type=Path, help="also write the figures to this JSON file")
    contacts.set_defaults(run=run_contacts)
    ball = subcommands.add_parser(
        "ball", help="the ways of playing the ball (physics with the model's touches, or the model's carried ball)",
        description="Run SMGDiff as the server runs it on the chosen split's segments once per ball rule "
                    "(smgdiff.motion.played_ball: 'touches', the default: free-ball physics always moves the "
                    "ball and the model only touches it where a foot is at it; 'carried': the model's own ball "
                    "while it has it), with the same noise, and print the motion's headline figures and the ball "
                    "physics checks (ghost touches, bent flights, ball on foot per skill, strikes, the dribble's lead "
                    "ahead of the pelvis), each with its "
                    "95% interval and a mark where the paired difference from the default rule excludes 0, and "
                    "the ms the rule adds per generation. Options go after `ball`.",
        epilog="Example: smgdiff eval ball --split validation --subset 120")
    add_condition_options(ball, DEFAULT_SUBSET)
    ball.add_argument("--evaluator", metavar="DIR", type=Path, default=EVAL_DEFAULTS.evaluator,
                      help=f"folder with {EVALUATOR_FILE} (default {EVAL_DEFAULTS.evaluator})")
    ball.add_argument("--json", metavar="OUT", type=Path, help="also write the figures to this JSON file")
    ball.set_defaults(run=run_ball)


def settings_of(args) -> EvalSettings:
    if args.batch < 1:
        raise UserError(f"--batch must be at least 1, got {args.batch}")
    if args.subset is not None and args.subset < 0:
        raise UserError(f"--subset must be 0 (all) or more, got {args.subset}")
    args.threads = apply_threads(args)   # the report records the count used
    return EvalSettings(model=args.model, data=args.data, evaluator=getattr(args, "evaluator", EVAL_DEFAULTS.evaluator),
                        split=args.split, subset=args.subset or None, seed=args.seed, batch=args.batch,
                        skill_guidance=skill_guidance(args), guidance=contact_guidance(args),
                        cm=getattr(args, "cm", None), against=getattr(args, "against", None))


def run_eval(args) -> int:
    started = time.monotonic()
    settings = settings_of(args)
    if args.protocol in ("recorded", "both"):
        recording_files(args.recordings)   # missing recordings stop the run before it starts
    setup = prepare(settings)
    evaluator = setup.evaluator.meta
    options = ("model", "against", "data", "evaluator", "cm", "split", "subset", "seed", "batch", "threads", "protocol",
               "recordings", "out")
    report = {"settings": {name: str(getattr(args, name)) for name in options},
              "split": setup.split.describe(), "seeds": SEEDS, "machine": machine_info(),
              "evaluator": {"test_accuracy": evaluator["test"]["accuracy"],
                            "test_balanced_accuracy": evaluator["test"]["balanced_accuracy"],
                            "trained_on": evaluator["data"]}}
    if args.protocol in ("true", "both"):
        report["true_trajectories"] = evaluate_true_trajectories(settings, setup)
    if args.protocol in ("recorded", "both"):
        report["recorded_inputs"] = evaluate_recorded_inputs(settings, setup, args.recordings)
    report["wall_seconds"] = time.monotonic() - started
    markdown_path, json_path = write_report(report, args.out)
    print("\n".join(summary_lines(report)))
    print(f"wrote {markdown_path} and {json_path}")
    return 0


def run_contacts(args) -> int:
    figures = compare_contacts(settings_of(args))
    if args.json:
        print(f"wrote {write_json({**figures, 'machine': machine_info()}, args.json)}")
    return 0


def run_ball(args) -> int:
    figures = compare_ball_rules(settings_of(args))
    if args.json:
        print(f"wrote {write_json({**figures, 'machine': machine_info()}, args.json)}")
    return 0
