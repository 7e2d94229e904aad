"""A change meant to keep the numbers (a refactor) keeps them: the shipped model driven through the
controller, and the pipeline alone, give bit for bit the same frames with this code as with the
code of another revision, both computed here from models/demo; and the built-in data generator
draws the same plan and writes the same files.

Opt-in, because the revision to compare with depends on the change: SMGDIFF_SAME_AS=REV (any
revision git knows) runs it, e.g. `SMGDIFF_SAME_AS=main pytest tests/test_same_numbers.py` on a
branch that only moves code.
"""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
BASE = os.environ.get("SMGDIFF_SAME_AS")

# Uses only what both sides have: Engine.load with its defaults (contact guidance, cleanup, the
# model's own skill guidance, the feel) through every skill, the controller, the played ball, the
# pipeline's two stages, and the built-in data's plan and writer.
GENERATE = """
import sys
import numpy as np
import torch
from smgdiff.control.controller import Control, Engine
from smgdiff.control.start import standing_start
from smgdiff.models.guidance import GuidanceConfig
from smgdiff.models.pipeline import Pipeline

torch.set_num_threads(1)
out = {}
engine = Engine.load("models/demo")
controller = engine.new_controller(seed=7)
inputs = [((0.0, 1.0), 0.6, "dribble")] * 3 + [((1.0, 0.5), 0.9, "trick")] * 2 + [((0.0, 1.0), 1.0, "shoot")] * 3 \\
    + [((0.0, 0.0), 0.0, "celebrate")] * 2 + [((-1.0, 0.5), 0.7, "move")] * 2 + [((0.0, 0.0), 0.0, "stand")]
for index, (direction, intensity, skill) in enumerate(inputs):
    chunk = controller.step(Control(direction, intensity, skill), 20)
    for name in ("root", "rotations", "joints", "ball", "ball_control", "contacts"):
        out[f"controller/{index}/{name}"] = getattr(chunk, name)
pipeline = Pipeline.load("models/demo", contact_guidance=GuidanceConfig())
past = standing_start()[None].repeat(2, 1, 1)
skill = torch.tensor([0, 2])
waypoints = torch.tensor([[[0.0, 1.0, 0.0, 1.0], [0.0, 2.0, 0.0, 1.0], [0.5, 3.0, 0.3, 0.95]]]).repeat(2, 1, 1)
past_trajectory = torch.zeros(2, 10, 4)
past_trajectory[..., 3] = 1.0
generators = [torch.Generator().manual_seed(seed) for seed in (3, 4)]
trajectory = pipeline.future_trajectory(skill, waypoints, past_trajectory, generators)
out["pipeline/trajectory"] = trajectory.numpy()
out["pipeline/motion"] = pipeline.future_motion(skill, past, trajectory, generators).numpy()
# The built-in data: the default plan's draws (every clip's kind and player) and a small set
# written to disk, compared file by file.
from pathlib import Path
from smgdiff.data.synth.dataset import DEFAULT_CLIPS, DEFAULT_PLAYERS, plan_dataset, resolve_skills, write_dataset
roster, planned = plan_dataset(DEFAULT_CLIPS, DEFAULT_PLAYERS, 0, resolve_skills(None))
out["synth/plan"] = np.array([f"{clip.kind} {clip.player.player_id}" for clip in planned])
synth = Path(sys.argv[1]).with_suffix(".synth")
write_dataset(synth, clips=24, players=4, seed=3, workers=1, progress=False)
out["synth/manifest.json"] = np.frombuffer((synth / "manifest.json").read_bytes(), dtype=np.uint8)
for path in sorted(synth.rglob("*.pt")):   # the records (a torch file's bytes name the temporary file it was written as)
    for key, value in torch.load(path, weights_only=True).items():
        out[f"synth/{path.relative_to(synth)}/{key}"] = value.numpy() if torch.is_tensor(value) else np.array(value)
np.savez(sys.argv[1], **out)
"""


def generated(source: Path, out: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(source), "OMP_NUM_THREADS": "1"}
    subprocess.run([sys.executable, "-c", GENERATE, str(out)], cwd=REPO, env=env, check=True)
    with np.load(out) as arrays:
        return dict(arrays)


@pytest.mark.skipif(BASE is None, reason="set SMGDIFF_SAME_AS=REV to compare this code's numbers with REV's")
def test_the_shipped_model_generates_the_same_frames_as_at_the_base_revision(tmp_path):
    base = tmp_path / "base"
    base.mkdir()
    archive = subprocess.run(["git", "archive", BASE, "python_server/src"], cwd=REPO, capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", str(base)], input=archive.stdout, check=True)
    before = generated(base / "python_server" / "src", tmp_path / "before.npz")
    after = generated(REPO / "python_server" / "src", tmp_path / "after.npz")
    assert before.keys() == after.keys() and len(after) == 13 * 6 + 2 + 1 + 1 + 24 * 6
    differ = [name for name in before if not np.array_equal(before[name], after[name])]
    assert not differ, f"other numbers than at {BASE}: {differ}"
    assert np.isfinite(after["pipeline/motion"]).all() and after["controller/9/joints"].shape == (20, 24, 3)
