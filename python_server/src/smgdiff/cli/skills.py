"""`smgdiff skills`: the skill table (smgdiff/skills.py), for people and for scripts."""
import json

from ..skills import SKILL_TABLE, skill_table


def register(commands):
    skills = commands.add_parser(
        "skills", help="list the skills and how each is played",
        description="Print the skill table (python_server/src/smgdiff/skills.py), the one place a "
                    "skill is declared: its index (the model's skill condition), how a player asks "
                    "for it, whether it is played with the ball, and the per-skill defaults of the "
                    "control feel, the cleanup and the built-in data. --names prints the names alone "
                    "(the Makefile's samples loop reads them); --json prints welcome.skill_table.")
    form = skills.add_mutually_exclusive_group()
    form.add_argument("--names", action="store_true", help="only the names, in index order, on one line")
    form.add_argument("--json", action="store_true", help="the table as the server sends it in welcome.skill_table")
    skills.set_defaults(run=run_skills)


def run_skills(args) -> int:
    if args.names:
        print(" ".join(skill.name for skill in SKILL_TABLE))
    elif args.json:
        print(json.dumps(skill_table(), indent=1))
    else:
        print(describe())
    return 0


def describe() -> str:
    """The table as aligned text: one row a skill."""
    header = ("index", "name", "display", "ball", "input", "tap s", "speeds m/s", "pose sigma", "grounded", "clip weight")
    rows = [header] + [(str(index), skill.name, skill.display, "on" if skill.on_ball else "off", skill.input,
                        f"{skill.tap_seconds:g}" if skill.input == "tap" else "-",
                        f"{skill.speeds[0]:g}-{skill.speeds[1]:g}",
                        "-" if skill.pose_sigma is None else f"{skill.pose_sigma:g}",
                        "yes" if skill.grounded else "no", f"{skill.clip_weight:g}")
                       for index, skill in enumerate(SKILL_TABLE)]
    widths = [max(len(row[column]) for row in rows) for column in range(len(header))]
    return "\n".join("  ".join(cell.ljust(width) for cell, width in zip(row, widths)).rstrip() for row in rows)
