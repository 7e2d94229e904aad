"""The built-in dataset: determinism, the files and manifest, the physics of the ground truth,
all-or-nothing writing and `smgdiff data synth`. One small set is generated per module."""
import json

import numpy as np
import pytest
import torch

from smgdiff.cli import main
from smgdiff.data.soccerx import MANIFEST, read_tree
from smgdiff.data.synth import generate
from smgdiff.data.synth.dataset import GENERATOR, stale_note, update_action, write_dataset
from smgdiff.data.splits import manifest_groups
from smgdiff.data.synth.players import sample_players
from smgdiff.errors import UserError
from smgdiff.motion.clip import BALL_RADIUS, FPS
from smgdiff.motion.features import ball_control_weight, foot_ground_contacts, frame_displacement
from smgdiff.skeleton import FOOT_JOINTS
from smgdiff.skills import SKILLS

SET_CLIPS, SET_PLAYERS = 24, 6
MAX_FOOT_SLIDE = 0.005       # m per frame, mean over the foot joints' ground-contact frames
BALL_SINK_TOLERANCE = 0.01   # m below the radius height
KICK_ACCELERATION = 2.0      # m/s^2: a sharper velocity change needs a foot on the ball
FOOT_ON_BALL = 0.05          # m from a foot joint to the ball's surface
# m above the radius height: the ball is off the ground (flying or bouncing). Not 1 cm: a bounce's
# last airborne frame can be under 1 cm up, and its landing is a sharp change with no foot near.
AIRBORNE_MARGIN = 0.001


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """(folder, manifest, clips by name) of a small set with every skill."""
    out = tmp_path_factory.mktemp("synth") / "set"
    write_dataset(out, clips=SET_CLIPS, players=SET_PLAYERS, seed=3, progress=False)
    manifest = json.loads((out / MANIFEST).read_text())
    report = read_tree(out, progress=False)
    return out, manifest, report, {clip.name: clip for clip in report.clips}


def clip_tensors(folder) -> dict:
    return {path.relative_to(folder).as_posix(): torch.load(path, weights_only=True)
            for path in sorted(folder.glob("clip/Part*/*.pt"))}


def within_one_frame(mask: torch.Tensor) -> torch.Tensor:
    """True where `mask` holds at this frame, the one before or the one after."""
    spread = mask.clone()
    spread[1:] |= mask[:-1]
    spread[:-1] |= mask[1:]
    return spread


def test_same_seed_same_files_with_any_worker_count_other_seed_differs(tmp_path):
    runs = {name: tmp_path / name for name in ("one_worker", "two_workers", "other_seed")}
    write_dataset(runs["one_worker"], clips=3, players=2, seed=11, workers=1, progress=False)
    write_dataset(runs["two_workers"], clips=3, players=2, seed=11, workers=2, progress=False)
    write_dataset(runs["other_seed"], clips=3, players=2, seed=12, workers=2, progress=False)
    first, second, other = (clip_tensors(folder) for folder in runs.values())
    assert list(first) == list(second) and len(first) == 3
    for file, record in first.items():
        for key, value in record.items():
            same = torch.equal(value, second[file][key]) if torch.is_tensor(value) else value == second[file][key]
            assert same, f"{file} {key} differs between two runs with seed 11"
    assert (runs["one_worker"] / MANIFEST).read_text() == (runs["two_workers"] / MANIFEST).read_text()
    assert list(other) == list(first)  # the same names: the first clips go round the skills
    assert all(not torch.equal(record["human_poses"], other[file]["human_poses"]) for file, record in first.items())


def test_reader_loads_every_clip_every_skill_and_the_manifest_agrees(dataset):
    out, manifest, report, clips = dataset
    assert report.skipped == [] and report.broken == []
    assert len(report.clips) == SET_CLIPS == len(manifest["clips"])
    assert {clip.skill for clip in report.clips} == set(SKILLS)
    groups = [set(manifest["split"][group]) for group in ("train", "validation", "test")]
    assert all(groups) and sum(map(len, groups)) == len(set.union(*groups)) == len(manifest["players"])
    for entry in manifest["clips"]:
        clip = clips[entry["name"]]
        assert (clip.player, clip.skill, clip.frames) == (entry["player"], entry["skill"], entry["frames"])
        assert entry["player"] in manifest["split"][manifest["players"][entry["player"]]["split"]]
        assert entry["file"].startswith("clip/Part1/") and (out / entry["file"]).is_file()
        assert 3 * FPS <= clip.frames <= 20 * FPS, f"{clip.name} ({entry['kind']}) has {clip.frames} frames"
    assert manifest["totals"]["frames"] == sum(clip.frames for clip in report.clips)


def test_skills_option_keeps_only_those_skills_each_at_least_once(tmp_path):
    write_dataset(tmp_path / "set", clips=3, players=2, skills=["beat", "shoot"], progress=False)
    manifest = json.loads((tmp_path / "set" / MANIFEST).read_text())
    assert sorted(entry["skill"] for entry in manifest["clips"])[:2] == ["shoot", "trick"]
    assert {entry["skill"] for entry in manifest["clips"]} == {"shoot", "trick"}


def test_feet_do_not_slide_during_ground_contact(dataset):
    _, manifest, _, clips = dataset
    slides = {}
    for entry in manifest["clips"]:
        joints = clips[entry["name"]].joint_positions().double()
        ground = foot_ground_contacts(joints)
        step = frame_displacement(joints[:, FOOT_JOINTS][..., [0, 2]])
        slides[f"{entry['name']} ({entry['kind']})"] = float((step * ground).sum() / ground.sum())
    worst = sorted(slides.items(), key=lambda item: -item[1])[:5]
    assert worst[0][1] < MAX_FOOT_SLIDE, f"mean foot slide in contact, m/frame, worst clips: {worst}"


def test_ball_never_sinks_into_the_ground(dataset):
    _, _, report, _ = dataset
    lowest = sorted((float(clip.ball_position[:, 1].min()), clip.name) for clip in report.clips)[:3]
    assert lowest[0][0] >= BALL_RADIUS - BALL_SINK_TOLERANCE, f"lowest ball centre heights, m: {lowest}"


def test_ball_changes_velocity_sharply_only_at_a_foot(dataset):
    _, manifest, _, clips = dataset
    offenders = []
    for entry in manifest["clips"]:
        clip = clips[entry["name"]]
        ball = clip.ball_position.double()
        acceleration = torch.zeros(clip.frames, dtype=torch.float64)
        acceleration[1:-1] = (ball[2:] - 2 * ball[1:-1] + ball[:-2]).norm(dim=-1) * FPS ** 2
        airborne = within_one_frame(ball[:, 1] > BALL_RADIUS + AIRBORNE_MARGIN)
        feet = clip.joint_positions().double()[:, FOOT_JOINTS]
        foot_gap = (feet - ball[:, None]).norm(dim=-1).min(dim=-1).values - BALL_RADIUS
        touched = within_one_frame(foot_gap <= FOOT_ON_BALL)
        for frame in ((acceleration > KICK_ACCELERATION) & ~airborne & ~touched).nonzero().flatten().tolist():
            nearest = float(foot_gap[max(frame - 1, 0):frame + 2].min())
            offenders.append((entry["name"], entry["kind"], frame, round(float(acceleration[frame]), 2), round(nearest, 3)))
    worst = sorted(offenders, key=lambda o: -o[3])[:8]
    assert not offenders, (f"{len(offenders)} ball accelerations above {KICK_ACCELERATION} m/s^2 with no foot "
                           f"within {FOOT_ON_BALL} m of the ball within a frame; worst (clip, kind, frame, "
                           f"m/s^2, nearest foot gap m): {worst}")


def test_shots_leave_the_control_radius(dataset):
    _, manifest, _, clips = dataset
    shots = [entry for entry in manifest["clips"] if "shoot" in entry["kind"]]
    assert shots
    for entry in shots:
        clip = clips[entry["name"]]
        strike = dict(entry["events"])["strike"]
        weight = ball_control_weight(clip.ball_position, clip.root_translation)[strike:]
        free = (weight == 0).nonzero().flatten()
        assert len(free), f"{clip.name} ({entry['kind']}): the ball stays within 2 m after the strike at {strike}"
        assert (weight[int(free[0]):] == 0).all(), f"{clip.name}: the ball comes back within 2 m after leaving"


def ball_speed(clip) -> torch.Tensor:
    """m/s into each frame (frame 0: 0)."""
    return torch.cat([torch.zeros(1), clip.ball_position.diff(dim=0).norm(dim=-1) * FPS])


@pytest.mark.parametrize("seed", range(6))
def test_a_shot_out_of_a_dribble_is_dribbled_up_to_the_strike_and_a_run_up_is_to_a_still_ball(seed):
    """The scripted strike's touch is placed before the dribble touches; they still come (the
    first dataset had none: every shot was a run-up to a ball lying out of reach)."""
    player = sample_players(1, np.random.default_rng(seed))[0]
    clip, info = generate.build_clip("shot", "shoot", player, np.random.default_rng(seed))
    strike = dict(info.events)["strike"]
    weight = ball_control_weight(clip.ball_position, clip.root_translation)[:strike]
    speed = ball_speed(clip)[:strike]
    if info.variant == "dribble":
        assert info.touches >= 2, f"seed {seed}: no dribble touch before the strike"
        assert float(weight.min()) > 0.3, f"seed {seed}: the ball leaves the dribbler before the strike"
        assert float(speed.max()) > 1.0, f"seed {seed}: the ball never moves before the strike"
    else:
        assert info.variant == "run_up" and info.touches == 1
        assert float(speed.max()) < 1e-6 and float(weight[0]) == 0   # a still ball, out of reach at first


def test_a_set_made_by_an_older_generator_is_pointed_out(dataset, tmp_path, capsys):
    folder, manifest, _, _ = dataset
    assert stale_note(folder, manifest) is None and manifest["generator"] == GENERATOR
    old = tmp_path / "old"
    old.mkdir()
    (old / MANIFEST).write_text(json.dumps({**manifest, "generator": "smgdiff-synth 1"}))
    assert manifest_groups(old)["test"] == manifest["split"]["test"]
    assert "was made by smgdiff-synth 1" in capsys.readouterr().err
    assert stale_note(old, {"generator": "mocap"}) is None        # someone else's Soccer-X folder


def test_update_makes_remakes_or_leaves_a_folder_alone(tmp_path, capsys):
    out = tmp_path / "set"
    small = ["--clips", "6", "--players", "4", "--seed", "2", "--workers", "1"]
    assert update_action(out, 6, 4, 2) == "write"
    assert main(["data", "synth", "--out", str(out), *small, "--update"]) == 0
    assert update_action(out, 6, 4, 2) == "current" and update_action(out, 7, 4, 2) == "remake"
    before = clip_tensors(out)
    assert main(["data", "synth", "--out", str(out), *small, "--update"]) == 0
    assert "up to date" in capsys.readouterr().out and clip_tensors(out).keys() == before.keys()
    manifest = json.loads((out / MANIFEST).read_text())
    (out / MANIFEST).write_text(json.dumps({**manifest, "generator": "smgdiff-synth 1"}))
    assert update_action(out, 6, 4, 2) == "remake"
    assert main(["data", "synth", "--out", str(out), *small, "--update"]) == 0
    assert "remaking it" in capsys.readouterr().out
    assert json.loads((out / MANIFEST).read_text())["generator"] == GENERATOR
    foreign = tmp_path / "soccerx"
    (foreign / "clip" / "Part1").mkdir(parents=True)
    (foreign / "clip" / "Part1" / "take.pt").write_bytes(b"not ours")
    assert main(["data", "synth", "--out", str(foreign), *small, "--update"]) == 0
    assert "left as it is" in capsys.readouterr().out
    assert (foreign / "clip" / "Part1" / "take.pt").read_bytes() == b"not ours"
    assert main(["data", "synth", "--out", str(out), "--update", "--force"]) == 2
    assert "pass one of them" in capsys.readouterr().err


def test_a_trick_is_dribbled_into(dataset):
    _, manifest, _, clips = dataset
    tricks = [entry for entry in manifest["clips"] if entry["kind"] == "trick"]
    assert tricks
    for entry in tricks:
        clip = clips[entry["name"]]
        (_, trick_frame), = entry["events"]
        approach = ball_control_weight(clip.ball_position, clip.root_translation)[:trick_frame - 30]
        speed = ball_speed(clip)[:trick_frame - 30]
        assert float(approach.min()) > 0.3 and float(speed.max()) > 1.0, entry["name"]


@pytest.mark.parametrize("failure", [RuntimeError("generator broke"), KeyboardInterrupt()], ids=["error", "ctrl_c"])
def test_a_failed_run_leaves_nothing(tmp_path, monkeypatch, failure):
    real_build, built = generate.build_clip, []

    def build_then_fail(*args):
        built.append(args[0])
        if len(built) == 3:
            raise failure
        return real_build(*args)

    monkeypatch.setattr(generate, "build_clip", build_then_fail)
    with pytest.raises(type(failure)):
        write_dataset(tmp_path / "set", clips=5, players=2, workers=1, progress=False)
    assert len(built) == 3 and list(tmp_path.iterdir()) == []


def test_refuses_a_non_empty_folder_unless_overwrite(tmp_path):
    out = tmp_path / "set"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    with pytest.raises(UserError, match="--force"):
        write_dataset(out, clips=1, players=2, progress=False)
    assert [p.name for p in out.iterdir()] == ["notes.txt"]
    write_dataset(out, clips=1, players=2, overwrite=True, progress=False)
    assert sorted(p.name for p in out.iterdir()) == ["clip", MANIFEST]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["set"]  # neither the old nor a partial folder left


def test_cli_writes_a_set_that_data_check_loads(tmp_path, capsys):
    out = str(tmp_path / "set")
    assert main(["data", "synth", "--out", out, "--clips", "2", "--players", "2", "--workers", "1"]) == 0
    written = capsys.readouterr().out
    assert "2 clips" in written and f"smgdiff data check {out}" in written
    assert main(["data", "check", out]) == 0
    assert "2 usable clips, 0 skipped, 0 broken" in capsys.readouterr().out


@pytest.mark.parametrize("options, message", [
    (["--clips", "0"], "--clips must be at least 1"),
    (["--skills", "dribble", "juggle"], "unknown skill 'juggle'; choose from dribble, trick, shoot"),
])
def test_cli_says_what_was_wrong(tmp_path, capsys, options, message):
    assert main(["data", "synth", "--out", str(tmp_path / "set"), *options]) == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
