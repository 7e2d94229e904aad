"""The CM baseline: a CAMDM-style motion denoiser steered by a target (direction, speed, heading),
trained by `smgdiff train cm`, shipped with its own card and run by the evaluation through the
rollout. Tiny models on the tiny built-in dataset, real optimisation, real files."""
import math

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from smgdiff.cli import build_parser, main
from smgdiff.control.controller import Control, Engine
from smgdiff.data.windows import compute_stats
from smgdiff.errors import UserError
from smgdiff.eval.methods import comparison_methods
from smgdiff.eval.motion_matching import MotionDatabase
from smgdiff.models.checkpoint import load_checkpoint, model_from_checkpoint, save_checkpoint, stats_of
from smgdiff.models.cm import CM_FILE, load_cm
from smgdiff.models.motion import MotionCondition, MotionConfig, build_motion_denoiser
from smgdiff.models.pipeline import Pipeline
from smgdiff.models.rollout import rollout
from smgdiff.training.ship import CARD
from smgdiff.training.loop import train
from smgdiff.training.optimisation import EMA, TrainingState, checkpoint_payload
from smgdiff.training.settings import TrainSettings
from smgdiff.training.tasks import CM_RUN_STEPS, CMTask
from smgdiff.training.windows import load_windows
from smgdiff.motion.cleanup import CleanupConfig
from smgdiff.motion.features import encode_clip
from smgdiff.motion.layout import FEATURE_DIM
from smgdiff.motion.trajectory import (TARGET_DIM, TargetSlices, TrajectorySlices, straight_trajectory,
                                       target_from_trajectory, trajectory_from_features)


pytestmark = pytest.mark.usefixtures("one_thread")


def settings(data, out, **options) -> TrainSettings:
    values = dict(kind="cm", data=data, out=out, config="tiny", steps=4, batch_size=8, val_every=2, save_every=100,
                  progress=False)
    return TrainSettings(**{**values, **options})


@pytest.fixture(scope="module")
def trained(tiny_data, tmp_path_factory):
    """A tiny CM trained 3 steps into a model folder."""
    out = tmp_path_factory.mktemp("cm")
    train(settings(tiny_data, out, steps=3))
    return out


def test_the_target_of_a_straight_future_is_its_direction_speed_and_heading():
    # 3 m right and 4 m ahead in 45 frames (1.5 s), facing 30 degrees left of +Z all the way.
    frames = torch.arange(1, 46, dtype=torch.float32)[:, None] / 45
    heading = torch.tensor([math.sin(math.radians(30)), math.cos(math.radians(30))])
    future = torch.cat([frames * torch.tensor([3.0, 4.0]), heading.expand(45, 2)], dim=-1)[None]
    target = target_from_trajectory(future)
    assert target.shape == (1, TARGET_DIM)
    assert torch.allclose(target[0, TargetSlices.DIRECTION], torch.tensor([0.6, 0.8]))
    assert target[0, TargetSlices.SPEED].item() == pytest.approx(5.0 / 1.5)
    assert torch.allclose(target[0, TargetSlices.HEADING], heading)
    # The straight path the CM's future_trajectory makes to that end is the same path.
    start = torch.tensor([[0.0, 0.0, 0.0, 1.0]])
    assert torch.allclose(straight_trajectory(start, future[:, -1], 45), future, atol=1e-6)
    # A player drifting 1 cm has no direction to speak of: it fades, to a fifth at 1 cm of the 5.
    drift = future.clone()
    drift[..., TrajectorySlices.POS] *= 0.01 / 5.0
    assert target_from_trajectory(drift)[0, TargetSlices.DIRECTION].norm() == pytest.approx(0.2, rel=1e-4)


def test_training_windows_give_the_cm_the_target_of_their_own_future(tiny_data):
    train_set, _ = load_windows(tiny_data, stride=20, progress=False)
    batch = next(iter(DataLoader(train_set, batch_size=4)))
    task = CMTask(CMTask.configs["tiny"](), *compute_stats(train_set))
    condition = task.condition(batch, task.feature_stats.normalise(batch["features"][:, :10]))
    end = batch["future_trajectory"][:, -1]
    assert condition.trajectory is None
    assert torch.allclose(condition.target[:, TargetSlices.SPEED] * 1.5 * condition.target[:, TargetSlices.DIRECTION],
                          end[:, TrajectorySlices.POS], atol=1e-5)
    assert torch.equal(condition.target[:, TargetSlices.HEADING], end[:, TrajectorySlices.HEADING])


def test_a_target_condition_batches_like_a_trajectory_condition():
    skill, past = torch.tensor([0, 3, 5]), torch.randn(3, 10, FEATURE_DIM)
    for condition in (MotionCondition.of(skill, past, torch.randn(3, 45, 4)),
                      MotionCondition.of(skill, past, target=torch.randn(3, TARGET_DIM))):
        both = MotionCondition.cat([condition, condition.drop_skill()])
        assert both.skill.shape == (6,) and both.skill_kept().tolist() == [True] * 3 + [False] * 3
        picked = both.take(torch.tensor([4, 0]))
        for name in ("past", "trajectory", "target"):
            value = getattr(condition, name)
            assert (getattr(picked, name) is None) if value is None else torch.equal(getattr(picked, name), value[[1, 0]])
        assert picked.skill_kept().tolist() == [False, True]
    with pytest.raises(ValueError, match="fast architecture only"):
        build_motion_denoiser(MotionConfig(architecture="paper", condition="target"))


def test_a_cm_checkpoint_round_trips(tiny_data, trained):
    payload = load_checkpoint(trained / CM_FILE, "cm")
    assert payload["config"]["condition"] == "target" and payload["config"]["steps"] == 4
    assert payload["meta"]["config_name"] == "tiny" and payload["model"]["step"] == 3
    meta = payload["meta"]
    assert meta["val_loss"] is not None and meta["validation"]["windows"] > 0
    assert not set(meta["train"]["players"]) & set(meta["validation"]["players"])
    # The EMA and raw weights a checkpoint holds give the outputs of the model that saved them.
    task = CMTask(CMTask.configs["tiny"](), stats_of(payload, "feature_stats"), stats_of(payload, "trajectory_stats"))
    network = task.build()
    state = TrainingState(network, EMA(network), torch.optim.AdamW(network.parameters()))
    train_set, _ = load_windows(tiny_data, stride=20, progress=False)
    batch = next(iter(DataLoader(train_set, batch_size=4)))
    task.losses(network, batch)["total"].backward()
    state.optimizer.step()
    state.ema.update(network)
    save_checkpoint(trained / "copy.pt", checkpoint_payload(task, state, {"note": "test"}))
    copy = load_checkpoint(trained / "copy.pt", "cm")
    condition = task.condition(batch, task.feature_stats.normalise(batch["features"][:, :10]))
    x_t, t = torch.randn(4, 45, FEATURE_DIM), torch.full((4,), 2)
    network.eval()
    with torch.no_grad():
        for weights, original in (("ema", state.ema.model), ("raw", network)):
            assert torch.equal(model_from_checkpoint(copy, weights)(x_t, t, condition), original(x_t, t, condition))
        assert not torch.equal(state.ema.model(x_t, t, condition), network(x_t, t, condition))


def test_continue_resumes_an_unfinished_cm_run_and_leaves_a_finished_one(tiny_data, tmp_path):
    path = tmp_path / CM_FILE
    first = train(settings(tiny_data, tmp_path, steps=3, schedule_steps=5, keep_going=True, save_every=1))
    assert first["steps"] == 3 and "unchanged" not in first
    more = train(settings(tiny_data, tmp_path, steps=5, keep_going=True, save_every=1))
    payload = load_checkpoint(path, "cm")
    assert more["steps"] == payload["model"]["step"] == payload["model"]["ema_updates"] == 5
    assert [(piece["from_step"], piece["to_step"]) for piece in more["pieces"]] == [(0, 3), (3, 5)]
    assert {float(p["step"]) for p in payload["model"]["optimizer"]["state"].values()} == {5.0}
    written = path.read_bytes()
    assert train(settings(tiny_data, tmp_path, steps=5, keep_going=True))["unchanged"] and path.read_bytes() == written
    with pytest.raises(UserError, match="other settings.*seed"):
        train(settings(tiny_data, tmp_path, steps=6, keep_going=True, seed=3))


def test_the_cli_trains_the_cm_with_its_own_recipe_and_ships_it_with_a_card(tiny_data, tmp_path, capsys):
    parser = build_parser()
    recipe = parser.parse_args(["train", "cm", "--data", "d", "--out", "o"])
    motion = parser.parse_args(["train", "motion", "--data", "d", "--out", "o"])
    assert (recipe.steps, recipe.batch_size, recipe.config) == (CM_RUN_STEPS, 128, None)
    assert (motion.steps, motion.batch_size) == (5000, 256)
    assert main(["train", "cm", "--data", str(tiny_data), "--out", str(tmp_path / "run"), "--config", "tiny",
                 "--steps", "3", "--batch-size", "8", "--val-every", "2"]) == 0
    assert f"wrote {tmp_path / 'run' / CM_FILE}: 3 steps" in capsys.readouterr().out
    assert main(["models", "ship-cm", str(tmp_path / "run"), str(tmp_path / "models" / "cm")]) == 0
    shipped = load_checkpoint(tmp_path / "models" / "cm" / CM_FILE, "cm")
    assert "model" not in shipped and shipped["meta"]["steps"] == 3
    card = (tmp_path / "models" / "cm" / CARD).read_text()
    assert card.startswith("# CM baseline (CAMDM-style)") and "## CM baseline (`cm`)" in card
    assert "condition=target" in card and "3 steps at batch 8" in card and "validation loss (validation players" in card
    assert load_cm(tmp_path / "models" / "cm").steps == 4
    assert main(["models", "ship-cm", str(tmp_path / "none"), str(tmp_path / "elsewhere")]) == 2
    assert "smgdiff train cm" in capsys.readouterr().err


def test_load_cm_takes_no_folder_and_names_the_command_for_a_missing_model(tmp_path):
    assert load_cm(None) is None
    with pytest.raises(UserError, match=r"no CM model at .*cm\.pt; train one with `smgdiff train cm --data DIR"):
        load_cm(tmp_path)


def world_start(tiny_clips, frames: int = 100):
    """The first `frames` frames of two clips as world features, their root trajectory and skills."""
    clips = list(tiny_clips.values())[:2]
    features = torch.stack([encode_clip(clip)[:frames] for clip in clips])
    return features, trajectory_from_features(features)


def test_the_cm_generates_motion_through_the_rollout_deterministically(trained, tiny_clips):
    cm = load_cm(trained)
    features, trajectory = world_start(tiny_clips)
    skill = torch.tensor([0, 2])

    def generate(seeds):
        return rollout(cm, features[:, :10], trajectory, skill, 70, generator=[torch.Generator().manual_seed(s) for s in seeds],
                       use_tgm=True, cleanup=CleanupConfig())

    motion = generate((1, 2))
    assert motion.shape == (2, 70, FEATURE_DIM) and torch.isfinite(motion).all()
    assert torch.equal(motion[:, :10], features[:, :10])
    assert torch.equal(generate((1, 2)), motion) and not torch.equal(generate((3, 4)), motion)
    # Its planned path is the straight one to the last waypoint, whose target it then follows.
    waypoints, past = trajectory[:, 10:55:15].clone(), trajectory[:, :10]
    path = cm.future_trajectory(skill, waypoints, past)
    assert path.shape == (2, 45, 4) and torch.equal(path[:, -1], waypoints[:, -1])
    assert cm.future_motion(skill, features[:, :10], path, torch.Generator().manual_seed(0)).shape == (2, 45, FEATURE_DIM)


def test_the_cm_plays_under_the_controller_as_protocol_2_drives_it(trained):
    controller = Engine(load_cm(trained), cleanup=CleanupConfig()).new_controller(seed=5)
    chunk = controller.step(Control((1.0, 1.0), 0.7, "dribble"), 20)
    assert chunk.count == 20 and np.isfinite(chunk.root).all()
    # The wish (from which the CM's target comes) goes where the input points: +x and +z.
    travel = chunk.trajectory["wished"][-1, :2] - chunk.root[0, [0, 2]]
    assert travel[0] > 1 and travel[1] > 1


def test_the_evaluation_compares_the_trained_cm_and_names_the_stand_in_otherwise(trained, tiny_model_dir, tiny_clips):
    pipeline, database = Pipeline.load(tiny_model_dir), MotionDatabase(list(tiny_clips.values()))
    cm = load_cm(trained)
    rows = {method.name: method for method in comparison_methods(pipeline, database, cm=cm)}
    assert rows["CM"].model is cm and rows["CM"].steps == 4 and rows["CM"].cleanup == rows["SMGDiff"].cleanup
    stand_in = [method.name for method in comparison_methods(pipeline, database)]
    assert "CM (SMGDiff denoiser)" in stand_in and "CM" not in stand_in


def test_bench_train_times_a_cm_step(tiny_data, capsys):
    threads = torch.get_num_threads()
    try:
        assert main(["bench", "train", "--data", str(tiny_data), "--kind", "cm", "--config", "tiny", "--batch-size", "8",
                     "--steps", "2", "--warmup", "0", "--threads", "1"]) == 0
    finally:
        torch.set_num_threads(threads)
    rows = [line.split() for line in capsys.readouterr().out.splitlines()[2:]]
    assert [row[:3] for row in rows] == [["cm", "tiny", "8"]] and float(rows[0][11]) > 0
