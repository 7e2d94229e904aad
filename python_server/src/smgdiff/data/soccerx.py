"""Soccer-X clip files: read and validate them safely, write them, load a whole dataset tree.

A clip file is a `torch.save`d dict (see the anchors: human_poses [N, 72], human_trans [N, 3],
soccer_pos [N, 3], soccer_ori [N, 3], motion_label, frames). Files come from outside, so they
are loaded with torch's weights-only unpickler (smgdiff.safe_load): a file that holds anything
but tensors, numpy arrays and plain values is refused before any of its code can run.

Two ways a file can be unusable:
- broken (`BrokenClip`): it is not a readable clip at all: not a torch file, not a dict, a key
  missing, a wrong shape or dtype, NaN or Inf values;
- skipped (`SkippedClip`): a well-formed clip the authors drop too: 20 frames or fewer, a label
  outside the six skills, or parts that disagree in length. The `frames` field disagreeing with
  the arrays counts as a length mismatch: the arrays are readable, the file is just inconsistent,
  like a ball track shorter than the body.
"""
import json
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from ..atomic import atomic_torch_save
from ..errors import UserError
from ..motion.clip import Clip
from ..progress import Progress
from ..safe_load import UnreadableFile, load_torch_file
from ..skeleton import NUM_JOINTS, Skeleton
from ..skills import SKILL_TO_SOCCERX_LABEL, SOCCERX_LABEL_TO_SKILL

MIN_FRAMES = 20  # clips of this many frames or fewer are dropped, as the authors do
ARRAY_WIDTHS = {"human_poses": NUM_JOINTS * 3, "human_trans": 3, "soccer_pos": 3, "soccer_ori": 3}
MANIFEST = "manifest.json"


class UnusableClip(Exception):
    def __init__(self, path, reason: str):
        super().__init__(f"{path}: {reason}")
        self.path, self.reason = Path(path), reason


class BrokenClip(UnusableClip):
    """The file is not a readable Soccer-X clip."""


class SkippedClip(UnusableClip):
    """A readable clip that is left out of the dataset on purpose."""


def _numpy_globals() -> list:
    """What unpickling numpy arrays and scalars of plain dtypes needs: ndarray, dtype and the
    dtype classes (bool, integers, floats, str; not object), and the two rebuild functions under
    the module names numpy 1.x (numpy.core) and 2.x (numpy._core) write, so files from either load.
    Object arrays stay refused: their items are arbitrary pickled objects."""
    reconstruct = np.zeros(0).__reduce__()[0]
    scalar = np.float32(0).__reduce__()[0]
    dtype_classes = {type(np.dtype(code)) for code in "?bBhHiIlLqQefdgU"}
    rebuild = [(function, f"{module}.multiarray.{function.__name__}")
               for function in (reconstruct, scalar) for module in ("numpy.core", "numpy._core")]
    return [np.ndarray, np.dtype, *dtype_classes, *rebuild]


def _load(path: Path):
    try:
        return load_torch_file(path, allowed_globals=_numpy_globals())
    except UnreadableFile as unreadable:
        raise BrokenClip(path, unreadable.reason) from None


def _float_array(path: Path, record: dict, key: str) -> torch.Tensor:
    value = record[key]
    if isinstance(value, np.ndarray) and value.dtype.kind == "f":
        value = torch.from_numpy(value.astype(np.float32))  # also native byte order, for torch
    if not (isinstance(value, torch.Tensor) and value.is_floating_point()):
        kind = value.dtype if isinstance(value, (np.ndarray, torch.Tensor)) else type(value).__name__
        raise BrokenClip(path, f"wrong dtype: {key} is {kind}, expected a float array")
    width = ARRAY_WIDTHS[key]
    if value.dim() != 2 or value.shape[1] != width:
        raise BrokenClip(path, f"wrong shape: {key} is {tuple(value.shape)}, expected (N, {width})")
    finite = torch.isfinite(value).all(dim=1)
    if not finite.all():
        frame = int((~finite).nonzero()[0, 0])
        raise BrokenClip(path, f"non-finite value (NaN or Inf) in {key} at frame {frame}")
    return value.to(torch.float32)


def read_clip(path) -> Clip:
    """Read one clip file; raises BrokenClip or SkippedClip when it cannot be used."""
    path = Path(path)
    record = _load(path)
    if not isinstance(record, dict):
        raise BrokenClip(path, f"not a dict: the file holds a {type(record).__name__}")
    for key in (*ARRAY_WIDTHS, "motion_label", "frames"):
        if key not in record:
            raise BrokenClip(path, f"missing key '{key}'")
    arrays = {key: _float_array(path, record, key) for key in ARRAY_WIDTHS}
    label, frames = record["motion_label"], record["frames"]
    if not isinstance(label, str):
        raise BrokenClip(path, f"wrong dtype: motion_label is {type(label).__name__}, expected str")
    if isinstance(frames, bool) or not isinstance(frames, (int, np.integer)):
        raise BrokenClip(path, f"wrong dtype: frames is {type(frames).__name__}, expected int")

    if label not in SOCCERX_LABEL_TO_SKILL:
        raise SkippedClip(path, f"label '{label}' is not one of the six skills")
    lengths = {"frames": int(frames), **{key: len(array) for key, array in arrays.items()}}
    if len(set(lengths.values())) > 1:
        listed = ", ".join(f"{key} {length}" for key, length in lengths.items())
        raise SkippedClip(path, f"length mismatch: {listed}")
    if int(frames) <= MIN_FRAMES:
        raise SkippedClip(path, f"too short: {int(frames)} frames, need more than {MIN_FRAMES}")

    return Clip(name=path.stem, skill=SOCCERX_LABEL_TO_SKILL[label],
                root_translation=arrays["human_trans"],
                poses=arrays["human_poses"].reshape(-1, NUM_JOINTS, 3),
                ball_position=arrays["soccer_pos"], ball_orientation=arrays["soccer_ori"],
                source=str(path))


def _stored(tensor: torch.Tensor, width: int) -> torch.Tensor:
    # clone: a view would save the whole storage it points into
    return tensor.detach().reshape(-1, width).to(device="cpu", dtype=torch.float32).clone()


def write_clip(path, clip: Clip):
    """Write `clip` as a Soccer-X file, atomically: a reader never sees half a file."""
    record = {
        "human_poses": _stored(clip.poses, NUM_JOINTS * 3),
        "human_trans": _stored(clip.root_translation, 3),
        "soccer_pos": _stored(clip.ball_position, 3),
        "soccer_ori": _stored(clip.ball_orientation, 3),
        "motion_label": SKILL_TO_SOCCERX_LABEL[clip.skill],
        "frames": clip.frames,
    }
    # A hidden name in the same folder: the rename is atomic there, and read_tree ignores it.
    atomic_torch_save(record, path)


@dataclass
class LoadReport:
    clips: list[Clip] = field(default_factory=list)
    skipped: list[tuple[Path, str]] = field(default_factory=list)
    broken: list[tuple[Path, str]] = field(default_factory=list)

    def unusable_lines(self, root, limit: int | None = None) -> list[str]:
        """The skipped and the broken files, each group under its title with every file's path
        (relative to `root`) and reason; at most `limit` files a group, then how many more."""
        lines = []
        for title, files in (("skipped", self.skipped), ("broken", self.broken)):
            if not files:
                continue
            lines.append(f"{title} ({len(files)}):")
            shown = files if limit is None else files[:limit]
            lines += [f"  {path.relative_to(root)}: {reason}" for path, reason in shown]
            if len(shown) < len(files):
                lines.append(f"  ... and {len(files) - len(shown)} more (`smgdiff data check {root}` lists them all)")
        return lines

    def print_left_out(self, root, use: str, limit: int = 20) -> None:
        """On stderr: which files `use` (training, say) goes without, at most `limit` of each kind."""
        if self.skipped or self.broken:
            print(f"{root}: {len(self.skipped)} skipped and {len(self.broken)} broken files are left out of {use}:",
                  file=sys.stderr)
            for line in self.unusable_lines(root, limit):
                print(line, file=sys.stderr)


def _part_folders(root: Path) -> list[Path]:
    """clip/Part1 ... clip/PartK in numeric order (Part2 before Part10)."""
    clip_folder = root / "clip"
    if not clip_folder.is_dir():
        return []
    parts = [p for p in clip_folder.iterdir() if p.is_dir() and re.fullmatch(r"Part\d+", p.name)]
    return sorted(parts, key=lambda p: int(p.name[4:]))


def _read_manifest(root: Path) -> dict[str, tuple[str, float]]:
    """Relative clip path -> (player, bone scale), from the optional manifest.json."""
    path = root / MANIFEST
    if not path.exists():
        return {}
    try:
        manifest = json.loads(path.read_text())
        players = manifest["players"]
        return {entry["file"]: (entry["player"], float(players[entry["player"]]["bone_scale"]))
                for entry in manifest["clips"]}
    except (ValueError, KeyError, TypeError) as error:
        raise UserError(f"{path} is malformed ({type(error).__name__}: {error}); fix it, or delete "
                        "it to load every clip with the default skeleton") from None


def _attach_player(clip: Clip, relative: str, players: dict):
    if relative in players:
        clip.player, bone_scale = players[relative]
        clip.skeleton = Skeleton.default().scaled(bone_scale)


def read_clip_in_tree(path) -> Clip:
    """Read one clip file and, when it sits in a tree (<root>/clip/PartK/<file>) whose root has a
    manifest, give it its player and body size, as `read_tree` does."""
    path = Path(path)
    clip = read_clip(path)
    resolved = path.resolve()
    if len(resolved.parents) >= 3 and resolved.parents[1].name == "clip":
        root = resolved.parents[2]
        _attach_player(clip, resolved.relative_to(root).as_posix(), _read_manifest(root))
    return clip


def read_tree(root, progress: bool = True) -> LoadReport:
    """Read every clip under <root>/clip/Part*/; unusable files are listed, never fatal."""
    root = Path(root)
    if not root.is_dir():
        raise UserError(f"{root} is not a folder; pass a Soccer-X folder (holding clip/Part1, "
                        "clip/Part2, ...) or make one with `smgdiff data synth --out DIR`")
    parts = _part_folders(root)
    if not parts:
        raise UserError(f"{root} has no clip/Part* folders; a Soccer-X folder holds its clips as "
                        f"{root}/clip/Part1/<file>, {root}/clip/Part2/<file>, ...")
    players = _read_manifest(root)
    files = [f for part in parts for f in sorted(part.iterdir())
             if f.is_file() and not f.name.startswith(".")]
    report = LoadReport()
    bar = Progress(len(files), "reading clips") if progress else None
    for path in files:
        try:
            clip = read_clip(path)
        except SkippedClip as skip:
            report.skipped.append((path, skip.reason))
        except BrokenClip as broken:
            report.broken.append((path, broken.reason))
        else:
            _attach_player(clip, path.relative_to(root).as_posix(), players)
            report.clips.append(clip)
        if bar:
            bar.update(note=path.name)
    if bar:
        bar.close()
    return report


def write_tree(root, clips: list[Clip], clips_per_part: int = 100) -> list[Path]:
    """Write clips as <root>/clip/Part<k>/<name>.pt, `clips_per_part` to a Part folder.
    Returns the written paths, in order (for a manifest)."""
    names = [clip.name for clip in clips]
    if len(set(names)) != len(names):
        raise ValueError("clip names must be unique: each becomes a file name")
    paths = []
    for index, clip in enumerate(clips):
        path = Path(root) / "clip" / f"Part{index // clips_per_part + 1}" / f"{clip.name}.pt"
        write_clip(path, clip)
        paths.append(path)
    return paths
