"""`smgdiff train trajectory|motion|cm|evaluator`: train one stage, the CM baseline or the
evaluation's skill classifier on a Soccer-X folder."""
from dataclasses import replace
from pathlib import Path

from ..eval.features import EVALUATOR_FILE
from ..eval.training import CARD, EvaluatorSettings, train_evaluator
from ..training.distributed import distributed_from_environment
from ..training.loop import train
from ..training.recipe import load_recipe
from ..training.settings import TrainSettings
from ..training.ship import ship
from ..training.tasks import TASKS, MotionTask
from .options import add_data, add_seed

DEFAULTS = TrainSettings(kind="motion", data=Path(), out=Path())
EVALUATOR_DEFAULTS = EvaluatorSettings(data=Path(), out=Path())
DEMO_RECIPE = Path("models/demo/recipe.toml")


def add_run_options(command, file: str, defaults, lr_default: float):
    """--data, --out, --batch-size, --stride, --lr, --seed and --force: what every training command
    takes. `defaults` is the command's settings object; --lr's default None means `lr_default`."""
    add_data(command)
    command.add_argument("--out", metavar="DIR", type=Path, required=True, help=f"the folder to write {file} to")
    command.add_argument("--batch-size", metavar="B", type=int, default=defaults.batch_size,
                         help=f"windows per step (and per process under torchrun; default {defaults.batch_size})")
    command.add_argument("--stride", metavar="K", type=int, default=defaults.stride,
                         help=f"frames between training windows (default {defaults.stride})")
    command.add_argument("--lr", metavar="LR", type=float, default=defaults.lr,
                         help=f"peak learning rate (default {lr_default:g})")
    add_seed(command)
    command.add_argument("--force", action="store_true", help=f"start over even if OUT/{file} exists")


def register(commands):
    """Add `smgdiff train`; returns its KIND subparsers, where other areas add their own kinds."""
    parser = commands.add_parser(
        "train", help="train the trajectory model, the motion denoiser, the CM baseline or the evaluator",
        description="Train one of the two stages on a Soccer-X folder and write OUT/trajectory.pt or "
                    "OUT/motion.pt (or the CM baseline's OUT/cm.pt, for the evaluation): config, feature "
                    "statistics, EMA weights (used for inference) and "
                    "the training state that --resume continues. The validation loss is computed on the "
                    "validation players (the manifest's group; without one, whole performers or a hash "
                    "of the clip name: smgdiff.data.splits), never trained on. Under `torchrun --nproc_per_node=N` it trains with DistributedDataParallel "
                    "(gloo on CPU, nccl on GPU) with no other change. Train both into one OUT folder "
                    "for a model folder that sampling and the server load.",
        epilog="Example: smgdiff train trajectory --data data/builtin --out out/models && "
               "smgdiff train motion --data data/builtin --out out/models")
    kinds = parser.add_subparsers(dest="kind", metavar="KIND", required=True)
    for kind, task in TASKS.items():
        register_kind(kinds, kind, task)
    register_evaluator(kinds)
    register_recipe(kinds)


def register_kind(kinds, kind: str, task):
    names = ", ".join(task.configs)
    defaults = replace(DEFAULTS, **task.run_defaults)
    command = kinds.add_parser(
        kind, help=f"train {task.title} (writes OUT/{task.file})",
        description=f"Train {task.title} and write OUT/{task.file}.")
    add_run_options(command, task.file, defaults, task.learning_rate)
    command.add_argument("--config", metavar="NAME", choices=list(task.configs),
                         help=f"named model config: {names} (default {task.default_config})")
    command.add_argument("--steps", metavar="N", type=int, default=defaults.steps,
                         help=f"total optimiser steps; a resumed run trains up to N (default {defaults.steps})")
    command.add_argument("--kick-weight", metavar="K", type=float,
                         help="draw windows whose future frames hold a kick (the ball's speed changing by more "
                              "than 6 m/s in a frame: shots) K times as often (default: a resumed run's, else 1)")
    command.add_argument("--schedule-steps", metavar="N", type=int,
                         help="length of the learning-rate schedule (warmup, cosine decay), when the run is to "
                              "stop before its end at --steps (default: --steps)")
    command.add_argument("--device", choices=("auto", "cpu", "cuda"), default=defaults.device,
                         help="where to train (default auto: the GPU when there is one)")
    command.add_argument("--workers", metavar="W", type=int, default=defaults.workers,
                         help="DataLoader worker processes (default 0: windows are cut in the main process)")
    command.add_argument("--val-every", metavar="N", type=int, default=defaults.val_every,
                         help=f"validation loss every N steps and at the end (default {defaults.val_every})")
    command.add_argument("--save-every", metavar="N", type=int, default=defaults.save_every,
                         help=f"checkpoint every N steps and at the end (default {defaults.save_every})")
    command.add_argument("--resume", action="store_true",
                         help=f"continue OUT/{task.file}: its config, weights, optimiser, EMA and step")
    command.add_argument("--continue", dest="keep_going", action="store_true",
                         help=f"for a recipe that may be cut short (`make train`): resume OUT/{task.file} if it "
                              "is an unfinished run of these settings, leave it as it is if it has trained "
                              "--steps already, else start; a checkpoint of other settings is an error")
    command.add_argument("--init-from", metavar="CKPT", type=Path,
                         help="start a new run (fresh optimiser and learning-rate schedule, step 0) from this "
                              f"{kind} checkpoint's EMA weights, config and statistics: fine-tuning")
    command.add_argument("--balance-skills", metavar="B", type=float,
                         help="draw windows with weight (windows of their skill)^-B: 0 keeps the data's mix, "
                              "1 draws every skill equally often (default: a resumed run's, else 0)")
    if issubclass(task, MotionTask):
        command.add_argument("--loss-ball", metavar="W", type=float,
                             help="weight of the extra MSE on the ball rows (relative ball, velocity, w_b, foot-ball "
                                  "labels), which sharpens kicks; it sets the config's loss_ball (default: the "
                                  "config's, or the checkpoint's with --resume or --init-from)")
    command.set_defaults(run=run_train)


def run_train(args) -> int:
    settings = TrainSettings(kind=args.kind, data=args.data, out=args.out, config=args.config, steps=args.steps,
                             batch_size=args.batch_size, lr=args.lr, seed=args.seed, device=args.device,
                             workers=args.workers, stride=args.stride, val_every=args.val_every,
                             save_every=args.save_every, resume=args.resume, force=args.force, keep_going=args.keep_going,
                             init_from=args.init_from, balance_skills=args.balance_skills,
                             schedule_steps=args.schedule_steps, kick_weight=args.kick_weight,
                             loss_ball=getattr(args, "loss_ball", None))
    report(train(settings), args.out / TASKS[args.kind].file)
    return 0


def report(meta: dict, path: Path) -> None:
    """A run's line: what it wrote, its steps and losses (under torchrun the first process's)."""
    if "train_loss" in meta and not meta.get("unchanged"):
        val = f", val loss {meta['val_loss']:.4f}" if meta["val_loss"] is not None else ", no validation loss (no validation windows)"
        print(f"wrote {path}: {meta['steps']} steps, train loss {meta['train_loss']:.4f}{val}, "
              f"{meta['wall_seconds']:.0f} s")


def register_evaluator(kinds):
    """`smgdiff train evaluator`, beside the model kinds."""
    command = kinds.add_parser(
        "evaluator", help=f"train the skill classifier behind FID (writes OUT/{EVALUATOR_FILE})",
        description=f"Train the evaluation's skill classifier on the training players' 60-frame windows and "
                    f"write OUT/{EVALUATOR_FILE} and OUT/{CARD} with its accuracy on the test players. "
                    "A few minutes on one CPU thread.",
        epilog="Example: OMP_NUM_THREADS=1 smgdiff train evaluator --data data/builtin --out models/eval --force")
    add_run_options(command, EVALUATOR_FILE, EVALUATOR_DEFAULTS, EVALUATOR_DEFAULTS.lr)
    command.add_argument("--epochs", metavar="N", type=int, default=EVALUATOR_DEFAULTS.epochs,
                         help=f"passes over the training windows (default {EVALUATOR_DEFAULTS.epochs})")
    command.set_defaults(run=run_train_evaluator)


def run_train_evaluator(args) -> int:
    meta = train_evaluator(EvaluatorSettings(data=args.data, out=args.out, epochs=args.epochs, batch_size=args.batch_size,
                                             stride=args.stride, lr=args.lr, seed=args.seed, force=args.force))
    print(f"wrote {args.out / EVALUATOR_FILE} and {args.out / CARD}: test-player accuracy "
          f"{100 * meta['test']['accuracy']:.1f}% ({meta['test']['windows']} windows), {meta['wall_seconds']:.0f} s")
    return 0


def register_recipe(kinds):
    """`smgdiff train recipe`: a recipe's runs one after another, then its ship."""
    command = kinds.add_parser(
        "recipe", help=f"run a training recipe: several runs in order, then ship (default {DEMO_RECIPE})",
        description="Run the runs of a recipe (a TOML file: smgdiff.training.recipe) one after another in "
                    "this process, each with --continue: a finished run is left alone and an unfinished "
                    "one of the same settings goes on, so the same command after an interruption goes on "
                    "where it stopped. Then, when the recipe has a [ship] table, ship OUT with its model "
                    f"card. {DEMO_RECIPE} reproduces models/demo (`make train`).",
        epilog=f"Example: smgdiff train recipe {DEMO_RECIPE} --data data/builtin --out out/train")
    command.add_argument("recipe", metavar="RECIPE", type=Path, nargs="?", default=DEMO_RECIPE,
                         help=f"the recipe file (default {DEMO_RECIPE})")
    add_data(command)
    command.add_argument("--out", metavar="DIR", type=Path, required=True,
                         help="the folder the runs write under (their folders and init_from are relative to it)")
    command.add_argument("--fresh", action="store_true", help="start every run over (--force) instead of --continue")
    command.set_defaults(run=run_recipe)


def run_recipe(args) -> int:
    recipe = load_recipe(args.recipe)
    runs = recipe.settings(args.data, args.out, fresh=args.fresh)   # every run's settings built before any starts
    for number, (run, settings) in enumerate(zip(recipe.runs, runs), 1):
        print(f"{args.recipe} run {number} of {len(runs)}: {run.describe()}", flush=True)
        report(train(settings), settings.out / TASKS[settings.kind].file)
    if recipe.ship is not None and distributed_from_environment().is_main:
        print(f"wrote {ship(args.out, recipe.ship.to, skill_guidance=recipe.ship.skill_guidance, notes_file=recipe.ship.notes_file)}")
    return 0
