"""The skill table is the one place a skill is declared: what reads per-skill facts reads them
from it, a skill appended to it reaches all of them, and the models refuse a table they were not
trained for."""
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from smgdiff.cli import main
from smgdiff.errors import UserError
from smgdiff.models.checkpoint import model_from_checkpoint
from smgdiff.models.motion import MotionConfig
from smgdiff.models.trajectory import TrajectoryConfig
from smgdiff.skills import INPUTS, OFF_BALL_SKILLS, SKILL_INDEX, SKILL_TABLE, SKILLS, SOCCERX_LABEL_TO_SKILL, Skill, skill_table

REPO = Path(__file__).resolve().parent.parent
SOURCE = REPO / "python_server" / "src"


def test_names_and_labels_are_unique_and_indices_follow_the_table():
    assert len(set(SKILLS)) == len(SKILLS) == len(SKILL_TABLE)
    assert len(SOCCERX_LABEL_TO_SKILL) == len(SKILL_TABLE), "two skills share a Soccer-X label"
    assert [SKILL_INDEX[skill.name] for skill in SKILL_TABLE] == list(range(len(SKILL_TABLE)))
    assert OFF_BALL_SKILLS == tuple(skill.name for skill in SKILL_TABLE if not skill.on_ball)


def test_a_client_can_play_every_skill_of_the_table():
    """One skill for no input, one run on the ball and one off it (the off-ball toggle), every
    other a tapped button: what the clients' mappers need to offer every skill."""
    by_input = {kind: [skill for skill in SKILL_TABLE if skill.input == kind] for kind in INPUTS}
    assert len(by_input["idle"]) == 1
    assert sorted(skill.on_ball for skill in by_input["run"]) == [False, True]
    assert all(skill.tap_seconds > 0 for skill in by_input["tap"])


def test_the_model_configs_default_to_the_tables_skill_count():
    # A new skill changes these defaults (and needs new models): extending.md, "Add a skill".
    assert TrajectoryConfig().skills == MotionConfig().skills == len(SKILLS)


@pytest.mark.parametrize("changes, message", [
    (dict(input="press"), "input must be one of"),
    (dict(input="tap", tap_seconds=0.0), "tapped skill"),
    (dict(input="run", tap_seconds=1.0), "tapped skill"),
])
def test_a_bad_table_entry_is_refused(changes, message):
    entry = dict(name="header", display="Header", soccerx_label="header", on_ball=True, input="tap",
                 tap_seconds=0.8, speeds=(1.0, 4.0), pose_sigma=None, grounded=False, clip_weight=0.05)
    with pytest.raises(ValueError, match=message):
        Skill(**{**entry, **changes})


def test_smgdiff_skills_prints_the_names_and_the_wire_table(capsys):
    assert main(["skills", "--names"]) == 0
    assert capsys.readouterr().out.split() == list(SKILLS)
    assert main(["skills", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == skill_table()
    assert main(["skills"]) == 0
    rows = capsys.readouterr().out.splitlines()
    assert len(rows) == 1 + len(SKILLS) and all(row.split()[1] == name for row, name in zip(rows[1:], SKILLS))


def test_a_checkpoint_for_another_number_of_skills_is_refused(tiny_payloads):
    trajectory, motion = tiny_payloads
    for payload in (trajectory, motion):
        other = {**payload, "config": {**payload["config"], "skills": len(SKILLS) - 1}}
        with pytest.raises(UserError, match=f"knows {len(SKILLS) - 1} skills and the skill table has {len(SKILLS)}"):
            model_from_checkpoint(other)


# Run on a copy of the package whose table has a seventh skill appended.
SEVENTH = """
import json, sys
from smgdiff.cli import main
from smgdiff.control.feel import ControlFeel, feel_schema
from smgdiff.data.synth.dataset import plan_dataset, resolve_skills
from smgdiff.data.synth.generate import CLIP_KINDS
from smgdiff.errors import UserError
from smgdiff.models.pipeline import Pipeline
from smgdiff.motion.cleanup import CleanupConfig
from smgdiff.server.protocol import Limits, ModelIds, build_welcome
from smgdiff.skills import OFF_BALL_SKILLS, SKILL_INDEX

_, planned = plan_dataset(200, 4, 0, resolve_skills(None))
welcome = build_welcome(server="s", model=ModelIds(trajectory="t", motion="m"), session="x", resumed=False,
                        seed=0, feel=ControlFeel().to_dict(), limits=Limits(max_message_bytes=1, max_sessions=1,
                        idle_timeout_s=1.0, max_frames_per_control=1))
try:
    Pipeline.load("models/demo")
    refused = None
except UserError as error:
    refused = str(error)
print(json.dumps({
    "index": SKILL_INDEX.get("header"), "off_ball": list(OFF_BALL_SKILLS),
    "speeds": list(ControlFeel().speeds["header"]), "schema_default": feel_schema()[0]["default"].get("header"),
    "pose_sigma": dict(CleanupConfig().skill_pose_sigma).get("header"), "ground": list(CleanupConfig().ground_skills),
    "clip_weight": CLIP_KINDS.get("header"), "planned": sum(clip.kind == "header" for clip in planned),
    "welcome_skills": list(welcome.skills), "welcome_table": welcome.skill_table[-1], "refused": refused,
}))
"""


def test_a_skill_appended_to_the_table_reaches_everything_that_reads_per_skill_facts(tmp_path):
    source = tmp_path / "src"
    shutil.copytree(SOURCE / "smgdiff", source / "smgdiff", ignore=shutil.ignore_patterns("__pycache__"))
    table = source / "smgdiff" / "skills.py"
    text = table.read_text()
    last = text.index("\n)\n", text.index("SKILL_TABLE = ("))
    table.write_text(text[:last] + '''
    Skill("header", "Header", "header", on_ball=False, input="tap", tap_seconds=0.8,
          speeds=(1.0, 4.0), pose_sigma=0.5, grounded=True, clip_weight=0.05),''' + text[last:])
    env = {**os.environ, "PYTHONPATH": str(source), "OMP_NUM_THREADS": "1"}
    run = subprocess.run([sys.executable, "-c", SEVENTH], cwd=REPO, env=env, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    seen = json.loads(run.stdout)
    assert seen["index"] == len(SKILLS) and seen["off_ball"] == [*OFF_BALL_SKILLS, "header"]
    assert seen["speeds"] == seen["schema_default"] == [1.0, 4.0]
    assert seen["pose_sigma"] == 0.5 and seen["ground"][-1] == "header"
    assert seen["clip_weight"] == 0.05 and seen["planned"] > 0
    assert seen["welcome_skills"] == [*SKILLS, "header"]
    assert seen["welcome_table"] == {"name": "header", "index": len(SKILLS), "display": "Header", "on_ball": False,
                                     "input": "tap", "tap_seconds": 0.8}
    assert "knows 6 skills and the skill table has 7" in seen["refused"]
    names = subprocess.run([sys.executable, "-m", "smgdiff", "skills", "--names"], cwd=REPO, env=env,
                           capture_output=True, text=True, check=True)
    assert names.stdout.split() == [*SKILLS, "header"]
