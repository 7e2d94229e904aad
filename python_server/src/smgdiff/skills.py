"""The skills, in one table: what each is called, how a player asks for it and every per-skill fact
the rest of the package needs (the control feel's speeds, the cleanup's smoothing, the built-in
data's mix). Everything else reads it: SKILLS and SKILL_INDEX (the model's skill indices), the
feel, the cleanup, the synthetic data, the Makefile (`smgdiff skills --names`) and, through
`welcome.skill_table` (PROTOCOL.md section 6), the clients. python_server/docs/extending.md
says what else a new skill needs.
"""
from dataclasses import dataclass

import torch

# How a player asks for a skill (welcome.skill_table's `input`): "idle" is what no direction
# plays, "run" what a pressed direction plays (the run on the ball, or off it once the player
# has left the ball), "tap" a button that plays the skill for tap_seconds after the press and for
# as long as the button stays down.
INPUTS = ("idle", "run", "tap")


@dataclass(frozen=True)
class Skill:
    name: str                 # control.skill; its place in SKILL_TABLE is the model's skill index
    display: str              # how a client names it to a player
    soccerx_label: str        # Soccer-X's motion_label for it
    on_ball: bool             # False: played off the ball (smgdiff.motion.played_ball's `off_ball`)
    input: str                # one of INPUTS
    tap_seconds: float        # how long a tap plays it ("tap" only; 0 otherwise)
    speeds: tuple             # ControlFeel's default (slowest, fastest) m/s of a press
    pose_sigma: float | None  # the cleanup's own pose smoothing sigma, frames (None: CleanupConfig.pose_sigma)
    grounded: bool            # the cleanup grounds its stance (CleanupConfig.ground_skills)
    clip_weight: float        # weight of its single-skill clips in the built-in data's mix

    def __post_init__(self):
        if self.input not in INPUTS:
            raise ValueError(f"skill {self.name!r}: input must be one of {INPUTS}, got {self.input!r}")
        if (self.input == "tap") != (self.tap_seconds > 0):
            raise ValueError(f"skill {self.name!r}: a tapped skill, and only one, plays for tap_seconds > 0")


# Append, never insert or reorder: a skill's place is its index in every checkpoint's embeddings.
# "beat" is the paper's trick; "move" is off-the-ball movement. Other labels that occur in
# Soccer-X ("fancy", "stop") are skipped, as the authors do. Moves are played off the ball: the
# data's moves almost never have the ball in reach, so a move asked for with the ball at the feet
# was a skill the model had not seen, and it dribbled on; celebrations keep the ball, which a shot
# before them often leaves in reach (python_server/docs/models.md, "Two behaviours"). A pose sigma
# is the one at which the skill's joint acceleration matches the data's, and only stands are
# grounded (python_server/docs/cleanup.md, "Measurements behind the defaults"). Dribbling and
# tricks are slower than free running; standing never moves the root.
SKILL_TABLE = (
    Skill("dribble", "Dribble", "dribble", on_ball=True, input="run", tap_seconds=0.0,
          speeds=(1.0, 5.5), pose_sigma=None, grounded=False, clip_weight=0.19),
    Skill("trick", "Trick", "beat", on_ball=True, input="tap", tap_seconds=1.0,
          speeds=(0.8, 3.0), pose_sigma=0.75, grounded=False, clip_weight=0.15),
    Skill("shoot", "Shoot", "shoot", on_ball=True, input="tap", tap_seconds=1.2,
          speeds=(1.5, 4.0), pose_sigma=None, grounded=False, clip_weight=0.15),
    Skill("stand", "Stand", "stand", on_ball=True, input="idle", tap_seconds=0.0,
          speeds=(0.0, 0.0), pose_sigma=None, grounded=True, clip_weight=0.1),
    Skill("celebrate", "Celebrate", "celebrate", on_ball=True, input="tap", tap_seconds=2.5,
          speeds=(1.5, 5.0), pose_sigma=0.75, grounded=False, clip_weight=0.1),
    Skill("move", "Move (off the ball)", "move", on_ball=False, input="run", tap_seconds=0.0,
          speeds=(1.2, 7.0), pose_sigma=0.75, grounded=False, clip_weight=0.15),
)

SKILLS = tuple(skill.name for skill in SKILL_TABLE)
SKILL_INDEX = {name: i for i, name in enumerate(SKILLS)}
SKILL_BY_NAME = {skill.name: skill for skill in SKILL_TABLE}
# Skills played off the ball: their generations do not get the ball (smgdiff.motion.played_ball).
OFF_BALL_SKILLS = tuple(skill.name for skill in SKILL_TABLE if not skill.on_ball)

SOCCERX_LABEL_TO_SKILL = {skill.soccerx_label: skill.name for skill in SKILL_TABLE}
SKILL_TO_SOCCERX_LABEL = {skill: label for label, skill in SOCCERX_LABEL_TO_SKILL.items()}


def skills_among(skill: torch.Tensor, names) -> torch.Tensor:
    """Bool, shaped as the skill indices `skill`: which are among the skills `names`."""
    return torch.isin(skill, torch.tensor([SKILL_INDEX[name] for name in names], dtype=skill.dtype, device=skill.device))


def skill_table() -> list[dict]:
    """The table as `welcome.skill_table` carries it (PROTOCOL.md section 6): what a client needs
    to offer each skill, in index order."""
    table = []
    for index, skill in enumerate(SKILL_TABLE):
        entry = {"name": skill.name, "index": index, "display": skill.display, "on_ball": skill.on_ball,
                 "input": skill.input}
        if skill.input == "tap":
            entry["tap_seconds"] = skill.tap_seconds
        table.append(entry)
    return table
