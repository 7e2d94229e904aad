"""The built-in dataset on disk: a clip plan drawn from one seed, clips built in worker processes,
a Soccer-X tree and its manifest written to a temporary folder and moved into place whole.

Everything random is fixed before any clip is built: the players, each clip's kind and player,
and each clip's own generator, seeded by (seed, clip index). So the output depends on the seed
alone, not on the number of workers or the order they finish in.
"""
import json
import multiprocessing
import os
import shutil
import signal
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ...errors import UserError
from ...progress import Progress
from ...skills import SKILLS, SOCCERX_LABEL_TO_SKILL
from ..soccerx import MANIFEST, write_clip
from . import generate
from .players import Player, sample_players

# Bumped whenever the same seed would give different clips; what each version changed is in
# python_server/CHANGELOG.md.
GENERATOR = "smgdiff-synth 3"

CLIPS_PER_PART = 100
DEFAULT_CLIPS = 950      # about 250k frames: the default kind mix averages about 265 frames a clip
# About 16 clips a player, as in version 2, with more players so that the held-out groups hold
# about 230 evaluation segments each (version 2's 6 test players held 144): intervals shrink with
# the square root of the segments.
DEFAULT_PLAYERS = 60


def built_in_version(manifest: dict) -> str | None:
    """The generator version ("smgdiff-synth N") that wrote a manifest, if a version of this
    generator did; None for any other dataset (Soccer-X)."""
    made_by = str(manifest.get("generator", ""))
    return made_by if made_by.startswith(GENERATOR.split()[0] + " ") else None


def stale_note(folder: Path, manifest: dict) -> str | None:
    """What to tell the user when `manifest` was written by an older version of this generator
    (its numbers do not compare with the current set's), else None."""
    made_by = built_in_version(manifest)
    if made_by in (None, GENERATOR):
        return None
    return (f"warning: {folder} was made by {made_by}, and this version makes {GENERATOR} (different clips); "
            f"`make data` or `smgdiff data synth --out {folder} --update` remakes it")


def update_action(out: Path, clips: int, players: int, seed: int, skills=None) -> str:
    """What `smgdiff data synth --update` does with `out`: "write" (missing or empty), "current"
    (this version's set made with these settings: nothing to do), "remake" (a built-in set from an
    older version or other settings) or "foreign" (anything else, such as a Soccer-X folder: left
    alone)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UserError(f"{out} is a file, not a folder; choose another --out")
    if not out.is_dir() or not any(out.iterdir()):
        return "write"
    path = out / MANIFEST
    try:
        manifest = json.loads(path.read_text()) if path.is_file() else {}
    except (OSError, ValueError):
        manifest = {}
    made_by = built_in_version(manifest)
    if made_by is None:
        return "foreign"
    request = {"clips": clips, "players": players, "seed": seed, "skills": list(resolve_skills(skills))}
    return "current" if made_by == GENERATOR and manifest.get("created_with") == request else "remake"


def final_skill(kind: str) -> str:
    """A clip is labelled with the skill it ends in: 'stand>dribble' is a dribble clip."""
    return kind.split(">")[-1]


@dataclass(frozen=True)
class PlannedClip:
    index: int
    kind: str
    player: Player
    seed: int

    @property
    def name(self) -> str:
        return f"synth_{self.index:06d}_{final_skill(self.kind)}"

    @property
    def file(self) -> str:
        return f"clip/Part{self.index // CLIPS_PER_PART + 1}/{self.name}.pt"

    def rng(self) -> np.random.Generator:
        return np.random.default_rng((self.seed, self.index))


def resolve_skills(names) -> tuple[str, ...]:
    """Skill names or Soccer-X labels ('beat' is trick) -> skills in SKILLS order; None is all."""
    if not names:
        return SKILLS
    known = {**{skill: skill for skill in SKILLS}, **SOCCERX_LABEL_TO_SKILL}
    unknown = [name for name in names if name not in known]
    if unknown:
        aliases = ", ".join(f"{label} = {skill}" for label, skill in SOCCERX_LABEL_TO_SKILL.items() if label != skill)
        raise UserError(f"unknown skill '{unknown[0]}'; choose from {', '.join(SKILLS)} "
                        f"(Soccer-X labels work too: {aliases})")
    wanted = {known[name] for name in names}
    return tuple(skill for skill in SKILLS if skill in wanted)


def draw_kinds(count: int, skills: tuple[str, ...], rng: np.random.Generator) -> list[str]:
    """Clip kinds by their CLIP_KINDS weight among those ending in `skills`. One round over the
    skills comes first, so that each of them appears once there are as many clips as skills."""
    allowed = [kind for kind in generate.CLIP_KINDS if final_skill(kind) in skills]

    def weighted(kinds: list[str]) -> str:
        weights = np.array([generate.CLIP_KINDS[kind] for kind in kinds])
        return str(rng.choice(kinds, p=weights / weights.sum()))

    first_round = [weighted([k for k in allowed if final_skill(k) == skill]) for skill in skills[:count]]
    return first_round + [weighted(allowed) for _ in range(count - len(first_round))]


def plan_dataset(clips: int, players: int, seed: int, skills: tuple[str, ...]) -> tuple[list[Player], list[PlannedClip]]:
    rng = np.random.default_rng(seed)
    roster = sample_players(players, rng)
    kinds = draw_kinds(clips, skills, rng)
    # Round robin over a shuffled roster: every player gets the same number of clips (within one).
    order = rng.permutation(players)
    planned = [PlannedClip(index, kind, roster[order[index % players]], seed) for index, kind in enumerate(kinds)]
    return roster, planned


def _start_worker():
    # Ctrl-C reaches the whole process group: the parent alone handles it and stops the pool.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # The workers already fill the cores; more threads each would only compete.
    torch.set_num_threads(1)


def _build_and_write(job: tuple[PlannedClip, str]) -> dict:
    """Build one clip, write its file, return its manifest entry."""
    planned, folder = job
    clip, info = generate.build_clip(planned.name, planned.kind, planned.player, planned.rng())
    write_clip(Path(folder) / planned.file, clip)
    return {
        "file": planned.file, "name": planned.name, "skill": info.skill, "kind": info.kind,
        "variant": info.variant, "player": planned.player.player_id, "frames": clip.frames,
        "seed": [planned.seed, planned.index],
        "segments": [[skill, int(start), int(end)] for skill, start, end in info.segments],
        "events": [[what, int(frame)] for what, frame in info.events],
        "touches": int(info.touches), "stretched_frames": int(info.stretched_frames),
    }


@contextmanager
def _parallel_map(workers: int):
    """`map` over a pool of `workers` processes (in this process for one worker); leaving the
    block stops the pool, so no worker still writes once the caller cleans up."""
    if workers == 1:
        yield map
        return
    # fork starts workers at once (spawn re-imports torch in each); spawn where there is no fork.
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    with multiprocessing.get_context(method).Pool(workers, initializer=_start_worker) as pool:
        yield pool.imap


def _build_all(planned: list[PlannedClip], folder: Path, workers: int, progress: bool) -> list[dict]:
    entries, frames = [], 0
    bar = Progress(len(planned), "generating clips") if progress else None
    try:
        with _parallel_map(workers) as parallel_map:
            for entry in parallel_map(_build_and_write, [(p, str(folder)) for p in planned]):
                entries.append(entry)
                frames += entry["frames"]
                if bar:
                    bar.update(note=f"{frames} frames")
    finally:
        if bar:
            bar.close()
    return entries


def skill_totals(entries: list[dict]) -> dict:
    totals = {skill: {"clips": 0, "frames": 0} for skill in SKILLS}
    for entry in entries:
        totals[entry["skill"]]["clips"] += 1
        totals[entry["skill"]]["frames"] += entry["frames"]
    return totals


def _manifest(roster: list[Player], entries: list[dict], request: dict) -> dict:
    return {
        "generator": GENERATOR,
        "seed": request["seed"],
        "created_with": request,
        "split": {split: [p.player_id for p in roster if p.split == split] for split in ("train", "validation", "test")},
        "totals": {"clips": len(entries), "frames": sum(e["frames"] for e in entries), "skills": skill_totals(entries)},
        "players": {p.player_id: p.to_json() for p in roster},
        "clips": entries,
    }


def _check_request(clips: int, players: int, seed: int, workers: int):
    if clips < 1:
        raise UserError(f"--clips must be at least 1, got {clips}")
    if players < 2:
        raise UserError(f"--players must be at least 2 (train and held-out players are disjoint), got {players}")
    if seed < 0:
        raise UserError(f"--seed must be 0 or more, got {seed}")
    if workers < 1:
        raise UserError(f"--workers must be at least 1, got {workers}")


def _check_destination(out: Path, overwrite: bool):
    if out.exists() and not out.is_dir():
        raise UserError(f"{out} is a file, not a folder; choose another --out")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise UserError(f"{out} is not empty; pass --force to replace it (the old contents are deleted "
                        "once the new dataset is in place), or choose another --out")


def _move_into_place(partial: Path, out: Path, overwrite: bool):
    _check_destination(out, overwrite)  # again: something may have appeared at `out` meanwhile
    if out.is_dir() and not any(out.iterdir()):
        out.rmdir()
    if not out.exists():
        os.replace(partial, out)
        return
    # Keep the old folder until the new one is in place, so a failure here loses neither.
    aside = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.old-"))
    os.replace(out, aside / out.name)
    try:
        os.replace(partial, out)
    except BaseException:
        os.replace(aside / out.name, out)
        aside.rmdir()
        raise
    shutil.rmtree(aside)


def write_dataset(out, clips: int = DEFAULT_CLIPS, players: int = DEFAULT_PLAYERS, seed: int = 0, skills=None,
                  overwrite: bool = False, workers: int = 2, progress: bool = True) -> dict:
    """Write the built-in dataset to `out` (`out`/clip/PartK/<clip>.pt and `out`/manifest.json).

    `skills` limits the clips to those ending in these skills (names or Soccer-X labels). Nothing
    appears at `out` unless the whole dataset was written: a failure or Ctrl-C leaves it as it was.
    Returns a summary: clip and frame totals per skill, the player split and the time taken.
    """
    started = time.monotonic()
    out = Path(out).resolve()
    _check_request(clips, players, seed, workers)
    skills = resolve_skills(skills)
    _check_destination(out, overwrite)
    roster, planned = plan_dataset(clips, players, seed, skills)
    request = {"clips": clips, "players": players, "seed": seed, "skills": list(skills)}

    out.parent.mkdir(parents=True, exist_ok=True)
    # Next to `out`, so that moving it into place is a rename on one file system.
    partial = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.partial-"))
    try:
        entries = _build_all(planned, partial, min(workers, clips), progress)
        manifest = _manifest(roster, entries, request)
        (partial / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n")
        _move_into_place(partial, out, overwrite)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    return {"out": str(out), "seed": seed, **manifest["totals"],
            "split": {split: len(ids) for split, ids in manifest["split"].items()},
            "seconds": time.monotonic() - started}
