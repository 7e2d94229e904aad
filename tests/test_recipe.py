"""`smgdiff train recipe`: a recipe file runs the runs `make train` used to spell out one by one,
with the same settings and results; cut short, it goes on where it stopped; a bad recipe is
refused with what is wrong before anything trains."""
import signal
import subprocess
import sys
import time

import pytest
import torch

from smgdiff.cli import main
from smgdiff.data.synth.dataset import write_dataset
from smgdiff.errors import UserError
from smgdiff.models.checkpoint import load_checkpoint
from smgdiff.models.pipeline import MOTION_FILE, TRAJECTORY_FILE
from smgdiff.training.recipe import load_recipe

# The shape of models/demo/recipe.toml at the tiny size: two runs a model, the second a fine-tune
# of the first with every skill drawn equally often, then the ship.
TINY_RECIPE = """
[defaults]
batch_size = 8
save_every = 2
val_every = 2

[[run]]
kind = "trajectory"
folder = "base"
config = "tiny"
steps = 4

[[run]]
kind = "trajectory"
init_from = "base/trajectory.pt"
balance_skills = 1
lr = 1.5e-4
steps = 2
schedule_steps = 4

[[run]]
kind = "motion"
folder = "base"
config = "tiny"
steps = 4

[[run]]
kind = "motion"
init_from = "base/motion.pt"
balance_skills = 1.0
lr = 2e-4
steps = 2
schedule_steps = 4
"""
SHIP = """
[ship]
to = "{to}"
skill_guidance = 2
skill_guidance_skills = ["shoot"]
skill_guidance_share = 0.25
"""


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    folder = tmp_path_factory.mktemp("data") / "synth"
    write_dataset(folder, clips=8, players=4, seed=1, workers=1, progress=False)
    return folder


def write(path, text):
    path.write_text(text)
    return path


def makefile_commands(data, out):
    """What `make train` ran before the recipe file, at the tiny recipe's settings."""
    common = ["--data", str(data), "--continue", "--batch-size", "8", "--save-every", "2", "--val-every", "2"]
    return [["train", "trajectory", "--out", f"{out}/base", *common, "--config", "tiny", "--steps", "4"],
            ["train", "trajectory", "--out", str(out), *common, "--init-from", f"{out}/base/trajectory.pt",
             "--balance-skills", "1", "--lr", "1.5e-4", "--steps", "2", "--schedule-steps", "4"],
            ["train", "motion", "--out", f"{out}/base", *common, "--config", "tiny", "--steps", "4"],
            ["train", "motion", "--out", str(out), *common, "--init-from", f"{out}/base/motion.pt",
             "--balance-skills", "1", "--lr", "2e-4", "--steps", "2", "--schedule-steps", "4"],
            ["models", "ship", str(out), f"{out}/shipped", "--skill-guidance", "2", "--skill-guidance-skills", "shoot",
             "--skill-guidance-share", "0.25"]]


SETTINGS = ("data", "seed", "batch_size", "processes", "learning_rate", "balance_skills", "kick_weight", "schedule_steps",
            "config_name", "steps", "train_loss", "val_loss")


def test_the_recipe_trains_and_ships_what_the_makefile_commands_did(dataset, tmp_path, capsys, one_thread):
    commands, recipe = tmp_path / "commands", tmp_path / "recipe"
    for command in makefile_commands(dataset, commands):
        assert main(command) == 0
    recipe_file = write(tmp_path / "tiny.toml", TINY_RECIPE + SHIP.format(to=recipe / "shipped"))
    assert main(["train", "recipe", str(recipe_file), "--data", str(dataset), "--out", str(recipe)]) == 0
    printed = capsys.readouterr().out
    assert f"{recipe_file} run 4 of 4: motion -> ., 2 steps" in printed and f"wrote {recipe / 'shipped'}" in printed
    for folder in ("base", "."):
        for file, kind in ((TRAJECTORY_FILE, "trajectory"), (MOTION_FILE, "motion")):
            made, before = (load_checkpoint(root / folder / file, kind) for root in (recipe, commands))
            assert all(torch.equal(made["ema"][name], before["ema"][name]) for name in before["ema"])
            assert made["config"] == before["config"]
            assert {key: made["meta"].get(key) for key in SETTINGS} == {key: before["meta"].get(key) for key in SETTINGS}
            if folder == ".":   # the same start, in the recipe's own output folder
                assert made["meta"]["init_from"]["path"] == str(recipe / "base" / file)
                assert made["meta"]["init_from"]["val_loss"] == before["meta"]["init_from"]["val_loss"]
    shipped, before = (load_checkpoint(root / "shipped" / MOTION_FILE, "motion") for root in (recipe, commands))
    assert shipped["config"] == before["config"] and shipped["config"]["skill_guidance"] == 2.0
    assert "model" not in shipped
    # Again: every run has trained its steps already, so nothing changes.
    written = (recipe / MOTION_FILE).read_bytes()
    assert main(["train", "recipe", str(recipe_file), "--data", str(dataset), "--out", str(recipe)]) == 0
    assert capsys.readouterr().out.count("steps already") == 4 and (recipe / MOTION_FILE).read_bytes() == written


def test_a_recipe_cut_short_goes_on_where_it_stopped(dataset, tmp_path, capsys):
    recipe = write(tmp_path / "long.toml", TINY_RECIPE.replace("save_every = 2", "save_every = 1")
                   .replace("config = \"tiny\"\nsteps = 4", "config = \"tiny\"\nsteps = 150", 1))
    out = tmp_path / "out"
    base = out / "base" / TRAJECTORY_FILE
    # A shell without job control starts background commands with SIGINT ignored, and an ignored
    # signal stays ignored across exec: a suite run as `make test &` would hand that on, and the run
    # would never see the Ctrl-C. The child gets the default disposition, as a terminal gives it.
    process = subprocess.Popen([sys.executable, "-m", "smgdiff", "train", "recipe", str(recipe), "--data", str(dataset),
                                "--out", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 300
    while not base.exists() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    process.send_signal(signal.SIGINT)
    assert process.wait(timeout=60) == 130 and "interrupted" in process.stderr.read()
    stopped = load_checkpoint(base, "trajectory")["model"]["step"]
    assert 1 <= stopped < 150 and not (out / TRAJECTORY_FILE).exists()
    assert main(["train", "recipe", str(recipe), "--data", str(dataset), "--out", str(out)]) == 0
    assert f"continuing {base}" in capsys.readouterr().out
    finished = load_checkpoint(base, "trajectory")
    assert finished["model"]["step"] == 150
    assert [(piece["from_step"], piece["to_step"]) for piece in finished["meta"]["pieces"]] == [(0, stopped), (stopped, 150)]
    assert load_checkpoint(out / MOTION_FILE, "motion")["model"]["step"] == 2


@pytest.mark.parametrize("change, message", [
    (("steps = 4", "steps = \"4\""), "run 1: steps must be a whole number, got '4'"),
    (("kind = \"motion\"", "kind = \"header\""), "run 3: kind must be one of trajectory, motion, cm, got 'header'"),
    (("lr = 2e-4", "learning_rate = 2e-4"), "run 4: unknown setting(s) learning_rate; a run takes"),
    (("[defaults]", "[default]"), "unknown table(s) default"),
    (("balance_skills = 1.0", "balance_skills = true"), "run 4: balance_skills must be a number, got True"),
])
def test_a_bad_recipe_is_refused_with_what_is_wrong_before_anything_trains(dataset, tmp_path, capsys, change, message):
    recipe = write(tmp_path / "bad.toml", TINY_RECIPE.replace(*change, 1))
    assert main(["train", "recipe", str(recipe), "--data", str(dataset), "--out", str(tmp_path / "out")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_bad_ship_table_and_a_missing_recipe_are_refused(tmp_path):
    with pytest.raises(UserError, match=r"\[ship\]: skill guidance share must be in \(0, 1\]"):
        load_recipe(write(tmp_path / "r.toml", TINY_RECIPE + SHIP.format(to="x").replace("0.25", "1.5")))
    with pytest.raises(UserError, match="cannot read the recipe"):
        load_recipe(tmp_path / "missing.toml")
    with pytest.raises(UserError, match="is not valid TOML"):
        load_recipe(write(tmp_path / "broken.toml", "[[run]\nkind ="))


def test_the_shipped_recipe_is_the_one_make_train_runs():
    """models/demo/recipe.toml: four runs, the tunes starting from the bases, shipped to models/demo."""
    recipe = load_recipe("models/demo/recipe.toml")
    runs = recipe.settings("data/builtin", "out/train")
    assert [(run.kind, str(run.out), run.steps, run.schedule_steps) for run in runs] == [
        ("trajectory", "out/train/base", 1500, None), ("trajectory", "out/train", 1000, 1500),
        ("motion", "out/train/base", 9000, None), ("motion", "out/train", 1000, 3000)]
    assert [str(run.init_from) for run in runs[1::2]] == ["out/train/base/trajectory.pt", "out/train/base/motion.pt"]
    assert all(run.keep_going and not run.force for run in runs)
    assert all(run.force and not run.keep_going for run in recipe.settings("data/builtin", "out/train", fresh=True))
    assert str(recipe.ship.to) == "models/demo" and recipe.ship.skill_guidance.skills == ("shoot",)
