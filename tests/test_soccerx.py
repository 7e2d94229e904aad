"""Soccer-X files: round trip, validation reasons, tree loading, safety and `smgdiff data check`."""
import json
import math

import numpy as np
import pytest
import torch

from smgdiff.cli import main
from smgdiff.data.check import sanity_figures
from smgdiff.data.soccerx import BrokenClip, SkippedClip, read_clip, read_tree, write_clip, write_tree
from smgdiff.errors import UserError
from smgdiff.motion.clip import BALL_RADIUS, FPS, Clip
from smgdiff.skeleton import Skeleton


def walking_clip(name: str, skill: str = "dribble", frames: int = 40, seed: int = 0) -> Clip:
    """A player walking along +Z at 1.2 m/s with small random joint rotations, the ball rolling
    half a metre ahead."""
    generator = torch.Generator().manual_seed(seed)
    time = torch.arange(frames, dtype=torch.float32) / FPS
    root = torch.stack([0.03 * torch.sin(2 * math.pi * time), 0.93 + 0.02 * torch.cos(4 * math.pi * time),
                        1.2 * time], dim=-1)
    ball = torch.stack([root[:, 0], torch.full_like(time, BALL_RADIUS), root[:, 2] + 0.5], dim=-1)
    rolling = torch.stack([1.2 * time / BALL_RADIUS, torch.zeros_like(time), torch.zeros_like(time)], dim=-1)
    poses = 0.1 * torch.randn(frames, 24, 3, generator=generator)
    return Clip(name, skill, root, poses, ball, rolling)


def edited_clip_file(path, edit=None, frames: int = 40):
    """Write a good clip file, then change its stored dict in place with `edit` and save that."""
    write_clip(path, walking_clip(path.stem, frames=frames))
    record = torch.load(path, weights_only=True)
    if edit:
        edit(record)
    torch.save(record, path)


class RunsCode:
    """Unpickling this would run code that leaves a marker file."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return exec, (f"open({self.marker!r}, 'w').close()",)


def test_round_trip_keeps_values_and_maps_trick_to_beat(tmp_path):
    clip = walking_clip("a", skill="trick")
    path = tmp_path / "a.pt"
    write_clip(path, clip)
    assert [p.name for p in tmp_path.iterdir()] == ["a.pt"]  # no temporary file left behind
    stored = torch.load(path, weights_only=True)
    assert stored["motion_label"] == "beat" and stored["frames"] == 40
    assert stored["human_poses"].shape == (40, 72) and stored["human_poses"].dtype == torch.float32
    loaded = read_clip(path)
    assert (loaded.name, loaded.skill, loaded.source) == ("a", "trick", str(path))
    for key in ("root_translation", "poses", "ball_position", "ball_orientation"):
        assert torch.equal(getattr(loaded, key), getattr(clip, key))


def test_numpy_arrays_and_scalars_are_accepted(tmp_path):
    path = tmp_path / "np.pt"
    arrays = ("human_poses", "human_trans", "soccer_pos", "soccer_ori")
    edited_clip_file(path, lambda record: record.update(
        {key: record[key].numpy().astype(np.float64) for key in arrays},
        motion_label=np.str_("shoot"), frames=np.int64(40)))
    clip = read_clip(path)
    assert clip.skill == "shoot" and clip.poses.dtype == torch.float32 and clip.frames == 40


def _nan_in_ball(record):
    record["soccer_pos"][7, 1] = float("nan")


def _garbage(path):
    path.write_bytes(b"not a torch file at all")


def _edited(change, frames: int = 40):
    """A maker of a clip file whose stored dict `change` alters in place."""
    return lambda path: edited_clip_file(path, change, frames)


UNUSABLE = {
    # file name: (maker, "broken" or "skipped", words the reason holds)
    "short.pt": (_edited(None, frames=12), "skipped", "too short: 12 frames, need more than 20"),
    "mismatch.pt": (_edited(lambda r: r.update(soccer_pos=r["soccer_pos"][:30])), "skipped",
                    "length mismatch: frames 40, human_poses 40, human_trans 40, soccer_pos 30"),
    "frames_field.pt": (_edited(lambda r: r.update(frames=41)), "skipped", "length mismatch: frames 41"),
    "fancy.pt": (_edited(lambda r: r.update(motion_label="fancy")), "skipped",
                 "label 'fancy' is not one of the six skills"),
    "missing.pt": (_edited(lambda r: r.pop("soccer_ori")), "broken", "missing key 'soccer_ori'"),
    "shape.pt": (_edited(lambda r: r.update(human_poses=r["human_poses"][:, :69])), "broken",
                 "wrong shape: human_poses is (40, 69), expected (N, 72)"),
    "dtype.pt": (_edited(lambda r: r.update(human_trans=r["human_trans"].long())), "broken",
                 "wrong dtype: human_trans is torch.int64, expected a float array"),
    "numpy_dtype.pt": (_edited(lambda r: r.update(soccer_ori=np.zeros((40, 3), np.int32))), "broken",
                       "wrong dtype: soccer_ori is int32"),
    "label_dtype.pt": (_edited(lambda r: r.update(motion_label=3)), "broken",
                       "wrong dtype: motion_label is int, expected str"),
    "nan.pt": (_edited(_nan_in_ball), "broken", "non-finite value (NaN or Inf) in soccer_pos at frame 7"),
    "list.pt": (lambda path: torch.save([1, 2], path), "broken", "not a dict: the file holds a list"),
    "garbage.pt": (_garbage, "broken", "not a torch file"),
}


def test_read_tree_loads_good_clips_and_gives_each_bad_file_its_reason(tmp_path):
    write_tree(tmp_path, [walking_clip("good_a", seed=1), walking_clip("good_b", "celebrate", seed=2)])
    for name, (make, _, _) in UNUSABLE.items():
        make(tmp_path / "clip" / "Part2" / name)
    report = read_tree(tmp_path, progress=False)
    assert [clip.name for clip in report.clips] == ["good_a", "good_b"]
    assert report.clips[0].skeleton.offsets.equal(Skeleton.default().offsets)
    reasons = {path.name: reason for path, reason in report.broken + report.skipped}
    expected_broken = {name for name, (_, kind, _) in UNUSABLE.items() if kind == "broken"}
    assert {path.name for path, _ in report.broken} == expected_broken
    for name, (_, _, words) in UNUSABLE.items():
        assert words in reasons[name], (name, reasons[name])


def test_read_clip_raises_the_specific_exception(tmp_path):
    edited_clip_file(tmp_path / "short.pt", frames=12)
    with pytest.raises(SkippedClip):
        read_clip(tmp_path / "short.pt")
    _garbage(tmp_path / "garbage.pt")
    with pytest.raises(BrokenClip):
        read_clip(tmp_path / "garbage.pt")


def test_part_folders_are_read_in_numeric_order(tmp_path):
    for part, name in ((10, "c"), (2, "b"), (1, "z")):
        write_clip(tmp_path / "clip" / f"Part{part}" / f"{name}.pt", walking_clip(name))
    (tmp_path / "clip" / "Extras").mkdir()
    write_clip(tmp_path / "clip" / "Extras" / "ignored.pt", walking_clip("ignored"))
    assert [clip.name for clip in read_tree(tmp_path, progress=False).clips] == ["z", "b", "c"]


@pytest.mark.parametrize("wrap", [lambda obj: obj, lambda obj: np.array([obj], dtype=object)],
                         ids=["object", "inside-numpy-object-array"])
def test_pickled_code_is_refused_and_never_run(tmp_path, wrap):
    marker = tmp_path / "ran"
    path = tmp_path / "clip" / "Part1" / "evil.pt"
    edited_clip_file(path, lambda record: record.update(human_poses=wrap(RunsCode(marker))))
    report = read_tree(tmp_path, progress=False)
    assert not marker.exists()
    [(broken_path, reason)] = report.broken
    assert broken_path == path and reason.startswith("refused: the file holds code")


def test_manifest_attaches_player_and_scales_skeleton(tmp_path):
    [path] = write_tree(tmp_path, [walking_clip("a")])
    manifest = {"clips": [{"file": path.relative_to(tmp_path).as_posix(), "player": "p07"}],
                "players": {"p07": {"bone_scale": 1.1}}}
    (tmp_path / "manifest.json").write_text(json.dumps(manifest))
    [clip] = read_tree(tmp_path, progress=False).clips
    assert clip.player == "p07"
    assert torch.allclose(clip.skeleton.offsets, Skeleton.default().offsets * 1.1)


def test_missing_folder_is_a_user_error(tmp_path):
    with pytest.raises(UserError, match="is not a folder"):
        read_tree(tmp_path / "nowhere")
    with pytest.raises(UserError, match="no clip/Part"):
        read_tree(tmp_path)


def test_figures_measure_foot_slide_in_cm_per_frame():
    """Rest pose with the feet just above the ground, gliding 0.5 cm a frame: always in contact
    (the step is under the 1 cm/frame still threshold) and sliding 0.5 cm/frame."""
    frames = 30
    glide = torch.stack([0.005 * torch.arange(frames), torch.full((frames,), 0.96), torch.zeros(frames)], -1)
    ball = glide + torch.tensor([0.0, BALL_RADIUS - 0.96, 0.4])
    clip = Clip("glide", "stand", glide, torch.zeros(frames, 24, 3), ball, torch.zeros(frames, 3))
    figures = sanity_figures([clip])
    assert figures["foot_ground_contact_rate"] == 1.0 and figures["ball_controlled_rate"] == 1.0
    assert figures["foot_slide_cm_per_frame"] == pytest.approx(0.5, abs=1e-4)
    assert figures["ball_speed_m_per_s"]["max"] == pytest.approx(0.15, abs=1e-4)


def test_data_check_prints_counts_reasons_and_figures(tmp_path, capsys):
    write_tree(tmp_path, [walking_clip("good_a", seed=1), walking_clip("good_b", "trick", seed=2)])
    for name in ("short.pt", "missing.pt"):
        UNUSABLE[name][0](tmp_path / "clip" / "Part1" / name)
    out_json = tmp_path / "report" / "figures.json"
    assert main(["data", "check", str(tmp_path), "--json", str(out_json)]) == 0
    printed = capsys.readouterr().out
    assert "2 usable clips, 1 skipped, 1 broken" in printed
    assert "clip/Part1/short.pt: too short: 12 frames" in printed
    assert "clip/Part1/missing.pt: missing key 'soccer_ori'" in printed
    assert "foot slide during ground contact" in printed
    figures = json.loads(out_json.read_text())
    assert figures["skills"]["trick"] == {"clips": 1, "frames": 40}
    assert figures["figures"]["ball_lowest_height_m"] == pytest.approx(BALL_RADIUS)


def test_data_check_fails_when_nothing_is_usable(tmp_path, capsys):
    (tmp_path / "clip" / "Part1").mkdir(parents=True)
    _garbage(tmp_path / "clip" / "Part1" / "x.pt")
    assert main(["data", "check", str(tmp_path)]) == 1
    assert "no usable clip" in capsys.readouterr().err


def test_data_check_on_a_missing_folder_says_what_to_do(tmp_path, capsys):
    assert main(["data", "check", str(tmp_path / "nowhere")]) == 2
    assert "smgdiff data synth" in capsys.readouterr().err


def test_read_clip_in_tree_takes_player_and_body_size_from_the_manifest(tmp_path):
    from smgdiff.data.soccerx import read_clip_in_tree
    clip = walking_clip("scaled")
    path = tmp_path / "clip" / "Part1" / "scaled.pt"
    write_clip(path, clip)
    (tmp_path / "manifest.json").write_text(json.dumps({
        "players": {"p07": {"bone_scale": 1.08}},
        "clips": [{"file": "clip/Part1/scaled.pt", "player": "p07"}]}))
    loaded = read_clip_in_tree(path)
    assert loaded.player == "p07"
    assert torch.allclose(loaded.skeleton.offsets, Skeleton.default().offsets * 1.08)
    assert read_clip(path).player is None
