"""eval.md (the tables, laid out like the paper's) and eval.json (every figure, the settings, the
seeds and the machine) from the harness's results."""
import json
import math
import platform
import subprocess
from pathlib import Path

import torch

from ..atomic import atomic_path
from ..bench.latency import machine
from ..skills import SKILLS

# (header, result key, how to show it); lower is better unless the header says otherwise.
MAIN_COLUMNS = (("FID", "fid", "{:.3f}"), ("Foot slide", "foot_slide", "{:.3f}"),
                ("Accel (m/s²)", "acceleration", "{:.2f}"), ("Diversity ↑", "diversity", "{:.3f}"),
                ("Traj err (°)", "trajectory_error", "{:.2f}"), ("Orient err (°)", "orientation_error", "{:.2f}"),
                ("Skill acc ↑", "skill_accuracy", "percent"), ("ms", "latency_p50_ms", "{:.1f}"))
CONTACT_COLUMNS = (("Contact err (cm)", "contact_error", "cm"), ("Contact events", "contact_events", "{:d}"),
                   ("Foot on ball", "ball_touch_share", "percent"),
                   ("Foot penetration (cm)", "foot_penetration", "cm2"),
                   ("Ball penetration (cm)", "ball_penetration", "cm2"), ("Ball accel (m/s²)", "ball_acceleration", "{:.1f}"),
                   ("Strike jump (m/s) ↑", "strike_speed_jump", "{:.1f}"), ("Root drift (m)", "root_error", "{:.2f}"))
# What the ground truth has no figure for: it is what the others are measured against.
NOT_FOR_TRUTH = {"fid", "diversity", "trajectory_error", "orientation_error", "root_error", "latency_p50_ms"}
DEFINITIONS = """\
Definitions (smgdiff.eval.metrics has each in full): FID = Frechet distance of the evaluator's
penultimate features of 60-frame windows, generated vs ground truth, per skill, divided by the
feature dimension, then averaged over skills. Foot slide = mean horizontal toe displacement per
frame while the toe is below 5 cm, over the mean root displacement per frame. Accel = mean joint
acceleration. Diversity = mean feature distance between two samples of the same condition (0 for
deterministic motion matching). Traj err = absolute wrapped angle between the root's direction of
travel (over 1/3 s) and the wished one where the wish moves; Orient err = absolute wrapped heading
difference. Skill acc = the evaluator's prediction matches the skill asked for. ms = one
generation (45 frames) for one player, p50, one thread, eager. Contact err = distance from the
nearest foot joint to the ball's surface at contact events (something other than gravity
accelerates the ball by more than 2 m/s^2 while it is under control); foot on ball = share of
the frames with the ball under control on which a foot touches it (the dataset's labelling rule:
within 15 cm of an ankle or toe, 30 cm of a lifted foot); penetration = mean depth
below the ground over all frames (feet) or the frames the ball is under control (ball); ball
accel = mean ball acceleration while it is under control; strike jump = the largest one-frame
rise of ball speed in a shoot segment, averaged over them (a sharp strike is one jump, a blurred
one a ramp); root drift = mean distance from the wished root."""


def _show(value, form: str) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "—"
    if form == "percent":
        return f"{100 * value:.1f}%"
    if form == "cm":
        return f"{100 * value:.1f}"
    if form == "cm2":
        return f"{100 * value:.2f}"
    return form.format(value)


def table(rows: list[tuple[str, dict]], columns, blank: set = frozenset()) -> list[str]:
    """Markdown table lines: one row per (name, results); keys in `blank` show a dash for rows
    named "Ground truth"."""
    lines = ["| Method | " + " | ".join(header for header, _, _ in columns) + " |",
             "|---|" + "---|" * len(columns)]
    for name, result in rows:
        cells = ["—" if name == "Ground truth" and key in blank else _show(result.get(key), form)
                 for _, key, form in columns]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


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
    rows = [("Ground truth", results["ground_truth"]), *methods]
    conditions = results["conditions"]
    skills = [skill for skill in SKILLS if conditions["per_skill"].get(skill)]

    def per_skill_table(key, form, named_results):
        lines = ["| Method | " + " | ".join(skills) + " |", "|---|" + "---|" * len(skills)]
        return lines + [f"| {name} | " + " | ".join(_show(result.get(key, {}).get(skill), form) for skill in skills)
                        + " |" for name, result in named_results]
    runtime = ["| Steps | FID | ms p50 | ms p99 |", "|---|---|---|---|"]
    runtime += [f"| {row['steps']} | {row['fid']:.3f} | {row['p50_ms']:.1f} | {row['p99_ms']:.1f} |"
                for row in results["runtime"]]
    return [
        "## Protocol 1: true trajectories of the test players (the paper's)", "",
        f"{conditions['count']} segments of {conditions['frames']} frames ({conditions['given_frames']} given, then "
        f"{conditions['generations']} generations of which {conditions['frames_per_generation']} frames are played); "
        "every method is given the skill and the waypoints of the true trajectory. "
        f"SMGDiff's skill guidance: {results.get('skill_guidance', 'not recorded')}. "
        f"{results['wall_seconds'] / 60:.1f} min.", "",
        *table(rows, MAIN_COLUMNS, NOT_FOR_TRUTH), "",
        "Contacts and ground:", "", *table(rows, CONTACT_COLUMNS, NOT_FOR_TRUTH), "",
        "FID per skill:", "", *per_skill_table("fid_per_skill", "{:.3f}", methods), "",
        "Skill accuracy per skill (does each skill look like itself to the evaluator):", "",
        *per_skill_table("skill_accuracy_per_skill", "percent", rows), "",
        "Foot slide per skill:", "", *per_skill_table("foot_slide_per_skill", "{:.3f}", rows), "",
        "Denoising steps (SMGDiff with CGM):", "", *runtime, ""]


def recorded_section(results: dict) -> list[str]:
    rows = list(results["methods"].items())
    columns = [column for column in MAIN_COLUMNS if column[1] != "latency_p50_ms"]
    return ["## Protocol 2: recorded input streams", "", results["note"], "", *table(rows, columns), "",
            "Contacts and ground:", "", *table(rows, CONTACT_COLUMNS), ""]


def markdown(report: dict) -> str:
    settings, info, evaluator = report["settings"], report["machine"], report["evaluator"]
    lines = [
        "# SMGDiff-RT evaluation", "",
        f"Model `{settings['model']}`, evaluator `{settings['evaluator']}` (test-player accuracy "
        f"{_show(evaluator.get('test_accuracy'), 'percent')}), data `{settings['data']}`, {settings['split']} players, "
        f"seed {settings['seed']}; commit {info['commit']}; {info['cpu']}; {info['threads']} torch thread(s), "
        f"torch {info['torch']}; {report['wall_seconds'] / 60:.1f} min in all.", ""]
    if "true_trajectories" in report:
        lines += true_trajectory_section(report["true_trajectories"])
    if "recorded_inputs" in report:
        lines += recorded_section(report["recorded_inputs"])
    return "\n".join(lines + [DEFINITIONS, ""])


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
