"""Stick-figure pictures of motion: per track a side view and a top view that follow the pelvis.

Everything is drawn at SUPERSAMPLE times the output size and reduced at the end: anti-aliasing
that costs one resize per frame. Sizes below are output pixels; drawing code multiplies them.
"""
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import torch
from PIL import Image, ImageDraw, ImageFont

from ..motion.clip import BALL_RADIUS, FPS
from ..skeleton import FOOT_JOINTS, JOINT_INDEX, JOINT_NAMES, NUM_JOINTS, PARENTS

SUPERSAMPLE = 2
PANEL_WIDTH, PANEL_HEIGHT = 640, 360     # one track: side view left, top view right
HEADER_HEIGHT, LEGEND_HEIGHT, TITLE_HEIGHT = 24, 20, 24
VIEW_WIDTH, VIEW_HEIGHT = PANEL_WIDTH // 2, PANEL_HEIGHT - HEADER_HEIGHT - LEGEND_HEIGHT
SIDE_PIXELS_PER_METRE = 140              # a 1.8 m player is 250 px tall
TOP_PIXELS_PER_METRE = 90                # 3.5 m of ground around the pelvis
SIDE_VIEW_CENTRE_HEIGHT = 0.95           # metres; the ground line stays put while the player jumps
TRAIL_FRAMES = 30                        # 1 s of ball and pelvis path in the top view
HEAD_RADIUS = 0.10
FOOT_BALL_RING_RADIUS = 0.09

BACKGROUND = (248, 248, 245)
GRID = (218, 218, 212)
GROUND = (110, 110, 105)
TEXT = (30, 30, 30)
MUTED_TEXT = (120, 120, 115)
LEFT_SIDE = (35, 105, 220)
RIGHT_SIDE = (235, 110, 20)
CENTRE = (70, 70, 70)
HEAD_FILL = (225, 225, 220)
BALL_FILL = (250, 205, 40)
BALL_OUTLINE = (40, 40, 40)
BALL_TRAIL = (235, 200, 110)
PELVIS_TRAIL = (185, 185, 180)
FOOT_ON_GROUND = (20, 165, 60)
FOOT_ON_BALL = (210, 30, 160)

BONE_WIDTH = 4
CONTACT_DOT_RADIUS = 4.5


def _side_colour(joint: int) -> tuple[int, int, int]:
    name = JOINT_NAMES[joint]
    return LEFT_SIDE if name.startswith("l_") else RIGHT_SIDE if name.startswith("r_") else CENTRE


BONE_COLOURS = tuple(_side_colour(joint) for joint in range(NUM_JOINTS))
FOOT_MIDPOINTS = ((JOINT_INDEX["l_ankle"], JOINT_INDEX["l_foot"]), (JOINT_INDEX["r_ankle"], JOINT_INDEX["r_foot"]))


def _as_array(values) -> np.ndarray:
    return torch.as_tensor(values, dtype=torch.float32).detach().cpu().numpy()


@dataclass
class Track:
    """One motion to draw: global joint positions [T, 24, 3] and ball centre [T, 3], metres.

    The ball may be None or NaN on frames where it is unknown. Contact flags, where given,
    highlight the feet: foot_ground [T, 4] (l_ankle, r_ankle, l_foot, r_foot), foot_ball [T, 2]
    (left, right).
    """

    joints: np.ndarray
    ball: np.ndarray | None
    label: str
    skill: str | Sequence[str]              # one skill for the track, or one per frame
    foot_ground: np.ndarray | None = None
    foot_ball: np.ndarray | None = None

    def __post_init__(self):
        self.joints = _as_array(self.joints)
        frames = self.joints.shape[0]
        expected = {"joints": (frames, NUM_JOINTS, 3), "ball": (frames, 3),
                    "foot_ground": (frames, len(FOOT_JOINTS)), "foot_ball": (frames, 2)}
        self.ball = np.full((frames, 3), np.nan, np.float32) if self.ball is None else _as_array(self.ball)
        self.foot_ground = np.zeros(expected["foot_ground"], bool) if self.foot_ground is None \
            else _as_array(self.foot_ground) > 0.5
        self.foot_ball = np.zeros(expected["foot_ball"], bool) if self.foot_ball is None \
            else _as_array(self.foot_ball) > 0.5
        for key, shape in expected.items():
            if getattr(self, key).shape != shape:
                raise ValueError(f"track {self.label!r}: {key} has shape {getattr(self, key).shape}, "
                                 f"expected {shape}")
        if not isinstance(self.skill, str) and len(self.skill) != frames:
            raise ValueError(f"track {self.label!r}: {len(self.skill)} skills for {frames} frames")

    @property
    def frames(self) -> int:
        return self.joints.shape[0]

    def skill_at(self, frame: int) -> str:
        return self.skill if isinstance(self.skill, str) else self.skill[frame]


def _axis_name(direction: np.ndarray) -> str:
    axis = int(np.abs(direction).argmax())
    return ("+" if direction[axis] > 0 else "-") + "xyz"[axis]


@dataclass(frozen=True)
class View:
    """A camera that follows the pelvis: world metres to pixels of one view, drawn at SUPERSAMPLE."""

    right: np.ndarray                 # world direction drawn to the right
    up: np.ndarray                    # world direction drawn upwards
    pixels_per_metre: float
    fixed_up: float | None            # world coordinate along `up` at the view centre; None follows

    @property
    def from_above(self) -> bool:
        return self.up[1] == 0

    @property
    def toward_viewer(self) -> np.ndarray:
        return np.cross(self.right, self.up)

    @property
    def caption(self) -> str:
        name = "top view" if self.from_above else "side view"
        return f"{name}: {_axis_name(self.right)} right, {_axis_name(self.up)} up, grid 1 m"

    def centre(self, pelvis: np.ndarray) -> tuple[float, float]:
        """The (right, up) world coordinates the camera looks at."""
        up = float(pelvis @ self.up) if self.fixed_up is None else self.fixed_up
        return float(pelvis @ self.right), up

    def to_pixels(self, points: np.ndarray, centre: tuple[float, float]) -> np.ndarray:
        scale = self.pixels_per_metre * SUPERSAMPLE
        x = VIEW_WIDTH * SUPERSAMPLE / 2 + (points @ self.right - centre[0]) * scale
        y = VIEW_HEIGHT * SUPERSAMPLE / 2 - (points @ self.up - centre[1]) * scale
        return np.stack([x, y], axis=-1)


def make_views(tracks: Sequence[Track]) -> tuple[View, View]:
    """Side and top view, both with the ground axis the pelvis travels furthest along to the right
    (shared by all tracks, so they compare directly); the top view is seen from above."""
    pelvis = np.concatenate([track.joints[:, 0] for track in tracks])
    travel_axis = 0 if np.ptp(pelvis[:, 0]) > np.ptp(pelvis[:, 2]) else 2
    right = np.eye(3)[travel_axis]
    ground_up = np.eye(3)[2 - travel_axis]
    if np.cross(right, ground_up)[1] < 0:
        ground_up = -ground_up
    side = View(right, np.eye(3)[1], SIDE_PIXELS_PER_METRE, SIDE_VIEW_CENTRE_HEIGHT)
    top = View(right, ground_up, TOP_PIXELS_PER_METRE, None)
    return side, top


@lru_cache(maxsize=None)
def _font(size: int) -> ImageFont.FreeTypeFont:
    return ImageFont.load_default(size=size * SUPERSAMPLE)


def _point(draw: ImageDraw.ImageDraw, centre, radius: float, fill=None, outline=None, width: float = 0):
    x, y = centre
    draw.ellipse((x - radius, y - radius, x + radius, y + radius), fill=fill, outline=outline,
                 width=round(width))


def _metres_in_view(centre: float, half_span: float) -> range:
    return range(int(np.floor(centre - half_span)), int(np.ceil(centre + half_span)) + 1)


def _draw_grid(draw: ImageDraw.ImageDraw, view: View, centre: tuple[float, float]):
    """Lines every metre in world coordinates, so they scroll as the camera follows."""
    width, height = VIEW_WIDTH * SUPERSAMPLE, VIEW_HEIGHT * SUPERSAMPLE
    scale = view.pixels_per_metre * SUPERSAMPLE
    for metre in _metres_in_view(centre[0], width / 2 / scale):
        x = width / 2 + (metre - centre[0]) * scale
        draw.line([(x, 0), (x, height)], fill=GRID, width=SUPERSAMPLE)
    for metre in _metres_in_view(centre[1], height / 2 / scale):
        y = height / 2 - (metre - centre[1]) * scale
        ground = metre == 0 and not view.from_above
        draw.line([(0, y), (width, y)], fill=GROUND if ground else GRID, width=(2 if ground else 1) * SUPERSAMPLE)


def _draw_trail(draw: ImageDraw.ImageDraw, pixels: np.ndarray, colour):
    """A polyline that breaks where positions are unknown (NaN)."""
    for piece in np.split(pixels, np.flatnonzero(~np.isfinite(pixels).all(axis=-1))):
        piece = piece[np.isfinite(piece).all(axis=-1)]
        if len(piece) > 1:
            draw.line([tuple(point) for point in piece.tolist()], fill=colour, width=2 * SUPERSAMPLE, joint="curve")


def _draw_ball(draw: ImageDraw.ImageDraw, view: View, centre, ball: np.ndarray):
    radius = BALL_RADIUS * view.pixels_per_metre * SUPERSAMPLE
    _point(draw, view.to_pixels(ball, centre), radius, fill=BALL_FILL, outline=BALL_OUTLINE, width=SUPERSAMPLE)


def _draw_body(draw: ImageDraw.ImageDraw, view: View, centre, joints: np.ndarray):
    """Bones far to near, so the limb nearer the camera is drawn over the other."""
    pixels = view.to_pixels(joints, centre)
    depth = joints @ view.toward_viewer
    bone_width = BONE_WIDTH * SUPERSAMPLE
    for joint in sorted(range(1, NUM_JOINTS), key=lambda j: depth[j] + depth[PARENTS[j]]):
        colour = BONE_COLOURS[joint]
        start, end = tuple(pixels[PARENTS[joint]]), tuple(pixels[joint])
        draw.line([start, end], fill=colour, width=bone_width)
        for cap in (start, end):  # round ends, so bones meet without notches
            _point(draw, cap, bone_width / 2, fill=colour)
    head = JOINT_INDEX["head"]
    _point(draw, pixels[head], HEAD_RADIUS * view.pixels_per_metre * SUPERSAMPLE,
           fill=HEAD_FILL, outline=CENTRE, width=2 * SUPERSAMPLE)


def _draw_contacts(draw: ImageDraw.ImageDraw, view: View, centre, track: Track, frame: int):
    joints = track.joints[frame]
    for joint, on_ground in zip(FOOT_JOINTS, track.foot_ground[frame]):
        if on_ground:
            _point(draw, view.to_pixels(joints[joint], centre), CONTACT_DOT_RADIUS * SUPERSAMPLE,
                   fill=FOOT_ON_GROUND, outline=BACKGROUND, width=SUPERSAMPLE)
    for (ankle, foot), on_ball in zip(FOOT_MIDPOINTS, track.foot_ball[frame]):
        if on_ball:
            midpoint = view.to_pixels((joints[ankle] + joints[foot]) / 2, centre)
            _point(draw, midpoint, FOOT_BALL_RING_RADIUS * view.pixels_per_metre * SUPERSAMPLE,
                   outline=FOOT_ON_BALL, width=2 * SUPERSAMPLE)


def _draw_view(view: View, track: Track, frame: int) -> Image.Image:
    image = Image.new("RGB", (VIEW_WIDTH * SUPERSAMPLE, VIEW_HEIGHT * SUPERSAMPLE), BACKGROUND)
    draw = ImageDraw.Draw(image)
    joints, ball = track.joints[frame], track.ball[frame]
    centre = view.centre(joints[0])
    _draw_grid(draw, view, centre)
    if view.from_above:
        recent = slice(max(frame - TRAIL_FRAMES, 0), frame + 1)
        _draw_trail(draw, view.to_pixels(track.joints[recent, 0], centre), PELVIS_TRAIL)
        _draw_trail(draw, view.to_pixels(track.ball[recent], centre), BALL_TRAIL)
    ball_known = bool(np.isfinite(ball).all())
    ball_in_front = ball_known and ball @ view.toward_viewer > joints[0] @ view.toward_viewer
    if ball_known and not ball_in_front:
        _draw_ball(draw, view, centre, ball)
    _draw_body(draw, view, centre, joints)
    if ball_in_front:
        _draw_ball(draw, view, centre, ball)
    _draw_contacts(draw, view, centre, track, frame)
    draw.text((6 * SUPERSAMPLE, 4 * SUPERSAMPLE), view.caption, fill=MUTED_TEXT, font=_font(11))
    return image


@lru_cache(maxsize=1)
def _legend() -> Image.Image:
    """The key to colours and marks at the foot of every panel (drawn once, pasted each frame)."""
    s = SUPERSAMPLE
    image = Image.new("RGB", (PANEL_WIDTH * s, LEGEND_HEIGHT * s), BACKGROUND)
    draw = ImageDraw.Draw(image)
    x, y = 8 * s, LEGEND_HEIGHT * s / 2
    small = _font(11)

    def write(text: str):  # the text after the swatch just drawn at x, then on to the next entry
        nonlocal x
        draw.text((x + 22 * s, y), text, fill=MUTED_TEXT, font=small, anchor="lm")
        x += 22 * s + draw.textlength(text, font=small) + 18 * s

    for text, colour in (("left", LEFT_SIDE), ("right", RIGHT_SIDE)):
        draw.line([(x, y), (x + 16 * s, y)], fill=colour, width=BONE_WIDTH * s)
        write(text)
    _point(draw, (x + 8 * s, y), CONTACT_DOT_RADIUS * s, fill=FOOT_ON_GROUND)
    write("foot on ground")
    _point(draw, (x + 8 * s, y), 6 * s, outline=FOOT_ON_BALL, width=2 * s)
    write("foot on ball")
    _point(draw, (x + 8 * s, y), 6 * s, fill=BALL_FILL, outline=BALL_OUTLINE, width=s)
    write("ball")
    return image


class Scene:
    """What stays the same across frames: the tracks, the cameras, the title and the clock."""

    def __init__(self, tracks: Sequence[Track], title: str | None = None, fps: float = FPS, first_frame: int = 0):
        if not tracks:
            raise ValueError("nothing to render: no tracks")
        if len({track.frames for track in tracks}) != 1:
            raise ValueError(f"tracks differ in length: {[track.frames for track in tracks]} frames")
        self.tracks, self.title, self.fps, self.first_frame = list(tracks), title, fps, first_frame
        self.views = make_views(self.tracks)

    @property
    def frames(self) -> int:
        return self.tracks[0].frames

    def panel(self, track: Track, frame: int) -> Image.Image:
        """One track at one frame: header, side and top view, legend (at SUPERSAMPLE)."""
        s = SUPERSAMPLE
        image = Image.new("RGB", (PANEL_WIDTH * s, PANEL_HEIGHT * s), BACKGROUND)
        for column, view in enumerate(self.views):
            image.paste(_draw_view(view, track, frame), (column * VIEW_WIDTH * s, HEADER_HEIGHT * s))
        draw = ImageDraw.Draw(image)
        middle = HEADER_HEIGHT * s / 2
        clip_frame = self.first_frame + frame
        draw.text((8 * s, middle), track.label, fill=TEXT, font=_font(14), anchor="lm")
        draw.text((PANEL_WIDTH * s / 2, middle), f"skill: {track.skill_at(frame)}", fill=TEXT,
                  font=_font(14), anchor="mm")
        draw.text((PANEL_WIDTH * s - 8 * s, middle), f"frame {clip_frame}   {clip_frame / self.fps:6.2f} s",
                  fill=TEXT, font=_font(14), anchor="rm")
        draw.line([(VIEW_WIDTH * s, HEADER_HEIGHT * s), (VIEW_WIDTH * s, (PANEL_HEIGHT - LEGEND_HEIGHT) * s)],
                  fill=GROUND, width=s)
        image.paste(_legend(), (0, (PANEL_HEIGHT - LEGEND_HEIGHT) * s))
        return image

    def frame(self, frame: int) -> Image.Image:
        """Every track side by side at one frame, output size."""
        return self._grid([[self.panel(track, frame) for track in self.tracks]])

    def strip(self, frames: Iterable[int]) -> Image.Image:
        """Tracks as rows, the given frames as columns, so tracks compare frame by frame."""
        columns = [[self.panel(track, frame) for track in self.tracks] for frame in frames]
        return self._grid([list(row) for row in zip(*columns)])

    def _grid(self, rows: list[list[Image.Image]]) -> Image.Image:
        s = SUPERSAMPLE
        title_height = TITLE_HEIGHT * s if self.title else 0
        gap = 2 * s  # a dark seam between panels
        width = len(rows[0]) * (PANEL_WIDTH * s + gap) - gap
        height = title_height + len(rows) * (PANEL_HEIGHT * s + gap) - gap
        image = Image.new("RGB", (width, height), GROUND)
        if self.title:
            draw = ImageDraw.Draw(image)
            draw.rectangle((0, 0, width, title_height - 1), fill=TEXT)
            draw.text((8 * s, title_height / 2), self.title, fill=BACKGROUND, font=_font(14), anchor="lm")
        for row_index, row in enumerate(rows):
            for column_index, panel in enumerate(row):
                image.paste(panel, (column_index * (PANEL_WIDTH * s + gap),
                                    title_height + row_index * (PANEL_HEIGHT * s + gap)))
        return image.reduce(SUPERSAMPLE)
