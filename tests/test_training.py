"""Losses and the trainer: tiny models on a tiny synthetic dataset, real optimisation, real files."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from torch.utils.data import DataLoader

from smgdiff.cli import main
from smgdiff.data.soccerx import write_tree
from smgdiff.data.synth.dataset import GENERATOR, write_dataset
from smgdiff.data.windows import WindowDataset, compute_stats
from smgdiff.motion.stats import FeatureStats
from smgdiff.motion.window import PAST, WINDOW
from smgdiff.errors import UserError
from smgdiff.models.checkpoint import ADDED_LATER, load_checkpoint, model_from_checkpoint, save_checkpoint
from smgdiff.training.losses import motion_losses
from smgdiff.models.motion import MotionCondition, MotionConfig
from smgdiff.models.pipeline import MOTION_FILE, TRAJECTORY_FILE, Pipeline
from smgdiff.training.ship import _history, _section
from smgdiff.training.loop import train
from smgdiff.training.optimisation import EMA, TrainingState, checkpoint_payload, learning_rate_factor
from smgdiff.training.record import recorded_pieces
from smgdiff.training.settings import TrainSettings
from smgdiff.training.tasks import MotionTask, TrajectoryTask
from smgdiff.training.windows import WeightedDistributedSampler, kick_windows, load_windows, sampling_weights, skill_weights
from smgdiff.models.trajectory import TrajectoryCondition
from smgdiff.motion.clip import Clip
from smgdiff.motion.layout import BALL_ROWS, FEATURE_DIM, Slices
from smgdiff.rotations import matrix_to_6d
from smgdiff.skeleton import NUM_JOINTS
from smgdiff.skills import SKILL_INDEX

TINY = {"motion": "tiny", "trajectory": "tiny"}


pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("data") / "synth"
    write_dataset(folder, clips=8, players=4, seed=1, workers=1, progress=False)
    return folder


@pytest.fixture(scope="module")
def windows(dataset):
    train_set, _ = load_windows(dataset, stride=8, progress=False)
    return train_set, *compute_stats(train_set)


def fixed_batch(train_set: WindowDataset, size: int = 16) -> dict:
    return next(iter(DataLoader(train_set, batch_size=size, shuffle=True, generator=torch.Generator().manual_seed(0))))


def settings(dataset, out, kind, **options) -> TrainSettings:
    values = dict(kind=kind, data=dataset, out=out, config=TINY[kind], steps=4, batch_size=8, val_every=2,
                  save_every=100, progress=False)
    return TrainSettings(**{**values, **options})


def standing_features(frames: int = 45, step=(0.0, 0.0, 0.0), planted: float = 1.0) -> torch.Tensor:
    """[1, T, 160] of a rest pose whose root moves `step` metres a frame; feet labelled planted."""
    features = torch.zeros(1, frames, FEATURE_DIM)
    features[..., Slices.ROOT_POS] = torch.tensor([0.0, 0.95, 0.0]) + torch.arange(frames)[:, None] * torch.tensor(step)
    features[..., Slices.ROTATIONS] = matrix_to_6d(torch.eye(3)).repeat(NUM_JOINTS)
    features[..., Slices.FOOT_GROUND] = planted
    return features


def test_foot_loss_counts_only_sliding_on_planted_frames():
    identity = FeatureStats(torch.zeros(FEATURE_DIM), torch.ones(FEATURE_DIM))
    config = MotionConfig()
    still = standing_features()
    sliding = standing_features(step=(0.02, 0.0, 0.0))
    assert motion_losses(still, still, identity, config)["foot"] == 0
    # The target's labels decide: feet sliding 2 cm a frame where the target plants them cost
    # (0.02 m)^2 per joint and step; where the target's feet are off the ground, nothing.
    assert motion_losses(sliding, still, identity, config)["foot"] == pytest.approx(0.02**2, rel=1e-4)
    assert motion_losses(sliding, standing_features(planted=0.0), identity, config)["foot"] == 0
    exact = motion_losses(sliding, sliding, identity, config)
    assert exact["simple"] == exact["velocity"] == exact["position"] == 0


def test_ball_loss_counts_only_the_ball_rows():
    identity = FeatureStats(torch.zeros(FEATURE_DIM), torch.ones(FEATURE_DIM))
    target = standing_features()
    kicked = target.clone()
    kicked[..., Slices.BALL_VEL] = 9.0     # 3 of the 9 ball rows off by 9
    kicked[..., Slices.FOOT_BALL] = 1.0    # 2 more off by 1
    posed = target.clone()
    posed[..., Slices.ROOT_POS.start + 1] += 0.3
    plain, weighted = MotionConfig(), MotionConfig(loss_ball=2.0)
    assert motion_losses(kicked, target, identity, weighted)["ball"] == pytest.approx((3 * 81 + 2) / 9)
    assert motion_losses(posed, target, identity, weighted)["ball"] == 0
    off = motion_losses(kicked, target, identity, plain)
    assert motion_losses(kicked, target, identity, weighted)["total"] == pytest.approx(off["total"] + 2 * off["ball"])
    assert sorted(BALL_ROWS) == [147, 148, 149, 150, 151, 152, 153, 158, 159]


def fixed_loss(task, model, batch) -> float:
    """The loss with the same noise, steps and dropout every time, in eval mode."""
    model.eval()
    with torch.no_grad():
        loss = float(task.losses(model, batch, torch.Generator().manual_seed(1))["total"])
    model.train()
    return loss


@pytest.mark.parametrize("task_type", [MotionTask, TrajectoryTask])
def test_tiny_model_overfits_one_batch(windows, task_type):
    train_set, feature_stats, trajectory_stats = windows
    torch.manual_seed(0)
    task = task_type(task_type.configs["tiny"](), feature_stats, trajectory_stats)
    model = task.build()
    batch = fixed_batch(train_set)
    optimizer = torch.optim.AdamW(model.parameters(), lr=2e-3)
    before = fixed_loss(task, model, batch)
    for _ in range(150):
        loss = task.losses(model, batch)["total"]
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    assert fixed_loss(task, model, batch) < 0.5 * before


def motion_output(model, batch, task) -> torch.Tensor:
    features = task.feature_stats.normalise(batch["features"])
    condition = MotionCondition.of(batch["skill"], features[:, :10], task.trajectory_stats.normalise(batch["future_trajectory"]))
    return model(features[:, 10:], torch.full(batch["skill"].shape, 3), condition)


def trajectory_output(model, batch, task) -> torch.Tensor:
    stats = task.trajectory_stats
    condition = TrajectoryCondition.of(batch["skill"], stats.normalise(batch["waypoints"]),
                                       stats.normalise(batch["past_trajectory"]))
    return model.sample(condition, torch.Generator().manual_seed(2))


@pytest.mark.parametrize("task_type, output", [(MotionTask, motion_output), (TrajectoryTask, trajectory_output)])
def test_checkpoint_round_trip_gives_identical_outputs(windows, tmp_path, task_type, output):
    train_set, feature_stats, trajectory_stats = windows
    task = task_type(task_type.configs["tiny"](), feature_stats, trajectory_stats)
    network = task.build()
    state = TrainingState(network, EMA(network), torch.optim.AdamW(network.parameters()))
    batch = fixed_batch(train_set, 4)
    task.losses(network, batch)["total"].backward()
    state.optimizer.step()
    state.ema.update(network)
    save_checkpoint(tmp_path / "model.pt", checkpoint_payload(task, state, {"note": "test"}))
    payload = load_checkpoint(tmp_path / "model.pt", kind=task.kind)
    network.eval()
    with torch.no_grad():
        for weights, original in (("ema", state.ema.model), ("raw", network)):
            assert torch.equal(output(model_from_checkpoint(payload, weights), batch, task), output(original, batch, task))
        assert not torch.equal(output(state.ema.model, batch, task), output(network, batch, task))


def test_resume_continues_from_the_saved_step(dataset, tmp_path):
    first = train(settings(dataset, tmp_path, "motion", steps=3))
    saved = load_checkpoint(tmp_path / MOTION_FILE, "motion")
    assert first["steps"] == saved["model"]["step"] == 3
    resumed = train(settings(dataset, tmp_path, "motion", steps=5, resume=True, config=None))
    payload = load_checkpoint(tmp_path / MOTION_FILE, "motion")
    assert resumed["steps"] == payload["model"]["step"] == 5
    assert payload["model"]["ema_updates"] == 5
    optimizer_steps = {float(p["step"]) for p in payload["model"]["optimizer"]["state"].values()}
    assert optimizer_steps == {5.0}
    assert payload["config"] == saved["config"] and resumed["wall_seconds"] > first["wall_seconds"]
    with pytest.raises(UserError, match="already trained 5 steps"):
        train(settings(dataset, tmp_path, "motion", steps=5, resume=True, config=None))


def test_continue_resumes_an_unfinished_run_and_leaves_a_finished_one(dataset, tmp_path):
    """`make train` again after an interruption: --continue starts where nothing is, goes on with
    an unfinished run, and leaves a finished one as it is."""
    path = tmp_path / MOTION_FILE
    # A 5-step run cut short at step 3 (a run of 3 steps on the 5-step schedule is that run's
    # state then), then the recipe again.
    first = train(settings(dataset, tmp_path, "motion", steps=3, schedule_steps=5, keep_going=True, save_every=1))
    assert first["steps"] == 3 and "unchanged" not in first
    assert [(piece["from_step"], piece["to_step"]) for piece in first["pieces"]] == [(0, 3)]
    more = train(settings(dataset, tmp_path, "motion", steps=5, keep_going=True, save_every=1))
    payload = load_checkpoint(path, "motion")
    assert more["steps"] == payload["model"]["step"] == payload["model"]["ema_updates"] == 5
    assert more["wall_seconds"] > first["wall_seconds"]
    # Made in two pieces: the card says so, with each piece's steps and minutes.
    assert [(piece["from_step"], piece["to_step"]) for piece in more["pieces"]] == [(0, 3), (3, 5)]
    assert sum(piece["seconds"] for piece in more["pieces"]) == pytest.approx(more["wall_seconds"])
    card = _section("Motion denoiser", payload, 1.0)
    assert "in 2 pieces (resumed after interruptions): steps 0-3 in " in card and "; steps 3-5 in " in card
    assert "pieces" not in _section("Motion denoiser", load_checkpoint(path, "motion") | {"meta": first}, 1.0)
    # A record that does not end at the run's step (66f61ee's kept the first save's piece only)
    # is taken as one piece of the run's whole time.
    stale = dict(more, pieces=[dict(more["pieces"][0], to_step=1)])
    assert recorded_pieces(stale) == [{"from_step": 0, "to_step": 5, "seconds": more["wall_seconds"],
                                      "hardware": more["hardware"]}]
    written = path.read_bytes()
    again = train(settings(dataset, tmp_path, "motion", steps=5, keep_going=True))
    assert again["unchanged"] and again["steps"] == 5 and path.read_bytes() == written


def test_continue_goes_on_with_a_fine_tune_from_its_own_start(dataset, tmp_path):
    """An unfinished --init-from run is resumed, not started again from the base weights."""
    train(settings(dataset, tmp_path / "base", "trajectory", steps=3))
    tune = dict(init_from=tmp_path / "base" / TRAJECTORY_FILE, config=None, balance_skills=1.0, keep_going=True,
                schedule_steps=6)
    train(settings(dataset, tmp_path, "trajectory", steps=2, **tune))
    # Gone, the base cannot be started from again: only a resumed run can finish.
    (tmp_path / "base" / TRAJECTORY_FILE).unlink()
    meta = train(settings(dataset, tmp_path, "trajectory", steps=4, **tune))
    four = load_checkpoint(tmp_path / TRAJECTORY_FILE, "trajectory")
    assert four["model"]["step"] == four["model"]["ema_updates"] == 4
    assert meta["init_from"]["path"] == str(tmp_path / "base" / TRAJECTORY_FILE)
    assert {float(p["step"]) for p in four["model"]["optimizer"]["state"].values()} == {4.0}


def test_continue_refuses_a_run_of_other_settings_and_writes_nothing(dataset, tmp_path, capsys):
    path = tmp_path / MOTION_FILE
    train(settings(dataset, tmp_path, "motion", steps=2))
    written = path.read_bytes()
    for changed, named in ((dict(lr=1e-3), "learning_rate"), (dict(balance_skills=1.0), "balance_skills"),
                           (dict(seed=4), "seed"), (dict(init_from=path), "init_from")):
        options = dict(dict(config=None) if "init_from" in changed else {}, **changed)
        with pytest.raises(UserError, match=f"other settings.*{named}"):
            train(settings(dataset, tmp_path, "motion", steps=4, keep_going=True, **options))
    assert path.read_bytes() == written
    common = ("--data", dataset, "--out", tmp_path, "--steps", "4", "--batch-size", "8", "--continue")
    assert "leave out --resume and --force" in run_cli_error(capsys, "motion", *common, "--force")


def test_cli_trains_both_stages_into_a_folder_the_pipeline_loads(dataset, tmp_path, capsys):
    for kind in ("trajectory", "motion"):
        assert main(["train", kind, "--data", str(dataset), "--out", str(tmp_path), "--config", "tiny",
                     "--steps", "3", "--batch-size", "8", "--val-every", "2"]) == 0
        assert f"wrote {tmp_path / (TRAJECTORY_FILE if kind == 'trajectory' else MOTION_FILE)}: 3 steps" in capsys.readouterr().out
    pipeline = Pipeline.load(tmp_path)
    assert pipeline.meta["motion"]["val_loss"] is not None and pipeline.meta["motion"]["validation"]["clips"] > 0
    generator = torch.Generator().manual_seed(0)
    skills = torch.tensor([0, 4])
    trajectory = pipeline.future_trajectory(skills, torch.randn(2, 3, 4), torch.randn(2, 10, 4), generator)
    motion = pipeline.future_motion(skills, torch.randn(2, 10, FEATURE_DIM), trajectory, generator)
    assert trajectory.shape == (2, 45, 4) and motion.shape == (2, 45, FEATURE_DIM)
    assert torch.isfinite(trajectory).all() and torch.isfinite(motion).all()


def run_cli_error(capsys, *args) -> str:
    assert main(["train", *map(str, args)]) == 2
    return capsys.readouterr().err


def test_clear_errors(dataset, tmp_path, capsys):
    common = ("--out", tmp_path, "--config", "tiny", "--steps", "2", "--batch-size", "8")
    assert "is not a folder" in run_cli_error(capsys, "motion", "--data", tmp_path / "missing", *common)
    (tmp_path / "empty" / "clip" / "Part1").mkdir(parents=True)
    assert "no usable clips in" in run_cli_error(capsys, "motion", "--data", tmp_path / "empty", *common)
    short = Clip("short", "dribble", torch.zeros(30, 3), torch.zeros(30, NUM_JOINTS, 3), torch.ones(30, 3), torch.zeros(30, 3))
    write_tree(tmp_path / "short", [short])
    assert "no training windows in" in run_cli_error(capsys, "motion", "--data", tmp_path / "short", *common)
    assert main(["train", "motion", "--data", str(dataset), *map(str, common)]) == 0
    assert "pass --resume to continue it or --force" in run_cli_error(capsys, "motion", "--data", dataset, *common)
    shutil.copy(tmp_path / MOTION_FILE, tmp_path / TRAJECTORY_FILE)
    message = run_cli_error(capsys, "trajectory", "--data", dataset, "--out", tmp_path, "--steps", "4", "--resume")
    assert "holds a motion model, but a trajectory model is needed" in message


def test_two_process_torchrun_training_finishes_and_saves(dataset, tmp_path):
    command = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
               "-m", "smgdiff", "train", "trajectory", "--data", str(dataset), "--out", str(tmp_path),
               "--config", "tiny", "--steps", "3", "--batch-size", "8"]
    result = subprocess.run(command, env={**os.environ, "OMP_NUM_THREADS": "1"}, capture_output=True, text=True,
                            timeout=180)
    assert result.returncode == 0, result.stderr[-2000:]
    payload = load_checkpoint(tmp_path / TRAJECTORY_FILE, "trajectory")
    assert payload["model"]["step"] == 3 and payload["meta"]["processes"] == 2


def test_balanced_sampling_draws_every_skill_about_equally_and_splits_one_draw(windows):
    train_set = windows[0]
    skills = torch.tensor([SKILL_INDEX[train_set.clips[clip].skill] for clip, _ in train_set.windows])
    present = torch.unique(skills)
    natural = torch.bincount(skills, minlength=6)[present].double()
    weights = skill_weights(train_set, 1.0)
    per_skill = torch.stack([weights[skills == s].sum() for s in present])
    assert torch.allclose(per_skill, per_skill[0].expand_as(per_skill))
    assert torch.equal(skill_weights(train_set, 0.0), torch.ones(len(train_set), dtype=torch.float64))
    sampler = WeightedDistributedSampler(weights, seed=3)
    drawn = torch.cat([torch.tensor(list(sampler)) for sampler.epoch in range(40)])
    shares = torch.bincount(skills[drawn], minlength=6)[present].double() / len(drawn)
    assert (shares - 1 / len(present)).abs().max() < 0.03
    assert natural.max() / natural.min() > 1.5  # the data's own mix is not balanced
    # Two processes split one epoch's draw between them, and the next epoch draws afresh.
    ranks = [WeightedDistributedSampler(weights, 2, rank, seed=3) for rank in (0, 1)]
    halves = [list(rank) for rank in ranks]
    whole = torch.multinomial(weights, 2 * len(ranks[0]), replacement=True, generator=torch.Generator().manual_seed(3))
    assert halves[0] == whole[0::2].tolist() and halves[1] == whole[1::2].tolist()
    ranks[0].set_epoch(1)
    assert list(ranks[0]) != halves[0]


def test_init_from_starts_a_new_run_from_another_checkpoints_weights(dataset, tmp_path):
    first = tmp_path / "first"
    train(settings(dataset, first, "motion", steps=3))
    source = load_checkpoint(first / MOTION_FILE, "motion")
    meta = train(settings(dataset, tmp_path / "tuned", "motion", steps=2, config=None, lr=1e-9,
                          init_from=first / MOTION_FILE, balance_skills=1.0))
    tuned = load_checkpoint(tmp_path / "tuned" / MOTION_FILE, "motion")
    assert tuned["model"]["step"] == 2 and meta["init_from"]["steps"] == 3 and meta["balance_skills"] == 1.0
    # Which version of the built-in set each run saw goes on the model card.
    assert meta["data_generator"] == meta["init_from"]["data_generator"] == GENERATOR
    card = _section("Motion denoiser", tuned, 1.0)
    assert f"`{dataset}` ({GENERATOR})" in card
    assert f"data {GENERATOR};" in card
    assert "data version not recorded" in _history({"init_from": {"steps": 1}})[0]
    base, own = meta["init_from"]["wall_seconds"] / 60, meta["wall_seconds"] / 60
    assert f"- With the run it started from: 3 + 2 steps, {base:.1f} + {own:.1f} = {base + own:.1f} min." in card
    assert "With the run it started from" not in _section("Motion denoiser", source, 1.0)
    assert tuned["config"] == source["config"]
    assert torch.equal(tuned["feature_stats"]["mean"], source["feature_stats"]["mean"])
    # A learning rate of 1e-9 leaves the weights where the source's EMA had them.
    for name, value in source["ema"].items():
        assert torch.allclose(tuned["ema"][name], value, atol=1e-5), name
    # A resumed run draws windows as the run it continues did, unless told otherwise.
    resumed = train(settings(dataset, tmp_path / "tuned", "motion", steps=3, config=None, resume=True))
    assert resumed["balance_skills"] == 1.0 and resumed["kick_weight"] == 1.0 and resumed["init_from"]["steps"] == 3
    with pytest.raises(UserError, match="pass one of them"):
        train(settings(dataset, tmp_path / "tuned", "motion", config=None, init_from=first / MOTION_FILE, resume=True))
    with pytest.raises(UserError, match="leave --config out"):
        train(settings(dataset, tmp_path / "other", "motion", init_from=first / MOTION_FILE))
    with pytest.raises(UserError, match="holds a motion model, but a trajectory model is needed"):
        train(settings(dataset, tmp_path / "other", "trajectory", config=None, init_from=first / MOTION_FILE))
    with pytest.raises(UserError, match="must be in"):
        train(settings(dataset, tmp_path / "other", "motion", balance_skills=2.0))


def test_loss_ball_overrides_the_config_a_run_starts_from(dataset, tmp_path):
    first = tmp_path / "first"
    train(settings(dataset, first, "motion", steps=2))
    assert load_checkpoint(first / MOTION_FILE, "motion")["config"]["loss_ball"] == 0.0
    code = main(["train", "motion", "--data", str(dataset), "--out", str(tmp_path / "tuned"), "--steps", "2",
                 "--batch-size", "8", "--init-from", str(first / MOTION_FILE), "--loss-ball", "0.5"])
    tuned = load_checkpoint(tmp_path / "tuned" / MOTION_FILE, "motion")
    assert code == 0 and tuned["config"]["loss_ball"] == 0.5
    assert {**tuned["config"], "loss_ball": 0.0} == load_checkpoint(first / MOTION_FILE, "motion")["config"]
    # A resumed run keeps the weight it was trained with unless told otherwise.
    train(settings(dataset, tmp_path / "tuned", "motion", steps=3, config=None, resume=True))
    assert load_checkpoint(tmp_path / "tuned" / MOTION_FILE, "motion")["config"]["loss_ball"] == 0.5
    with pytest.raises(UserError, match="the trajectory model has none"):
        train(settings(dataset, tmp_path / "other", "trajectory", loss_ball=1.0))
    with pytest.raises(UserError, match="--loss-ball must be at least 0"):
        train(settings(dataset, tmp_path / "other", "motion", loss_ball=-1.0))
    with pytest.raises(SystemExit):
        main(["train", "trajectory", "--data", str(dataset), "--out", str(tmp_path / "t"), "--loss-ball", "1"])


def test_a_checkpoint_from_before_the_skill_embedding_loads_and_fine_tunes(dataset, tmp_path):
    """Shipped checkpoints predate the noisy-token skill embedding and the null skill: they load
    with those at their initial values; a resume cannot restore its optimiser, --init-from can."""
    train(settings(dataset, tmp_path / "new", "motion", steps=2))
    payload = load_checkpoint(tmp_path / "new" / MOTION_FILE, "motion")
    for state in (payload["ema"], payload["model"]["weights"]):
        for name in ADDED_LATER["motion"]:
            del state[name]
    old = tmp_path / "old" / MOTION_FILE
    old.parent.mkdir()
    save_checkpoint(old, payload)
    model = model_from_checkpoint(load_checkpoint(old, "motion"))
    assert torch.count_nonzero(model.embed.noisy_skill.weight) == 0
    with pytest.raises(UserError, match="--init-from instead of --resume"):
        train(settings(dataset, tmp_path / "old", "motion", steps=4, resume=True, config=None))
    train(settings(dataset, tmp_path / "tuned", "motion", steps=2, config=None, init_from=old))
    broken = dict(payload, ema={name: value for name, value in payload["ema"].items() if name != "head.bias"})
    with pytest.raises(UserError, match="missing or unexpected head.bias"):
        model_from_checkpoint(broken)


def test_a_run_can_stop_early_on_a_longer_learning_rate_schedule(dataset, tmp_path):
    meta = train(settings(dataset, tmp_path, "motion", steps=2, schedule_steps=100, lr=1e-3))
    optimizer = load_checkpoint(tmp_path / MOTION_FILE, "motion")["model"]["optimizer"]
    # The last step (index 1) ran at the rate of step 1 of a 100-step schedule, still warming up.
    assert optimizer["param_groups"][0]["lr"] == pytest.approx(1e-3 * learning_rate_factor(1, 100))
    assert learning_rate_factor(1, 100) != learning_rate_factor(1, 2) and meta["schedule_steps"] == 100
    with pytest.raises(UserError, match="must be at least --steps"):
        train(settings(dataset, tmp_path / "other", "motion", steps=5, schedule_steps=4))


def kicked_clip(frames: int, kick: int, skill: str = "shoot") -> Clip:
    """A standing player beside a ball at rest that is kicked away at 20 m/s from frame `kick`."""
    root = torch.tensor([0.0, 0.95, 0.0]).repeat(frames, 1)
    ball = torch.tensor([0.0, 0.11, 0.4]).repeat(frames, 1)
    after = torch.arange(frames) >= kick
    ball[after, 2] += 20.0 / 30 * (torch.arange(frames)[after] - kick + 1)
    return Clip(f"kick_{kick}", skill, root, torch.zeros(frames, NUM_JOINTS, 3), ball, torch.zeros(frames, 3))


def test_kick_weight_draws_the_windows_with_a_kick_ahead_more_often():
    dataset = WindowDataset([kicked_clip(100, kick=60), kicked_clip(100, kick=60, skill="dribble")], stride=1)
    kicks = kick_windows(dataset)
    starts = torch.tensor([start for _, start in dataset.windows])
    # A window holds the kick when frame 60 is among its future frames (start + 10 .. start + 54).
    assert torch.equal(kicks, (starts + PAST <= 60) & (60 < starts + WINDOW))
    weights = sampling_weights(dataset, balance=0.0, kick_weight=3.0)
    assert torch.equal(weights, torch.where(kicks, 3.0, 1.0).double())
    assert torch.equal(sampling_weights(dataset, 0.0, 1.0), torch.ones(len(dataset), dtype=torch.float64))
    with pytest.raises(UserError, match="--kick-weight must be positive"):
        train(TrainSettings(kind="motion", data=Path("unused"), out=Path("unused"), kick_weight=0.0))
