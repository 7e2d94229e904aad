"""Three disjoint groups of clips: train (fitting), validation (every tuning choice), test
(reported once).

A player's clips all go to one group, so no validation or test window shows a body or style seen
in training. Which rule made the groups travels with them (`Split.rule`), so a report can say it:

- "manifest": the dataset's manifest.json names each group's players (the built-in set does);
- "performer": the clips name their performer but no groups are given: a seeded draw of whole
  performers, a `fraction` of them (at least one) to validation and as many to test;
- "clip name": no performers (raw Soccer-X): each clip goes to a group by a stable hash of its
  name, so a clip's windows never straddle two groups and adding clips never moves another.
"""
import hashlib
import json
import random
import sys
from dataclasses import dataclass
from pathlib import Path

from ..errors import UserError
from ..motion.clip import Clip
from .soccerx import MANIFEST
from .synth.dataset import stale_note

GROUPS = ("train", "validation", "test")
# The share of performers (or clips) in each of validation and test when the data names no groups.
HELD_OUT_FRACTION = 1 / 6


@dataclass
class Split:
    train: list[Clip]
    validation: list[Clip]
    test: list[Clip]
    rule: str                 # "manifest", "performer" or "clip name" (the module docstring)

    def group(self, name: str) -> list[Clip]:
        if name not in GROUPS:
            raise UserError(f"unknown split {name!r}; choose from {', '.join(GROUPS)}")
        return getattr(self, name)

    def players(self, name: str) -> list[str]:
        return sorted({clip.player for clip in self.group(name) if clip.player is not None})

    def describe(self) -> dict:
        """What a report records: the rule, and per group its clip count and players."""
        return {"rule": self.rule, **{name: {"clips": len(self.group(name)), "players": self.players(name)}
                                      for name in GROUPS}}


def _name_fraction(name: str, seed: int) -> float:
    """A stable pseudo-random number in [0, 1) for a clip name (Python's hash() is salted)."""
    digest = hashlib.blake2b(f"{seed}:{name}".encode(), digest_size=8).digest()
    return int.from_bytes(digest, "big") / 2**64


def draw_groups(players: list[str], fraction: float = HELD_OUT_FRACTION, seed: int = 0) -> dict[str, list[str]]:
    """{group: players}: a seeded draw of `fraction` of the players (at least one each when there
    are three or more) to validation and as many to test, the rest to train."""
    players = sorted(players)
    held = min((len(players) - 1) // 2, max(1, round(fraction * len(players)))) if len(players) >= 3 else 0
    drawn = random.Random(seed).sample(players, 2 * held)
    return {"train": [p for p in players if p not in drawn], "validation": sorted(drawn[:held]),
            "test": sorted(drawn[held:])}


def split_clips(clips: list[Clip], groups: dict[str, list[str]] | None = None,
                fraction: float = HELD_OUT_FRACTION, seed: int = 0) -> Split:
    """The clips in three disjoint groups: by the players `groups` names (rule "manifest"), else
    by a seeded draw of performers, else by clip name (the module docstring)."""
    if groups is not None:
        named = {group: set(groups.get(group, ())) for group in GROUPS}
        for first, second in (("train", "validation"), ("train", "test"), ("validation", "test")):
            shared = named[first] & named[second]
            if shared:
                raise UserError(f"the manifest's split puts player {sorted(shared)[0]} in both {first} and {second}")
        by_player = {player: group for group, players in named.items() for player in players}
        rule = "manifest"
    else:
        performers = sorted({clip.player for clip in clips if clip.player is not None})
        drawn = draw_groups(performers, fraction, seed) if len(performers) >= 3 else {}
        by_player = {player: group for group, players in drawn.items() for player in players}
        rule = "performer" if by_player else "clip name"

    def group_of(clip: Clip) -> str:
        if clip.player is not None and clip.player in by_player:
            return by_player[clip.player]
        if rule == "manifest" and clip.player is not None:
            return "train"        # a player the manifest's groups leave out is never held out
        value = _name_fraction(clip.name, seed)
        return "validation" if value < fraction else "test" if value < 2 * fraction else "train"

    sides = {group: [] for group in GROUPS}
    for clip in clips:
        sides[group_of(clip)].append(clip)
    return Split(sides["train"], sides["validation"], sides["test"], rule)


def manifest_groups(data: Path) -> dict[str, list[str]] | None:
    """{group: players} from a dataset's manifest (the built-in set names them), else None. A
    manifest that names no validation players (version 2 of the built-in set) gives None, so the
    validation players are drawn; says so on stderr, and when the set is outdated."""
    path = Path(data) / MANIFEST
    try:
        manifest = json.loads(path.read_text()) if path.is_file() else {}
    except (OSError, ValueError) as error:
        raise UserError(f"cannot read {path} ({error}); remake the dataset or remove the file") from error
    note = stale_note(Path(data), manifest)
    if note:
        print(note, file=sys.stderr)
    groups = manifest.get("split")
    if not isinstance(groups, dict):
        return None
    if "validation" not in groups:
        print(f"note: {path} names no validation players; they are drawn from its performers", file=sys.stderr)
        return None
    return {group: list(groups.get(group, [])) for group in GROUPS}


def load_split(data: Path, clips: list[Clip]) -> Split:
    """The dataset's clips in their three groups, by its manifest's rule where it has one."""
    return split_clips(clips, groups=manifest_groups(data))
