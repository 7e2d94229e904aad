"""The six soccer skills and how Soccer-X labels map onto them."""
import torch

SKILLS = ("dribble", "trick", "shoot", "stand", "celebrate", "move")
SKILL_INDEX = {name: i for i, name in enumerate(SKILLS)}
# Skills played off the ball: their generations do not get the ball (smgdiff.motion.played_ball's
# `off_ball`). The data's moves have the ball in reach on 0.2% of their frames, so a move asked for
# with the ball at the feet was a skill the model had not seen: driven through the recorded input
# streams it dribbled on, and no move window read as a move (4 seeds: 0%). Without the ball, 39%
# read as moves, protocol 2 FID 5.09 against 5.99, 43.8% of the windows against 33.7%.
# Celebrations keep the ball: 13% of their frames have it in reach (a shot before the
# celebration), and leaving them out changed nothing measured.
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
