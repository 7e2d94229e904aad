"""`smgdiff data synth`: write the built-in procedural dataset as a Soccer-X folder."""
from pathlib import Path

from ..data.synth.dataset import DEFAULT_CLIPS, DEFAULT_PLAYERS, GENERATOR, update_action, write_dataset
from ..errors import UserError
from ..motion.clip import FPS
from ..skills import SKILLS
from .options import add_seed


def register_synth(data_commands):
    synth = data_commands.add_parser(
        "synth", help="write the built-in procedural soccer dataset",
        description="Write the built-in procedural dataset as a Soccer-X folder: DIR/clip/PartK/"
                    "<clip>.pt (100 clips a Part) and DIR/manifest.json (generator version, seed, "
                    "every player's body and style, the train/validation/test groups of players, and per clip "
                    "its skill, kind, player, frames, skill segments and scripted events). Clips "
                    "hold one skill or pass from one to another (e.g. stand>dribble; the clip is "
                    "labelled with the skill it ends in). The same seed gives the same files, with "
                    f"any number of workers. The defaults ({DEFAULT_CLIPS} clips, {DEFAULT_PLAYERS} "
                    "players: 40 train, 10 validation, 10 test) make about 250k frames (about 2.3 hours at "
                    "30 fps) in about a minute on 2 cores. The set is written to a hidden folder next to DIR and "
                    "moved into place when complete, so a failure or Ctrl-C leaves DIR as it was.",
        epilog="Example: smgdiff data synth --out data/builtin && smgdiff data check data/builtin")
    synth.add_argument("--out", metavar="DIR", type=Path, required=True,
                       help="the folder to write; must be missing or empty unless --force")
    synth.add_argument("--clips", metavar="N", type=int, default=DEFAULT_CLIPS,
                       help=f"how many clips (default {DEFAULT_CLIPS}, about 250k frames)")
    synth.add_argument("--players", metavar="P", type=int, default=DEFAULT_PLAYERS,
                       help=f"how many players, a sixth of them held out for validation and as many for test "
                            f"(default {DEFAULT_PLAYERS})")
    add_seed(synth)
    synth.add_argument("--skills", metavar="SKILL", nargs="+",
                       help=f"only clips ending in these skills: {', '.join(SKILLS)} (Soccer-X's 'beat' "
                            "is trick); each appears at least once when --clips allows (default: all)")
    synth.add_argument("--force", action="store_true",
                       help="replace DIR if it is not empty (the old contents are deleted once the new "
                            "set is in place)")
    synth.add_argument("--update", action="store_true",
                       help="make DIR hold this version's set with these settings: leave it alone when it "
                            "already does (or when it holds something other than a built-in set, such as "
                            "Soccer-X), replace a built-in set made by an older version or with other "
                            "settings (what `make data` runs)")
    synth.add_argument("--workers", metavar="W", type=int, default=2,
                       help="processes that build clips (default 2); the output does not depend on it")
    synth.set_defaults(run=run_synth)


def run_synth(args) -> int:
    overwrite = args.force
    if args.update:
        if args.force:
            raise UserError("--update replaces only an outdated built-in set and --force replaces anything; "
                            "pass one of them")
        action = update_action(args.out, args.clips, args.players, args.seed, args.skills)
        if action in ("current", "foreign"):
            print(f"{args.out}: " + ("up to date (" + GENERATOR + ", these settings); nothing to do"
                                     if action == "current" else "not a built-in set; left as it is"))
            return 0
        if action == "remake":
            print(f"{args.out} holds a built-in set from an older version or other settings; remaking it", flush=True)
        overwrite = action == "remake"
    summary = write_dataset(args.out, clips=args.clips, players=args.players, seed=args.seed, skills=args.skills,
                            overwrite=overwrite, workers=args.workers)
    split = summary["split"]
    print(f"wrote {args.out}: {summary['clips']} clips, {summary['frames']} frames "
          f"({summary['frames'] / FPS / 60:.1f} minutes at {FPS} fps), {sum(split.values())} players "
          f"({split['train']} train, {split['validation']} validation, {split['test']} test), seed {summary['seed']}, in {summary['seconds']:.1f} s\n")
    print_skill_counts(summary["skills"])
    print(f"\nnext: smgdiff data check {args.out}   (loads it and prints the sanity figures)")
    return 0


def print_skill_counts(counts: dict):
    """A table of clips, frames and minutes per skill, with the total (`data synth`, `data check`)."""
    print(f"{'skill':<11}{'clips':>7}{'frames':>10}{'minutes':>9}")
    rows = list(counts.items())
    rows.append(("total", {key: sum(c[key] for c in counts.values()) for key in ("clips", "frames")}))
    for skill, c in rows:
        print(f"{skill:<11}{c['clips']:>7}{c['frames']:>10}{c['frames'] / FPS / 60:>9.1f}")
