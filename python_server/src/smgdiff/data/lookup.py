"""Finding a clip in a Soccer-X folder: by name, or the first test player's clip of a skill.

The manifest of the built-in set names each clip's skill and player and the test players, so a
command can offer clips the model has not seen (`smgdiff sample --skill shoot`).
"""
import json
from glob import escape
from pathlib import Path

from ..errors import UserError
from ..motion.clip import Clip
from .soccerx import MANIFEST, read_clip_in_tree

LISTED_CLIPS = 8     # clip names an error message offers


def manifest_clips(data: Path) -> tuple[list[dict], set[str]] | None:
    """(the clip entries, the test players) of a dataset's manifest; None without one."""
    manifest = data / MANIFEST
    if not manifest.is_file():
        return None
    content = json.loads(manifest.read_text())
    return content.get("clips", []), set(content.get("split", {}).get("test", []))


def available_clips(data: Path) -> list[str]:
    """Clip names in a Soccer-X folder: those of the test players its manifest names, else all."""
    listed = manifest_clips(data)
    if listed:
        entries, test_players = listed
        names = [entry.get("name") for entry in entries if entry.get("player") in test_players]
        if names:
            return names
    return sorted(path.stem for path in data.glob("clip/Part*/*.pt"))


def clip_of_skill(data: Path, skill: str) -> str:
    """The first test-player clip of `skill` that the dataset's manifest lists (any player's when
    no test player has one)."""
    manifest = data / MANIFEST
    listed = manifest_clips(data)
    if listed is None:
        raise UserError(f"--skill needs {manifest} (it names the test players and each clip's skill); "
                        f"pass --clip NAME instead")
    entries, test_players = listed
    for players in (test_players, None):
        for entry in entries:
            if entry.get("skill") == skill and (players is None or entry.get("player") in players):
                return entry["name"]
    raise UserError(f"{manifest} lists no {skill} clip; pass --clip NAME instead")


def find_clip(data: Path, name: str) -> Clip:
    """The clip `name` of the Soccer-X folder `data` (UnusableClip when its file cannot be used)."""
    files = sorted(data.glob(f"clip/Part*/{escape(name)}.pt"))
    if not files:
        names = available_clips(data)
        if not names:
            raise UserError(f"{data} holds no clips under clip/Part*/; make a dataset with `smgdiff data synth`")
        shown = ", ".join(names[:LISTED_CLIPS]) + (", ..." if len(names) > LISTED_CLIPS else "")
        raise UserError(f"no clip {name!r} in {data}; test-player clips there include: {shown}")
    return read_clip_in_tree(files[0])
