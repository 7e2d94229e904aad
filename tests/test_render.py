import math

import numpy as np
import pytest
import torch
from PIL import Image

from smgdiff.cli import main
from smgdiff.data.soccerx import write_clip
from smgdiff.motion.clip import Clip
from smgdiff.render import Scene, Track, render_frames
from smgdiff.render.figure import (BALL_FILL, LEFT_SIDE, LEGEND_HEIGHT, PANEL_HEIGHT, PANEL_WIDTH, RIGHT_SIDE,
                                   TITLE_HEIGHT)
from smgdiff.skeleton import JOINT_INDEX

SEAM = 2  # pixels between panels


def walking_clip(frames: int = 30, speed: float = 1.5) -> Clip:
    """Root moving +Z at `speed` m/s, hips and knees swinging, the ball rolling ahead."""
    time = torch.arange(frames) / 30.0
    phase = 2 * math.pi * 0.9 * time
    poses = torch.zeros(frames, 24, 3)
    poses[:, JOINT_INDEX["l_hip"], 0] = -0.45 * torch.sin(phase)
    poses[:, JOINT_INDEX["r_hip"], 0] = 0.45 * torch.sin(phase)
    poses[:, JOINT_INDEX["l_knee"], 0] = 0.7 * torch.relu(torch.sin(phase + 1.2))
    poses[:, JOINT_INDEX["r_knee"], 0] = 0.7 * torch.relu(-torch.sin(phase + 1.2))
    poses[:, JOINT_INDEX["l_shoulder"], 2] = -1.25
    poses[:, JOINT_INDEX["r_shoulder"], 2] = 1.25
    root = torch.stack([torch.zeros(frames), torch.full((frames,), 0.93), speed * time], dim=-1)
    ball = torch.stack([torch.full((frames,), 0.12), torch.full((frames,), 0.11), speed * time + 0.5], dim=-1)
    return Clip("walk", "dribble", root, poses, ball, torch.zeros(frames, 3))


def walking_track(frames: int = 30, label: str = "ground truth") -> Track:
    clip = walking_clip(frames)
    return Track(clip.joint_positions(), clip.ball_position, label, clip.skill)


def colour_pixels(image: Image.Image, colour) -> int:
    pixels = np.asarray(image.convert("RGB")).astype(int)
    return int((np.abs(pixels - np.array(colour)).sum(-1) < 30).sum())


def test_gif_animates_every_stride_frame_in_real_time(tmp_path):
    out = render_frames(walking_track(30), tmp_path / "walk.gif", stride=2)
    with Image.open(out) as gif:
        assert gif.format == "GIF" and gif.size == (PANEL_WIDTH, PANEL_HEIGHT)
        assert gif.n_frames == 15 and gif.info["loop"] == 0
        durations, frames = [], []
        for index in range(gif.n_frames):
            gif.seek(index)
            durations.append(gif.info["duration"])
            frames.append(np.asarray(gif.convert("RGB")))
    assert sum(durations) == pytest.approx(1000, abs=10)  # 30 frames at 30 fps
    assert not np.array_equal(frames[0], frames[7])
    assert sorted(path.name for path in tmp_path.iterdir()) == ["walk.gif"]  # no partial file left


def test_png_strip_shows_evenly_spaced_frames(tmp_path):
    out = render_frames(walking_track(30), tmp_path / "walk.png", strip=4, title="a walk")
    with Image.open(out) as strip:
        assert strip.format == "PNG"
        assert strip.size == (4 * PANEL_WIDTH + 3 * SEAM, TITLE_HEIGHT + PANEL_HEIGHT)


def test_tracks_render_side_by_side_in_the_gif_and_as_rows_in_the_strip(tmp_path):
    tracks = [walking_track(12, "ground truth"), walking_track(12, "generated")]
    with Image.open(render_frames(tracks, tmp_path / "two.gif")) as gif:
        assert gif.size == (2 * PANEL_WIDTH + SEAM, PANEL_HEIGHT)
    with Image.open(render_frames(tracks, tmp_path / "two.png", strip=3)) as strip:
        assert strip.size == (3 * PANEL_WIDTH + 2 * SEAM, 2 * PANEL_HEIGHT + SEAM)


def test_legs_are_coloured_by_side_and_an_unknown_ball_is_not_drawn():
    track = walking_track(10)
    track.ball[5:] = np.nan
    scene = Scene([track])
    known, unknown = scene.frame(0), scene.frame(7)
    assert colour_pixels(known, LEFT_SIDE) > 100 and colour_pixels(known, RIGHT_SIDE) > 100
    legend = unknown.crop((0, PANEL_HEIGHT - LEGEND_HEIGHT, PANEL_WIDTH, PANEL_HEIGHT))
    assert colour_pixels(unknown, BALL_FILL) == colour_pixels(legend, BALL_FILL)
    assert colour_pixels(known, BALL_FILL) > colour_pixels(unknown, BALL_FILL) + 500


def test_contacts_are_marked():
    track = walking_track(4)
    plain = np.asarray(Scene([track]).frame(2))
    marked_track = walking_track(4)
    marked_track.foot_ground[2] = True
    marked_track.foot_ball[2] = True
    assert not np.array_equal(plain, np.asarray(Scene([marked_track]).frame(2)))


def test_track_checks_shapes():
    with pytest.raises(ValueError, match="ball"):
        Track(np.zeros((5, 24, 3)), np.zeros((4, 3)), "bad", "move")
    with pytest.raises(ValueError, match="skills"):
        Track(np.zeros((5, 24, 3)), None, "bad", ["move"] * 4)


def test_cli_renders_a_clip_file(tmp_path):
    clip_path = tmp_path / "walk.pt"
    write_clip(clip_path, walking_clip(40))
    out = tmp_path / "out" / "walk.png"
    assert main(["render", "clip", str(clip_path), "--out", str(out), "--start", "10", "--strip", "2"]) == 0
    with Image.open(out) as strip:
        assert strip.size == (2 * PANEL_WIDTH + SEAM, TITLE_HEIGHT + PANEL_HEIGHT)


@pytest.mark.parametrize("make_args, message", [
    (lambda tmp: [str(tmp / "missing.pt"), "--out", str(tmp / "a.gif")], "no such file"),
    (lambda tmp: [str(tmp / "not_a_clip.pt"), "--out", str(tmp / "a.gif")], "cannot render"),
    (lambda tmp: [str(tmp / "not_a_clip.pt"), "--out", str(tmp / "a.jpg")], ".gif"),
    (lambda tmp: [str(tmp / "not_a_clip.pt"), "--out", str(tmp / "a.png"), "--stride", "2"], "--strip"),
])
def test_cli_explains_user_mistakes(tmp_path, capsys, make_args, message):
    (tmp_path / "not_a_clip.pt").write_text("hello")
    assert main(["render", "clip", *make_args(tmp_path)]) == 2
    error = capsys.readouterr().err
    assert error.startswith("smgdiff: error:") and message in error and "Traceback" not in error
