"""Rendered motion to files: an animated .gif, or a .png strip of evenly spaced frames."""
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image

from ..atomic import atomic_path
from ..errors import UserError
from ..motion.clip import FPS
from ..progress import Progress
from .figure import Scene, Track

OUTPUT_SUFFIXES = (".gif", ".png")
DEFAULT_STRIP_FRAMES = 6
PALETTE_SAMPLES = 4    # frames the shared GIF palette is built from


def render_frames(tracks: Track | Sequence[Track], out_path, fps: float = FPS, title: str | None = None,
                  stride: int = 1, strip: int = DEFAULT_STRIP_FRAMES, first_frame: int = 0,
                  progress: bool = False) -> Path:
    """Draw tracks side by side into `out_path`: .gif animates every `stride`-th frame in real
    time, .png is a strip of `strip` evenly spaced frames (tracks as rows). `first_frame` is the
    number shown for frame 0 (where the tracks start in their clip). Returns the path written."""
    out_path = Path(out_path)
    if out_path.suffix.lower() not in OUTPUT_SUFFIXES:
        raise UserError(f"{out_path}: can only write {' or '.join(OUTPUT_SUFFIXES)}; change the output name")
    if stride < 1 or strip < 1:
        raise UserError(f"stride and strip must be at least 1 (got stride {stride}, strip {strip})")
    scene = Scene([tracks] if isinstance(tracks, Track) else tracks, title, fps, first_frame)
    if out_path.suffix.lower() == ".gif":
        frames = range(0, scene.frames, stride)
        palette = _shared_palette([scene.frame(frames[i]) for i in _evenly_spaced(len(frames), PALETTE_SAMPLES)])
        images = [scene.frame(frame).quantize(palette=palette, dither=Image.Dither.NONE)
                  for frame in _with_progress(frames, progress, out_path)]
        durations = _gif_durations(len(images), 1000 * stride / fps)
        _save_atomically(out_path, lambda path: images[0].save(
            path, format="GIF", save_all=True, append_images=images[1:], duration=durations, loop=0, optimize=True))
    else:
        frames = _evenly_spaced(scene.frames, strip)
        image = scene.strip(_with_progress(frames, progress, out_path))
        _save_atomically(out_path, lambda path: image.save(path, format="PNG", optimize=True))
    return out_path


def _with_progress(frames: Sequence[int], progress: bool, out_path: Path):
    if not progress:
        yield from frames
        return
    with Progress(len(frames), f"render {out_path.name}") as bar:
        for frame in frames:
            yield frame
            bar.update()


def _evenly_spaced(length: int, count: int) -> list[int]:
    """`count` indices spread over range(length), first and last included."""
    return np.linspace(0, length - 1, min(count, length)).round().astype(int).tolist()


def _gif_durations(count: int, frame_ms: float) -> list[int]:
    """GIF stores centiseconds: round the running time, not each frame, so motion keeps its real
    speed (33.3 ms frames become 30, 40, 30, ...)."""
    ends = np.round(np.arange(1, count + 1) * frame_ms / 10) * 10
    return np.diff(ends, prepend=0).astype(int).tolist()


def _shared_palette(samples: list[Image.Image]) -> Image.Image:
    """One palette for every GIF frame, from a few spread-out frames: no colour flicker from
    frame to frame, and no per-frame colour tables in the file."""
    montage = Image.new("RGB", (samples[0].width, samples[0].height * len(samples)))
    for row, sample in enumerate(samples):
        montage.paste(sample, (0, row * sample.height))
    # 255 colours leave one index free, which Pillow's optimizer makes transparent to mark the
    # pixels unchanged since the last frame (files about 15% smaller).
    return montage.quantize(colors=255)


def _save_atomically(out_path: Path, save):
    """Write next to the target and rename, so a reader never sees half a file."""
    with atomic_path(out_path) as partial:
        save(partial)