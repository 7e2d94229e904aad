"""eval.md (the tables, laid out like the paper's) and eval.json (every figure, the settings, the
seeds and the machine) from the harness's results."""
import json
import math
import platform
import subprocess
from pathlib import Path

import torch

from ..atomic import atomic_path
from ..timing import machine
from ..skills import SKILLS
from .scoring import GROUND_TRUTH

# (header, result key, how to show it); lower is better unless the header says otherwise.
MAIN_COLUMNS = (("FID", "fid", "{:.3f}"), ("Foot slide (CAMDM)", "camdm_foot_slide", "{:.3f}"),
                ("Toe slide (5 cm)", "foot_slide", "{:.3f}"), ("Accel (m/s²)", "acceleration", "{:.2f}"),
                ("Diversity ↑", "diversity", "{:.3f}"), ("Traj err (°)", "trajectory_error", "{:.2f}"),
                ("Orient err (°)", "orientation_error", "{:.2f}"), ("Skill acc ↑", "skill_accuracy", "percent"))
PHYSICS_COLUMNS = (("Ghost touches (% frames)", "ghost_touch_rate", "percent2"),
                   ("Flight deviation (cm)", "flight_deviation", "cm"),
                   ("Flights off by >2 cm", "flight_over_2cm", "percent"),
                   ("Ball on foot", "ball_on_foot", "percent"), ("Touch distance (cm)", "touch_distance", "cm"),
                   ("Strike contact (frames)", "strike_contact_frames", "{:.1f}"),
                   ("Release speed (m/s)", "strike_release_speed", "{:.1f}"),
                   ("Flight bend (°)", "strike_flight_bend", "{:.1f}"),
                   ("Support foot (m/s)", "strike_support_foot_speed", "{:.2f}"),
                   ("Dribble lead (m)", "dribble_lead", "{:.2f}"),
                   ("Lead at a touch (m)", "dribble_lead_at_touch", "{:.2f}"))
CONTACT_COLUMNS = (("Contact err (cm)", "contact_error", "cm"), ("Foot on ball (label rule)", "ball_touch_share", "percent"),
                   ("Foot penetration (cm)", "foot_penetration", "cm2"),
                   ("Ball penetration (cm)", "ball_penetration", "cm2"), ("Ball accel (m/s²)", "ball_acceleration", "{:.1f}"),
                   ("Strike jump (m/s) ↑", "strike_speed_jump", "{:.1f}"), ("Root drift (m)", "root_error", "{:.2f}"))
PER_SKILL_TABLES = (("skill_accuracy", "Skill accuracy per skill (does each skill look like itself to the evaluator)",
                     "percent"),
                    ("camdm_foot_slide", "Foot slide (CAMDM) per skill", "{:.3f}"),
                    ("ball_on_foot", "Ball on foot per skill (a foot joint within reach of the ball's surface)", "percent"),
                    ("ghost_touch_rate", "Ghost touches per skill (% of frames)", "percent2"))
# What the ground truth has no figure for: it is what the others are measured against.
NOT_FOR_TRUTH = {"fid", "diversity", "trajectory_error", "orientation_error", "root_error"}
SEPARABLE = "*"
DEFINITIONS = """\
Every figure is the mean over the items (test segments; protocol 2: windows) with its 95%
bootstrap interval in brackets (1000 resamples of the items, smgdiff.eval.intervals); `*` marks a
row whose paired difference from SMGDiff (the same items, the same noise, the same resamples) has
an interval that excludes 0: only those differences are differences.

Definitions (smgdiff.eval.metrics, smgdiff.eval.fid and smgdiff.motion.ball_checks have each in
full, with its source): FID = Frechet distance of the evaluator's penultimate features of 60-frame
windows, projected on the principal components of the training players' real windows (each
scaled to unit variance), generated against ground truth, per skill, divided by the dimensions,
then averaged over skills (its interval sits above the value: FID grows in small samples, and a
resample holds about 63% distinct segments; compare rows by their marks); the floor
lines say what two sets of real windows read. Foot slide (CAMDM) = CAMDM's evaluation exactly: per
clip grounded by its lowest toe, toe in contact below 1 cm, mean toe displacement per contact frame
over the root's mean displacement per frame, averaged over clips. Toe slide (5 cm) = this
project's older measure (no grounding, 5 cm, both ends of the step). Accel = mean joint
acceleration. Diversity = mean feature distance between two samples of the same condition (0 for
deterministic motion matching). Traj err = absolute wrapped angle (degrees, as the paper) between
the root's direction of travel (over 1/3 s) and the wished one where the wish moves; Orient err =
absolute wrapped heading difference (degrees). Skill acc = the evaluator's prediction matches the
skill asked for.

Physics checks (nothing in the models optimises them; they read zero or near on the data): a
ghost touch is a frame where the ball's velocity departs from free-ball physics (gravity, drag,
bounce, rolling) with no foot at the ball; flight deviation = the largest distance of an airborne
free ball from the ballistic path fitted to its first frames; ball on foot = share of frames with a
foot joint at the ball's surface; touch distance = the nearest foot joint's distance from the
ball's surface on frames where the ball's velocity changes beyond physics; the strike figures
(shoot segments with a strike): frames of foot contact around it, the ball's speed after it, the
bend of its free flight, the support foot's speed. Contact err = the contact guidance's own
objective (distance at its contact events), kept for reference: it cannot show whether guidance
makes contacts real; foot on ball (label rule) = the dataset's labelling rule on the frames with
the ball under control; penetration = mean depth below the ground; strike jump = the largest
one-frame rise of ball speed in a shoot segment; root drift = mean distance from the wished root."""


def _number(value, form: str) -> str:
    if form == "percent":
        return f"{100 * value:.1f}%"
    if form == "percent2":
        return f"{100 * value:.2f}%"
    if form == "cm":
        return f"{100 * value:.1f}"
    if form == "cm2":
        return f"{100 * value:.2f}"
    return form.format(value)


def _missing(value) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def _show(figure, form: str, with_interval: bool = True) -> str:
    """A figure (a number, or a {value, low, high[, vs_baseline]} dict) as a table cell."""
    if isinstance(figure, dict):
        if _missing(figure.get("value")):
            return "—"
        cell = _number(figure["value"], form)
        if with_interval and not (_missing(figure.get("low")) or _missing(figure.get("high"))):
            cell += f" [{_number(figure['low'], form)}, {_number(figure['high'], form)}]"
        return cell + (SEPARABLE if figure.get("vs_baseline", {}).get("separable") else "")
    return "—" if _missing(figure) else _number(figure, form)


def table(rows: list[tuple[str, dict]], columns, blank: set = frozenset()) -> list[str]:
    """Markdown table lines: one row per (name, results); keys in `blank` show a dash for rows
    named "Ground truth"."""
    lines = ["| Method | " + " | ".join(header for header, _, _ in columns) + " |",
             "|---|" + "---|" * len(columns)]
    for name, result in rows:
        figures = result.get("figures", {})
        cells = ["—" if name == GROUND_TRUTH and key in blank else _show(figures.get(key, result.get(key)), form)
                 for _, key, form in columns]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def per_skill_table(rows: list[tuple[str, dict]], key: str, form: str, skills: list[str]) -> list[str]:
    lines = ["| Method | " + " | ".join(skills) + " |", "|---|" + "---|" * len(skills)]
    return lines + [f"| {name} | " + " | ".join(_show(result.get("per_skill", {}).get(key, {}).get(skill), form)
                                                 for skill in skills) + " |" for name, result in rows]


def floor_lines(floor: dict) -> list[str]:
    """What real against real reads: the line printed beside the FID column."""
    def show(entry):
        return f"{entry['value']:.3f} [{entry['low']:.3f}, {entry['high']:.3f}]"
    return [f"FID floor, real against real, in the {floor['dimension']}-dimensional feature space: two disjoint "
            f"halves of the reference windows {show(floor['half_split'])}; training players against the reference "
            f"{show(floor['train_vs_test'])} (mean [2.5th, 97.5th percentile] over draws; reference windows per skill: "
            + ", ".join(f"{skill} {count}" for skill, count in floor["windows_per_skill"].items()) + ")."]


def git_commit() -> str:
    """The source's commit (short), with "+changes" when tracked files differ from it."""
    source = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=source, capture_output=True,
                                text=True, timeout=10, check=True).stdout.strip()
        changed = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=source,
                                 capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown (not a git checkout)"
    return commit + ("+changes" if changed else "")


def machine_info() -> dict:
    return {"cpu": machine(), "threads": torch.get_num_threads(), "torch": str(torch.__version__),
            "python": platform.python_version(), "platform": platform.platform(), "commit": git_commit()}


def true_trajectory_section(results: dict) -> list[str]:
    methods = list(results["methods"].items())
    rows = [(GROUND_TRUTH, results["ground_truth"]), *methods]
    conditions = results["conditions"]
    skills = [skill for skill in SKILLS if conditions["per_skill"].get(skill)]
    latency = ["| Method | ms p50 | ms p99 | batched ms per generation |", "|---|---|---|---|"]
    latency += [f"| {name} | {r['latency_p50_ms']:.1f} | {r['latency_p99_ms']:.1f} | {r['batched_ms_per_generation']:.1f} |"
                for name, r in methods]
    runtime = ["| Steps | FID | ms p50 | ms p99 |", "|---|---|---|---|"]
    runtime += [f"| {row['steps']} | {_show(row['fid'], '{:.3f}')} | {row['p50_ms']:.1f} | {row['p99_ms']:.1f} |"
                for row in results["runtime"]]
    per_skill = [line for key, title, form in PER_SKILL_TABLES
                 for line in [f"{title}:", "", *per_skill_table(rows, key, form, skills), ""]]
    return [
        f"## Protocol 1: true trajectories of the {results.get('split', 'test')} players (the paper's)", "",
        f"{conditions['count']} segments of {conditions['frames']} frames ({conditions['given_frames']} given, then "
        f"{conditions['generations']} generations of which {conditions['frames_per_generation']} frames are played); "
        "every method is given the skill and the waypoints of the true trajectory. "
        f"SMGDiff's skill guidance: {results.get('skill_guidance', 'not recorded')}. "
        f"{results['wall_seconds'] / 60:.1f} min.", "",
        *table(rows, MAIN_COLUMNS, NOT_FOR_TRUTH), "", *floor_lines(results["fid_floor"]), "",
        "Ball physics (checks no model component optimises):", "", *table(rows, PHYSICS_COLUMNS), "",
        "Contacts and ground:", "", *table(rows, CONTACT_COLUMNS, NOT_FOR_TRUTH), "",
        "FID per skill (no interval):", "", *fid_per_skill_table(methods, skills), "",
        *per_skill, "One generation for one player (batch 1, one thread, eager):", "", *latency, "",
        "Denoising steps (SMGDiff with CGM):", "", *runtime, ""]


def fid_per_skill_table(rows: list[tuple[str, dict]], skills: list[str]) -> list[str]:
    lines = ["| Method | " + " | ".join(skills) + " |", "|---|" + "---|" * len(skills)]
    return lines + [f"| {name} | " + " | ".join(_show(result.get("fid_per_skill", {}).get(skill), "{:.3f}")
                                                 for skill in skills) + " |" for name, result in rows]


def recorded_section(results: dict) -> list[str]:
    rows = list(results["methods"].items())
    return ["## Protocol 2: recorded input streams", "", results["note"], "", *table(rows, MAIN_COLUMNS), "",
            "Ball physics:", "", *table(rows, PHYSICS_COLUMNS), "",
            "Contacts and ground:", "", *table(rows, CONTACT_COLUMNS), ""]


def markdown(report: dict) -> str:
    settings, info, evaluator = report["settings"], report["machine"], report["evaluator"]
    split = report.get("split", {})
    lines = [
        "# SMGDiff-RT evaluation", "",
        f"Model `{settings['model']}`, evaluator `{settings['evaluator']}` (test-player accuracy "
        f"{_show(evaluator.get('test_accuracy'), 'percent')}), data `{settings['data']}`, **{settings['split']} "
        f"players** ({', '.join(split.get(settings['split'], {}).get('players', [])) or 'not named'}; groups by "
        f"{split.get('rule', '?')}), seed {settings['seed']}; commit {info['commit']}; {info['cpu']}; "
        f"{info['threads']} torch thread(s), torch {info['torch']}; {report['wall_seconds'] / 60:.1f} min in all.", ""]
    if "true_trajectories" in report:
        lines += true_trajectory_section(report["true_trajectories"])
    if "recorded_inputs" in report:
        lines += recorded_section(report["recorded_inputs"])
    return "\n".join(lines + [DEFINITIONS, ""])


def summary_lines(report: dict) -> list[str]:
    """What `smgdiff eval` prints when it ends: each protocol's main table, with intervals and
    marks, and FID's floor (eval.md has the rest)."""
    lines = []
    if "true_trajectories" in report:
        results = report["true_trajectories"]
        rows = [(GROUND_TRUTH, results["ground_truth"]), *results["methods"].items()]
        lines += [f"Protocol 1, {report['settings']['split']} players:", *table(rows, MAIN_COLUMNS, NOT_FOR_TRUTH), "",
                  *floor_lines(results["fid_floor"]), ""]
    if "recorded_inputs" in report:
        lines += ["Protocol 2, recorded inputs:", *table(list(report["recorded_inputs"]["methods"].items()), MAIN_COLUMNS),
                  ""]
    return lines + [f"{SEPARABLE}: the paired difference from SMGDiff is outside its 95% interval", ""]


def strict_json(value):
    """`value` with NaN and infinities as null, which JSON has no other way to say."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {key: strict_json(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict_json(item) for item in value]
    return value


def write_json(value, path: Path) -> Path:
    with atomic_path(path) as temporary:
        temporary.write_text(json.dumps(strict_json(value), indent=1, allow_nan=False) + "\n")
    return path


def write_report(report: dict, out: Path) -> tuple[Path, Path]:
    """Write OUT/eval.md and OUT/eval.json; returns their paths."""
    markdown_path = Path(out) / "eval.md"
    with atomic_path(markdown_path) as temporary:
        temporary.write_text(markdown(report))
    return markdown_path, write_json(report, Path(out) / "eval.json")
