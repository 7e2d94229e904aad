"""`smgdiff models ship|ship-cm`: ship a trained pair (or the CM baseline) with its model card."""
from ..models.cm import CM_FILE
from ..training.ship import ship, ship_cm
from .options import add_group, add_skill_guidance, skill_guidance


def register(commands):
    sub = add_group(commands, "models", "ship trained models (inference-only files + model card)",
                    "Tools for trained model folders.")
    command = sub.add_parser("ship", help="copy a trained pair without resume state and write MODEL_CARD.md",
                             description="Copy SRC/trajectory.pt and SRC/motion.pt to DST without the "
                                         "optimizer and raw weights, and write DST/MODEL_CARD.md.")
    command.add_argument("source", metavar="SRC", help="folder that `smgdiff train` wrote")
    command.add_argument("target", metavar="DST", help="folder to ship to, e.g. models/demo")
    command.add_argument("--notes", default="", help="text for the card's Speed section (e.g. bench figures)")
    command.add_argument("--notes-file", metavar="FILE", default=None,
                         help="Markdown put into the card between the models' sections and the known limits, "
                              "starting with its own '## ' heading (the demo pair's: models/demo/NOTES.md)")
    add_skill_guidance(command)   # kept in the motion model's config as its default
    command.set_defaults(run=lambda args: print(f"wrote {ship(args.source, args.target, args.notes, skill_guidance(args), args.notes_file)}"))
    command = sub.add_parser("ship-cm", help="copy a trained CM baseline without resume state and write its card",
                             description=f"Copy SRC/{CM_FILE} (from `smgdiff train cm`) to DST without the optimizer "
                                         "and raw weights, and write DST/MODEL_CARD.md.")
    command.add_argument("source", metavar="SRC", help="folder that `smgdiff train cm` wrote")
    command.add_argument("target", metavar="DST", help="folder to ship to, e.g. models/cm")
    command.set_defaults(run=lambda args: print(f"wrote {ship_cm(args.source, args.target)}"))
