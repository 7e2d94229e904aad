"""A training recipe: the runs that make a model folder, one after another, and how it is shipped.

A recipe is a TOML file (models/demo/recipe.toml is the shipped pair's; `make train` runs it):

    [defaults]            # settings every run takes unless it names its own
    batch_size = 128
    [[run]]               # one run each, in order
    kind = "trajectory"   # trajectory, motion or cm
    folder = "base"       # where it writes, under the recipe's output folder (default: that folder)
    steps = 1500
    init_from = "base/trajectory.pt"   # also under the output folder
    [ship]                # optional: ship the output folder with its model card when the runs are done
    to = "models/demo"

A run's keys are TrainSettings fields (`smgdiff train KIND`'s options, with _ for -). Every run is
run with --continue semantics: one that has trained its steps is left alone, an unfinished one
of the same settings goes on, so running the recipe again after an interruption goes on where it
stopped. `fresh` starts every run over instead.
"""
import dataclasses
from dataclasses import dataclass
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:   # Python 3.10
    import tomli as tomllib

from ..errors import UserError
from ..models.pipeline import SkillGuidance
from .settings import TrainSettings
from .tasks import TASKS

# TrainSettings fields a recipe may set per run (the rest come from the command line).
RUN_KEYS = {field.name for field in dataclasses.fields(TrainSettings)} - {
    "kind", "data", "out", "resume", "force", "keep_going", "progress"}
FLOAT_KEYS = {"lr", "balance_skills", "kick_weight", "loss_ball", "skill_guidance", "skill_guidance_share"}
PATH_KEYS = {"init_from"}
STRING_KEYS = {"config"}
SHIP_KEYS = {"to", "skill_guidance", "skill_guidance_skills", "skill_guidance_share", "notes_file"}


@dataclass
class Run:
    kind: str
    folder: str
    options: dict             # TrainSettings fields

    def describe(self) -> str:
        return f"{self.kind} -> {self.folder or '.'}, {self.options.get('steps', 'default')} steps"


@dataclass
class Ship:
    to: Path
    skill_guidance: SkillGuidance
    notes_file: Path | None


@dataclass
class Recipe:
    path: Path
    runs: list[Run]
    ship: Ship | None

    def settings(self, data: Path, out: Path, fresh: bool = False) -> list[TrainSettings]:
        """Each run's TrainSettings: its kind's defaults (as `smgdiff train KIND` has them), the
        recipe's, and the command line's data and output folder."""
        out = Path(out)
        runs = []
        for run in self.runs:
            options = dict(run.options)
            for key in PATH_KEYS & options.keys():
                options[key] = out / options[key]
            options = {**TASKS[run.kind].run_defaults, **options}
            runs.append(TrainSettings(kind=run.kind, data=Path(data), out=out / run.folder, force=fresh,
                                      keep_going=not fresh, **options))
        return runs


def _value(where: str, key: str, value):
    """A run's value checked against its TrainSettings field (TOML writes 1 for 1.0)."""
    if key in FLOAT_KEYS:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise UserError(f"{where}: {key} must be a number, got {value!r}")
        return float(value)
    if key in PATH_KEYS or key in STRING_KEYS:
        if not isinstance(value, str):
            raise UserError(f"{where}: {key} must be a string, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, int):
        raise UserError(f"{where}: {key} must be a whole number, got {value!r}")
    return value


def _run(path: Path, number: int, table: dict, defaults: dict) -> Run:
    where = f"{path}: run {number}"
    table = dict(table)
    kind = table.pop("kind", None)
    if kind not in TASKS:
        raise UserError(f"{where}: kind must be one of {', '.join(TASKS)}, got {kind!r}")
    folder = table.pop("folder", "")
    if not isinstance(folder, str) or Path(folder).is_absolute():
        raise UserError(f"{where}: folder must be a path under the output folder, got {folder!r}")
    unknown = sorted(table.keys() - RUN_KEYS)
    if unknown:
        raise UserError(f"{where}: unknown setting(s) {', '.join(unknown)}; a run takes {', '.join(sorted(RUN_KEYS))}")
    options = {key: _value(where, key, value) for key, value in {**defaults, **table}.items()}
    return Run(kind, folder, options)


def _ship(path: Path, table: dict) -> Ship:
    unknown = sorted(table.keys() - SHIP_KEYS)
    if unknown or "to" not in table:
        raise UserError(f"{path}: [ship] needs `to` and takes {', '.join(sorted(SHIP_KEYS))}"
                        + (f"; unknown: {', '.join(unknown)}" if unknown else ""))
    where = f"{path}: [ship]"
    weight, share = (_value(where, key, table[key]) if key in table else None
                     for key in ("skill_guidance", "skill_guidance_share"))
    skills = table.get("skill_guidance_skills")
    if skills is not None and not (isinstance(skills, list) and all(isinstance(name, str) for name in skills)):
        raise UserError(f"{where}: skill_guidance_skills must be a list of skill names, got {skills!r}")
    try:
        guidance = SkillGuidance(weight, skills, share)
    except ValueError as error:
        raise UserError(f"{where}: {error}") from None
    notes = table.get("notes_file")
    return Ship(Path(table["to"]), guidance, Path(notes) if notes else None)


def load_recipe(path) -> Recipe:
    path = Path(path)
    try:
        content = tomllib.loads(path.read_text())
    except OSError as error:
        raise UserError(f"cannot read the recipe {path} ({error})") from None
    except tomllib.TOMLDecodeError as error:
        raise UserError(f"{path} is not valid TOML ({error})") from None
    unknown = sorted(content.keys() - {"defaults", "run", "ship"})
    if unknown:
        raise UserError(f"{path}: unknown table(s) {', '.join(unknown)}; a recipe has [defaults], [[run]] and [ship]")
    defaults = content.get("defaults", {})
    unknown = sorted(defaults.keys() - RUN_KEYS)
    if unknown:
        raise UserError(f"{path}: [defaults]: unknown setting(s) {', '.join(unknown)}")
    tables = content.get("run", [])
    if not tables:
        raise UserError(f"{path} has no [[run]]: nothing to train")
    runs = [_run(path, number, table, defaults) for number, table in enumerate(tables, 1)]
    return Recipe(path, runs, _ship(path, content["ship"]) if "ship" in content else None)
