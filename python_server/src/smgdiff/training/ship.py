"""Shipping a trained pair (and the CM baseline): inference-only checkpoints and the model card.

`smgdiff models ship SRC DST` copies SRC/trajectory.pt and SRC/motion.pt to DST without the
resume state (raw weights and optimizer moments: three of the four copies of the weights) and
writes DST/MODEL_CARD.md from what the checkpoints record. The card's measured sections (speed,
the evaluation, the decisions behind the settings) are written by hand in a notes file
(`--notes-file`, models/demo/NOTES.md for the demo pair) that a retrain leaves alone, so they
survive `make train`; every figure in it should say which checkpoint it was measured on.

`smgdiff models ship-cm SRC DST` does the same for the CM baseline alone (SRC/cm.pt, its own short
card: what it is, its condition, how it was trained).
"""
from pathlib import Path

from ..atomic import atomic_path, atomic_torch_save
from ..errors import UserError
from ..models.checkpoint import load_checkpoint
from ..models.cm import CM_FILE
from .record import recorded_pieces
from ..models.pipeline import MOTION_FILE, TRAJECTORY_FILE, SkillGuidance

CARD = "MODEL_CARD.md"
# The pair's files, in the card's order: (file, checkpoint kind, the card's section name).
PARTS = ((TRAJECTORY_FILE, "trajectory", "Trajectory model (TGM)"), (MOTION_FILE, "motion", "Motion denoiser"))

KNOWN_LIMITS = """\
- Trained on the built-in procedural dataset only (`smgdiff data synth`, seed 0): its motion is
  cleaner and less varied than motion capture (no toes, no hands, scripted tricks, one shot
  technique). Numbers measured on it say how well the models learn that data, not how they would
  do on Soccer-X.
- CPU training on 2 cores is short by research standards (see the steps above): the models
  underfit, and more steps (`smgdiff train ... --resume --steps N`, or a GPU) improve them.
- Joint positions in the FK loss use the default skeleton; per-player bone scale is not an input.
- The TGM's variety loss gives diversity from noise, but nothing checks that every hypothesis is
  plausible for every control.
- Contact guidance takes the paper's contact events (ball acceleration over 2 m/s^2), which fire
  on the generated ball's jitter: a foot is at the ball far more often than in the data ("Ball on
  foot" under "What it does" above). The server leaves dribbles out (GuidanceConfig.skills), which
  brings that down; on the recorded plays it costs some realism and path-following.
- The model's own ball does not obey physics: while it has the ball its velocity changes with no
  foot at it and an airborne ball is carried off its ballistic path, and at each new generation it
  places the ball 10 cm to 1 m from where its past has it. The served ball is free-ball physics that
  the model only touches where a foot is at it (smgdiff.motion.played_ball,
  python_server/docs/ball-physics.md), so what is shown obeys physics; the model's ball rows do not.
- The denoiser is not told the body it is posed on: a short player's standing pelvis drifts up to
  the usual height and his feet float. The cleanup grounds stands only (CleanupConfig.ground_skills).
"""


def _fmt(value) -> str:
    return f"{value:.4f}" if isinstance(value, float) else str(value)


def _history(meta: dict) -> list[str]:
    """Card lines for how the run was made beyond its own steps: the checkpoint it started from
    (--init-from), skill balancing and a schedule longer than the run (--schedule-steps)."""
    lines = []
    start = meta.get("init_from")
    if start:
        lines.append(f"- Started from `{start.get('path')}` (--init-from): {start.get('steps')} steps, "
                     f"{(start.get('wall_seconds') or 0.0) / 60:.1f} min, validation loss {_fmt(start.get('val_loss'))}, "
                     f"data {start.get('data_generator') or 'version not recorded'}; "
                     "the training time below is this run's own.")
    if meta.get("balance_skills"):
        lines.append(f"- Windows drawn with --balance-skills {meta['balance_skills']:g} "
                     "(1: every skill equally often).")
    if meta.get("kick_weight", 1.0) != 1.0:
        lines.append(f"- Windows whose future holds a kick drawn {meta['kick_weight']:g} times as often (--kick-weight).")
    schedule = meta.get("schedule_steps")
    if schedule and schedule != meta.get("steps"):
        lines.append(f"- Learning-rate schedule of {schedule} steps (--schedule-steps), stopped at step {meta.get('steps')}.")
    return lines


def _training_time(meta: dict, minutes: float) -> str:
    """The card's line for how long the run took, and where; a run resumed after interruptions
    lists its pieces."""
    line = f"- Training time: {minutes:.1f} min on {meta.get('hardware', '?')} (torch {meta.get('torch', '?')})."
    pieces = recorded_pieces(meta)
    if len(pieces) < 2:
        return line
    parts = [f"steps {piece['from_step']}-{piece['to_step']} in {(piece['seconds'] or 0.0) / 60:.1f} min"
             + ("" if piece["hardware"] == meta.get("hardware") else f" on {piece['hardware']}") for piece in pieces]
    return line[:-1] + f", in {len(pieces)} pieces (resumed after interruptions): " + "; ".join(parts) + "."


def _chain_time(meta: dict, minutes: float) -> list[str]:
    """For a run started from another checkpoint (--init-from): the time of the two together, what
    `make train` spends on this model."""
    start = meta.get("init_from")
    if not start or start.get("wall_seconds") is None:
        return []
    base = start["wall_seconds"] / 60
    return [f"- With the run it started from: {start.get('steps')} + {meta.get('steps')} steps, "
            f"{base:.1f} + {minutes:.1f} = {base + minutes:.1f} min."]


def _group(group: dict | None) -> str:
    """One group of a checkpoint's data: its clips, frames, windows and players."""
    if not group:
        return "not recorded"
    players = group.get("players")
    return (f"{group.get('clips')} clips, {group.get('frames')} frames, {group.get('windows')} windows"
            + (f" of players {', '.join(players)}" if players else ""))


def _section(name: str, payload: dict, size_mb: float) -> str:
    meta, config = payload.get("meta", {}), payload["config"]
    minutes = meta.get("wall_seconds", 0.0) / 60
    lines = [f"## {name} (`{payload['kind']}`)", "",
             f"- File size: {size_mb:.1f} MB (EMA weights, config and feature statistics).",
             f"- Config `{meta.get('config_name', '?')}`: " + ", ".join(f"{k}={v}" for k, v in config.items()),
             f"- Data: `{meta.get('data', '?')}` ({meta.get('data_generator') or 'version not recorded'}); "
             f"train {_group(meta.get('train'))}; validation {_group(meta.get('validation', meta.get('test')))}.",
             f"- Seed {meta.get('seed')}, {meta.get('steps')} steps at batch {meta.get('batch_size')} x "
             f"{meta.get('processes', 1)} process(es), peak learning rate {meta.get('learning_rate')}.",
             *_history(meta),
             _training_time(meta, minutes),
             *_chain_time(meta, minutes),
             f"- Final training loss {_fmt(meta.get('train_loss'))}; validation loss (validation players, EMA "
             f"weights) {_fmt(meta.get('val_loss'))}: " +
             ", ".join(f"{k} {_fmt(v)}" for k, v in (meta.get("val_losses") or {}).items()), ""]
    return "\n".join(lines)


def inference_payload(path, kind: str) -> dict:
    """The checkpoint at `path` (of `kind`) without its resume state."""
    payload = load_checkpoint(path, kind)
    payload.pop("model", None)
    return payload


def read_notes(notes: str = "", notes_file=None) -> str:
    """The card's hand-written part: `notes_file`'s Markdown (its own `##` sections) or, without
    one, `notes` under a Speed heading; an unreadable or empty file is refused."""
    if notes and notes_file:
        raise UserError("give --notes or --notes-file, not both")
    if notes_file is None:
        return "\n".join(["## Speed and the choice of default", "",
                          notes or "Run `smgdiff bench model` for this machine's figures.", ""])
    path = Path(notes_file)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as error:
        raise UserError(f"cannot read the card notes {path}: {error}") from None
    if not text.strip():
        raise UserError(f"the card notes {path} are empty")
    if not text.lstrip().startswith("## "):
        raise UserError(f"the card notes {path} must start with a '## ' section heading "
                        "(they go into the card between the models' sections and the known limits)")
    return text.strip() + "\n"


def ship(source, target, notes: str = "", skill_guidance: SkillGuidance = SkillGuidance(), notes_file=None) -> Path:
    """Copy the pair to `target` and write its card; `skill_guidance` sets the motion model's
    default guidance on the skill (its fields left None: as trained). The card's hand-written part
    is `notes_file` (Markdown with its own sections) or the text `notes`."""
    source, target = Path(source), Path(target)
    written_notes = read_notes(notes, notes_file)   # before anything is written
    settings = skill_guidance.config_keys()
    payloads = {}   # both loaded before either is written: a bad motion file leaves DST's pair as it was
    for file, kind, _ in PARTS:
        payload = inference_payload(source / file, kind)
        if kind == "motion":
            payload["config"] = {**payload["config"], **settings}
        payloads[file] = payload
    sections = []
    for file, _, name in PARTS:
        atomic_torch_save(payloads[file], target / file)
        sections.append(_section(name, payloads[file], (target / file).stat().st_size / 1e6))
    card = "\n".join([
        "# SMGDiff-RT demo models", "",
        "A trajectory model and a motion denoiser trained on the built-in dataset; together they are",
        "the default `models/demo` that the server (`make serve`, `make demo`), `smgdiff eval`,",
        "`smgdiff sample` and the benchmarks load.",
        "Reproduce with `make train` (it writes here and rewrites this card).",
        *([f"The sections after the models' are written by hand in `{notes_file}`, which the ship puts back "
           "into the card; each figure there says which checkpoint it was measured on."] if notes_file else []), "",
        *sections, written_notes, "## Known limits", "", KNOWN_LIMITS])
    return write_card(target, card)


def write_card(target: Path, card: str) -> Path:
    with atomic_path(target / CARD) as temporary:
        temporary.write_text(card)
    return target / CARD


CM_INTRO = """\
# CM baseline (CAMDM-style)

The model behind the evaluation's "CM" row (smgdiff.models.cm.load_cm): a CAMDM-style motion
denoiser trained as its own model. Its condition is the skill, the 10 past frames and a target
in place of SMGDiff's 45-frame trajectory: the direction (x, z) on the ground from the current
root to where the player should be 1.5 s ahead, the speed (m/s) of the straight path there and
the heading (sin, cos) to face there (CAMDM's control: a direction and a speed, and its path's
facing). In the evaluation the target comes from the last waypoint. No trajectory model, no
contact guidance, no skill guidance; sampled with the diffusion steps it was trained with.
Reproduce with `smgdiff train cm --data DIR --out DIR` (its defaults are its recipe,
smgdiff.training.tasks.CMTask) and `smgdiff models ship-cm`.
"""

CM_LIMITS = """\
## Known limits

- Trained on the built-in procedural dataset only, and for a short CPU run: like the pair in
  models/demo, it underfits, so it is compared with a pair trained the same way, not with CAMDM's
  own figures.
- Below 5 cm of travel the target's direction fades to zero (TARGET_DIRECTION_FADE): standing and
  turning on the spot are told apart by the heading alone.
"""


def ship_cm(source, target) -> Path:
    """Copy SRC/cm.pt to `target` without its resume state and write the CM baseline's card."""
    source, target = Path(source), Path(target)
    payload = inference_payload(source / CM_FILE, "cm")
    atomic_torch_save(payload, target / CM_FILE)
    section = _section("CM baseline", payload, (target / CM_FILE).stat().st_size / 1e6)
    return write_card(target, "\n".join([CM_INTRO, section, CM_LIMITS]))
