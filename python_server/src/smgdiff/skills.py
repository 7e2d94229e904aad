"""The six soccer skills and how Soccer-X labels map onto them."""

SKILLS = ("dribble", "trick", "shoot", "stand", "celebrate", "move")
SKILL_INDEX = {name: i for i, name in enumerate(SKILLS)}

# Soccer-X `motion_label` -> skill. "beat" is the paper's trick; "move" is off-the-ball movement.
# Other labels that occur in Soccer-X ("fancy", "stop") are skipped, as the authors do.
SOCCERX_LABEL_TO_SKILL = {
    "dribble": "dribble", "beat": "trick", "shoot": "shoot",
    "stand": "stand", "celebrate": "celebrate", "move": "move",
}
SKILL_TO_SOCCERX_LABEL = {skill: label for label, skill in SOCCERX_LABEL_TO_SKILL.items()}
