"""The six soccer skills and how Soccer-X labels map onto them."""
import torch

SKILLS = ("dribble", "trick", "shoot", "stand", "celebrate", "move")
SKILL_INDEX = {name: i for i, name in enumerate(SKILLS)}
# Skills played off the ball: their generations do not get the ball (smgdiff.motion.played_ball's
# `off_ball`). The data's moves almost never have the ball in reach, so a move asked for with the
# ball at the feet was a skill the model had not seen, and it dribbled on; celebrations keep the
# ball, which a shot before them often leaves in reach (python_server/docs/models.md, "Two behaviours").
OFF_BALL_SKILLS = ("move",)


def skills_among(skill: torch.Tensor, names) -> torch.Tensor:
    """Bool, shaped as the skill indices `skill`: which are among the skills `names`."""
    return torch.isin(skill, torch.tensor([SKILL_INDEX[name] for name in names], dtype=skill.dtype, device=skill.device))

# Soccer-X `motion_label` -> skill. "beat" is the paper's trick; "move" is off-the-ball movement.
# Other labels that occur in Soccer-X ("fancy", "stop") are skipped, as the authors do.
SOCCERX_LABEL_TO_SKILL = {
    "dribble": "dribble", "beat": "trick", "shoot": "shoot",
    "stand": "stand", "celebrate": "celebrate", "move": "move",
}
SKILL_TO_SOCCERX_LABEL = {skill: label for label, skill in SOCCERX_LABEL_TO_SKILL.items()}
