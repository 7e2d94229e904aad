"""Offline sampling (rollout, `smgdiff sample`), the compiled path and `smgdiff bench model`, on
tiny random models with statistics from a tiny built-in dataset."""
from pathlib import Path

import pytest
import torch
from torch._dynamo.utils import counters as dynamo_counters
from PIL import Image

from smgdiff.cli import main
from smgdiff.eval import metrics
from smgdiff.eval.features import Evaluator
from smgdiff.eval.harness import Conditions, embed_windows
from smgdiff.eval.reading import read_clip
from smgdiff.motion.window import ANCHOR_FRAME, FUTURE, PAST
from smgdiff.models.diffusion import ALLOWED_STEPS
from smgdiff.models.motion import MotionCondition
from smgdiff.models.checkpoint import load_checkpoint, save_checkpoint
from smgdiff.models.pipeline import MOTION_FILE, TRAJECTORY_FILE, Pipeline, SkillGuidance
from smgdiff.training.ship import ship
from smgdiff.models.rollout import rollout
from smgdiff.motion.canonical import to_canonical
from smgdiff.motion.features import decode_features, encode_clip
from smgdiff.motion.trajectory import to_canonical_trajectory, trajectory_from_features
from smgdiff.render.figure import PANEL_HEIGHT, PANEL_WIDTH, TITLE_HEIGHT
from smgdiff.skeleton import Skeleton
from smgdiff.skills import SKILL_INDEX, SKILLS

TEST_CLIP = "synth_000001_trick"   # 195 frames, a test player's (p02) in the seed-1 set
SEAM = 2


def clip_inputs(clip):
    features = encode_clip(clip)[None]
    return features, trajectory_from_features(features), torch.tensor([SKILL_INDEX[clip.skill]])


class TruthPipeline:
    """Stands in for a model that generates the clip's true future: then a correct rollout gives
    back the clip itself. It also checks that each call gets the true canonical trajectory."""

    def __init__(self, features, keep, check=True):
        self.features, self.keep, self.calls, self.check = features, keep, 0, check

    def future_motion(self, skill, past, future_trajectory, generator=None):
        length = PAST + self.calls * self.keep
        self.calls += 1
        window, anchor = to_canonical(self.features[:, length - PAST:length + FUTURE], ANCHOR_FRAME)
        true_future = to_canonical_trajectory(trajectory_from_features(self.features[:, length:length + FUTURE]), anchor)
        if self.check:
            torch.testing.assert_close(past, window[:, :PAST], atol=1e-4, rtol=0)
            torch.testing.assert_close(future_trajectory, true_future, atol=1e-4, rtol=0)
        return window[:, PAST:]


def test_rollout_of_the_true_future_gives_back_the_clip(tiny_clips):
    """The rollout's windows and frames, on the model's own ball rows: the played ball rolls at
    the mid-range deceleration, not at the clip's own (tests/test_played_ball.py plays the data)."""
    features, trajectory, skill = clip_inputs(tiny_clips[TEST_CLIP])
    generated = rollout(TruthPipeline(features, keep=15), features[:, :PAST], trajectory, skill, frames=100,
                        played_ball=False)
    assert generated.shape == (1, 100, 160)
    torch.testing.assert_close(generated, features[:, :100], atol=1e-3, rtol=0)


@pytest.mark.parametrize("use_tgm", [False, True])
def test_rollout_continues_from_the_clip_start(tiny_model_dir, tiny_clips, use_tgm):
    features, trajectory, skill = clip_inputs(tiny_clips[TEST_CLIP])
    pipeline = Pipeline.load(tiny_model_dir)

    def sample(seed):
        generator = torch.Generator().manual_seed(seed)
        return rollout(pipeline, features[:, :PAST], trajectory, skill, frames=41, keep=10,
                       generator=generator, use_tgm=use_tgm)

    generated = sample(0)
    assert generated.shape == (1, 41, 160) and torch.isfinite(generated).all()
    assert torch.equal(generated[:, :PAST], features[:, :PAST])
    assert torch.equal(sample(0), generated) and not torch.equal(sample(1), generated)


def test_sample_writes_a_gif_with_generated_and_truth_side_by_side(tiny_model_dir, tiny_data, tmp_path):
    out = tmp_path / "sample.gif"
    assert main(["sample", "--model", str(tiny_model_dir), "--data", str(tiny_data), "--clip", TEST_CLIP,
                 "--out", str(out), "--frames", "24", "--keep", "7", "--steps", "4", "--seed", "3"]) == 0
    with Image.open(out) as gif:
        assert gif.format == "GIF" and gif.n_frames == 24
        assert gif.size == (2 * PANEL_WIDTH + SEAM, TITLE_HEIGHT + PANEL_HEIGHT)
        played = [frame.copy() for frame in _frames(gif, 12, 24)]
    # --model-ball draws the model's own ball rows: another ball below the title (which says so)
    assert main(["sample", "--model", str(tiny_model_dir), "--data", str(tiny_data), "--clip", TEST_CLIP,
                 "--out", str(out), "--frames", "24", "--keep", "7", "--steps", "4", "--seed", "3", "--model-ball"]) == 0
    with Image.open(out) as gif:
        assert any(a.tobytes() != b.tobytes() for a, b in zip(played, _frames(gif, 12, 24)))


def _frames(gif, first, last):
    """Frames first..last-1 without their title bar."""
    for index in range(first, last):
        gif.seek(index)
        frame = gif.convert("RGB")
        yield frame.crop((0, TITLE_HEIGHT, frame.width, frame.height))


def test_sample_names_test_player_clips_when_the_clip_is_unknown(tiny_model_dir, tiny_data, tmp_path, capsys):
    assert main(["sample", "--model", str(tiny_model_dir), "--data", str(tiny_data), "--clip", "no_such_clip",
                 "--out", str(tmp_path / "x.gif")]) == 2
    error = capsys.readouterr().err
    assert "no_such_clip" in error and TEST_CLIP in error and "Traceback" not in error
    assert "synth_000000_dribble" not in error  # a training player's clip


def test_compiled_path_equals_eager(tiny_payloads):
    """Same seeds, same outputs within float rounding, with classifier-free guidance on (both
    condition encodings) and at two batch sizes; a later batch padded to a compiled size
    compiles nothing."""
    eager, fast = (Pipeline(*tiny_payloads, guidance_weight=2.0, execution=path) for path in ("eager", "compile"))
    for batch in (1, 3):
        skill = torch.arange(batch)
        waypoints, past_trajectory = torch.randn(batch, 3, 4), torch.randn(batch, PAST, 4)
        past = eager.feature_stats.denormalise(torch.randn(batch, PAST, 160))
        outputs = []
        for pipeline in (eager, fast):
            generator = torch.Generator().manual_seed(batch)
            with torch.inference_mode():
                trajectory = pipeline.future_trajectory(skill, waypoints, past_trajectory, generator)
                outputs.append((trajectory, pipeline.future_motion(skill, past, trajectory, generator)))
        for expected, actual in zip(*outputs):
            torch.testing.assert_close(actual, expected, atol=1e-5, rtol=1e-5)
    # Batch 3 was padded to 4: a batch of 4 finds every function compiled, and compiles nothing.
    # (Its inputs are made in inference mode, as the padded ones were: torch guards on that too.
    # The server's calls all run under no_grad, its warm-up's too.)
    compiled_before = dict(dynamo_counters["frames"])
    with torch.inference_mode():
        skill = torch.arange(4) % 6
        trajectory = fast.future_trajectory(skill, torch.randn(4, 3, 4), torch.randn(4, PAST, 4))
        fast.future_motion(skill, fast.feature_stats.denormalise(torch.randn(4, PAST, 160)), trajectory)
    assert dict(dynamo_counters["frames"]) == compiled_before


def test_compiled_denoiser_gives_eager_gradients(tiny_payloads):
    """Contact guidance through the denoiser (wrt="x_t") differentiates the compiled pipeline's
    step: the condition encoded by the compiled function, the step with gradients on run by the
    plain module (compiled graphs are frozen for inference)."""
    eager, fast = (Pipeline(*tiny_payloads, execution=path) for path in ("eager", "compile"))
    condition = MotionCondition.of(torch.tensor([2]), torch.randn(1, PAST, 160), torch.randn(1, FUTURE, 4))
    x_t, t = torch.randn(1, FUTURE, 160), torch.tensor([1])
    gradients = []
    for pipeline in (eager, fast):
        with torch.no_grad():
            encoded = pipeline.network_denoiser.encode(condition)
        x = x_t.clone().requires_grad_(True)
        pipeline.step_denoiser(x, t, encoded).square().sum().backward()
        gradients.append(x.grad)
    torch.testing.assert_close(gradients[1], gradients[0], atol=1e-5, rtol=1e-5)


def test_bench_model_prints_every_row(tiny_model_dir, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    threads = torch.get_num_threads()
    try:
        assert main(["bench", "model", "--model", str(tiny_model_dir), "--repeats", "2", "--warmup", "0",
                     "--threads", "1", "--path", "eager"]) == 0
    finally:
        torch.set_num_threads(threads)
    lines = capsys.readouterr().out.splitlines()
    rows = {}
    for line in lines:
        fields = line.split()
        if len(fields) == 7 and fields[0] in ("fast", "paper") and fields[2].isdigit():
            rows.setdefault((fields[0], fields[1], int(fields[2]), int(fields[3])), []).append(fields[4:])
    expected = {("fast", "eager", 8, 1), ("paper", "eager", 8, 1)}
    expected |= {("fast", "eager", steps, 1) for steps in ALLOWED_STEPS}
    expected |= {("fast", "eager", 8, batch) for batch in (1, 8, 32)}
    assert set(rows) == expected
    assert all(float(p50) <= float(p99) for measured in rows.values() for p50, p99, _ in measured)
    cleanup_rows = [line.split() for line in lines if line.startswith("clean ")]
    assert [int(fields[3]) for fields in cleanup_rows] == [1, 8, 32]
    assert all(0 < float(fields[4]) <= float(fields[5]) for fields in cleanup_rows)
    assert any(line.startswith("ratio paper/fast, eager: p50 ") for line in lines)
    assert any(line.startswith("budget: fast, eager, 8 steps, batch 1: p99 ") for line in lines)
    assert any(line.startswith("machine ") for line in lines) and any("1 threads" in line for line in lines)
    assert any(str(tiny_model_dir) in line for line in lines if line.startswith("fast "))
    assert "skill guidance off for both" in lines
    assert not any(line.startswith("fast-u ") for line in lines)
    threads = torch.get_num_threads()
    try:
        assert main(["bench", "model", "--model", str(tiny_model_dir), "--repeats", "1", "--warmup", "0",
                     "--threads", "1", "--path", "eager", "--skill-guidance", "1.5"]) == 0
        assert "skill guidance 1.5 on every skill, every step for both (one stacked pass of twice the batch on " \
               "each guided step)" in capsys.readouterr().out.splitlines()
        assert main(["bench", "model", "--model", str(tiny_model_dir), "--repeats", "1", "--warmup", "0",
                     "--threads", "1", "--path", "eager", "--skill-guidance", "2", "--skill-guidance-skills",
                     "shoot", "--skill-guidance-share", "0.25"]) == 0
    finally:
        torch.set_num_threads(threads)
    lines = capsys.readouterr().out.splitlines()
    assert any(line.startswith("skill guidance 2 on shoot, the first 2 of 8 steps for both") for line in lines)
    # batch 1 times the guided skill (the costliest case); fast-u a skill without guidance
    assert any(line.startswith("skills ") and "so batch 1 is shoot; fast-u rows: batch 1 of dribble" in line
               for line in lines)
    assert [line.split()[:4] for line in lines if line.startswith("fast-u ")] == [["fast-u", "eager", "8", "1"]]


def test_cleanup_leaves_motion_that_needs_none_nearly_alone(tiny_clips):
    """The true future through the motion cleanup: the seams are continuous and the data's planted
    toes stay planted, so the clip comes back close (the pose smoothing rounds off a fast foot;
    the ball smoothing and the pinned toe height change a little more)."""
    from smgdiff.motion.cleanup import CleanupConfig
    from smgdiff.motion.features import decode_features
    clip = tiny_clips[TEST_CLIP]
    features, trajectory, skill = clip_inputs(clip)
    generated = rollout(TruthPipeline(features, keep=15, check=False), features[:, :PAST], trajectory, skill,
                        frames=100, cleanup=CleanupConfig(), skeleton=clip.skeleton)
    joints = decode_features(generated, clip.skeleton).joints
    truth = decode_features(features[:, :100], clip.skeleton).joints
    assert float((joints - truth).norm(dim=-1).mean()) < 0.02
    assert float((joints - truth).norm(dim=-1).max()) < 0.15
    raw = rollout(TruthPipeline(features, keep=15, check=False), features[:, :PAST], trajectory, skill, frames=100,
                  cleanup=CleanupConfig(pose_sigma=0.0, skill_pose_sigma=()), skeleton=clip.skeleton)
    unsmoothed = (decode_features(raw, clip.skeleton).joints - truth).norm(dim=-1)
    assert float(unsmoothed.mean()) < 0.002 and float(unsmoothed.max()) < 0.05


def test_sample_by_skill_takes_a_test_players_clip_of_that_skill(tiny_model_dir, tiny_data, tmp_path, capsys):
    import json
    manifest = json.loads((tiny_data / "manifest.json").read_text())
    test_players = set(manifest["split"]["test"])
    assert main(["sample", "--model", str(tiny_model_dir), "--data", str(tiny_data), "--skill", "trick",
                 "--out", str(tmp_path / "trick.png"), "--frames", "16", "--steps", "2"]) == 0
    said = capsys.readouterr().out
    name = said.split("sampling ")[1].split(" ")[0]
    entry = next(entry for entry in manifest["clips"] if entry["name"] == name)
    assert entry["skill"] == "trick" and entry["player"] in test_players
    assert (tmp_path / "trick.png").stat().st_size > 0


def test_the_tgm_trajectory_is_smoothed_on_from_the_past(tiny_payloads, tiny_clips):
    """Pipeline.future_trajectory smooths the TGM's samples together with the past: less
    frame-to-frame acceleration, and a start nearer where the past ends."""
    from smgdiff.motion.trajectory import waypoints_from_trajectory
    trajectory_payload, motion_payload = tiny_payloads
    features, trajectory, skill = clip_inputs(tiny_clips[TEST_CLIP])
    past, anchor = to_canonical(features[:, :PAST], ANCHOR_FRAME)
    past_trajectory = trajectory_from_features(past)
    true = to_canonical_trajectory(trajectory[:, PAST:PAST + FUTURE], anchor)

    def future(smoothing):
        pipeline = Pipeline(trajectory_payload, motion_payload, trajectory_smoothing=smoothing)
        return pipeline.future_trajectory(skill, waypoints_from_trajectory(true), past_trajectory,
                                          torch.Generator().manual_seed(0))

    def acceleration(path):
        return float((path[:, 2:, :2] - 2 * path[:, 1:-1, :2] + path[:, :-2, :2]).norm(dim=-1).mean())
    raw, smooth = future(0.0), future(3.0)
    assert acceleration(smooth) < 0.5 * acceleration(raw)
    start = past_trajectory[:, -1, :2]
    assert float((smooth[:, 0, :2] - start).norm()) < float((raw[:, 0, :2] - start).norm())
    assert torch.allclose(smooth[..., 2:].norm(dim=-1), torch.ones(1, FUTURE), atol=1e-5)
    with pytest.raises(ValueError, match="trajectory_smoothing"):
        Pipeline(trajectory_payload, motion_payload, trajectory_smoothing=-1.0)


def test_a_shipped_skill_guidance_weight_is_what_the_pipeline_samples_with(tiny_model_dir, tmp_path, capsys):
    assert main(["models", "ship", str(tiny_model_dir), str(tmp_path), "--skill-guidance", "2"]) == 0
    payload = load_checkpoint(tmp_path / MOTION_FILE, "motion")
    assert "model" not in payload and payload["config"]["skill_guidance"] == 2.0
    assert "skill_guidance=2.0" in (tmp_path / "MODEL_CARD.md").read_text()
    shipped, unguided = Pipeline.load(tmp_path), Pipeline.load(tmp_path, skill_guidance=SkillGuidance(weight=1.0))
    assert shipped.skill_guidance == 2.0 and unguided.skill_guidance == 1.0
    skill, past, trajectory = torch.tensor([2, 1]), torch.randn(2, PAST, 160), torch.randn(2, FUTURE, 4)

    def sample(pipeline):
        return pipeline.future_motion(skill, past, trajectory, torch.Generator().manual_seed(0))
    assert torch.equal(sample(unguided), sample(Pipeline.load(tiny_model_dir)))
    assert not torch.allclose(sample(shipped), sample(unguided))
    for option, value, message in (("--skill-guidance", "-1", "--skill-guidance: skill guidance weight must be >= 0"),
                                   ("--skill-guidance-skills", "shoot,header",
                                    "unknown skill(s) header for skill guidance; skills are dribble, trick, shoot"),
                                   ("--skill-guidance-share", "0", "share must be in (0, 1] of the steps, got 0")):
        with pytest.raises(SystemExit) as exit:
            main(["models", "ship", str(tiny_model_dir), str(tmp_path / "bad"), option, value])
        assert exit.value.code == 2 and message in capsys.readouterr().err
    with pytest.raises(ValueError, match="share must be in"):
        ship(tiny_model_dir, tmp_path / "bad", skill_guidance=SkillGuidance(share=1.5))
    assert not (tmp_path / "bad").exists()


def test_shipped_skill_guidance_on_some_skills_and_steps_is_kept_and_can_be_overridden(tiny_model_dir, tmp_path):
    assert main(["models", "ship", str(tiny_model_dir), str(tmp_path), "--skill-guidance", "2",
                 "--skill-guidance-skills", "shoot,trick", "--skill-guidance-share", "0.25"]) == 0
    config = load_checkpoint(tmp_path / MOTION_FILE, "motion")["config"]
    assert (config["skill_guidance"], tuple(config["skill_guidance_skills"]), config["skill_guidance_share"]) == \
        (2.0, ("shoot", "trick"), 0.25)
    shipped = Pipeline.load(tmp_path)
    assert shipped.describe_skill_guidance() == "2 on shoot, trick, the first 2 of 8 steps"
    assert shipped.skill_guided.tolist() == [False, True, True, False, False, False]
    everywhere = Pipeline.load(tmp_path, skill_guidance=SkillGuidance(skills=(), share=1.0))
    assert everywhere.describe_skill_guidance() == "2 on every skill, every step"
    assert Pipeline.load(tiny_model_dir).describe_skill_guidance() == "off"
    # Another model told to sample as this one does (the bench's paper model) guides alike.
    alike = Pipeline.load(tiny_model_dir, skill_guidance=everywhere.skill_guidance_settings())
    assert alike.describe_skill_guidance() == "2 on every skill, every step"
    assert alike.skill_guided.tolist() == [True] * 6


SHIPPED_EVALUATOR = Path(__file__).resolve().parents[1] / "models" / "eval"


def test_a_clip_reads_as_the_evaluation_counts_its_windows(tiny_clips):
    clip = tiny_clips[TEST_CLIP]
    evaluator = Evaluator.load(SHIPPED_EVALUATOR)
    features = encode_clip(clip)[:130]
    reading = read_clip(evaluator, features, clip.skeleton)
    skill = torch.tensor([SKILL_INDEX[clip.skill]])
    conditions = Conditions(features[None], skill, Skeleton(clip.skeleton.offsets[None]), [clip.name], [0])
    windows = embed_windows(evaluator, features[None], conditions)
    assert reading.windows == len(windows.skill) == 5          # frames 10, 25, .., 70: 60-frame windows
    assert reading.share(clip.skill) == pytest.approx(metrics.skill_accuracy(windows.logits, windows.skill))
    assert sum(reading.shares.values()) == pytest.approx(1.0)
    predicted = windows.logits.argmax(-1)
    for index, name in enumerate(SKILLS):
        assert reading.share(name) == pytest.approx(float((predicted == index).float().mean()))
    decoded = decode_features(features[None, PAST:], clip.skeleton)
    assert reading.foot_on_ball == pytest.approx(metrics.ball_touch_share(decoded.joints, decoded.ball, decoded.ball_known))
    with pytest.raises(ValueError, match="no 60-frame window"):
        read_clip(evaluator, features[:60], clip.skeleton)


def test_sample_prints_how_the_evaluator_reads_the_sample_and_the_truth(tiny_model_dir, tiny_data, tmp_path, capsys):
    command = ["sample", "--model", str(tiny_model_dir), "--data", str(tiny_data), "--clip", TEST_CLIP,
               "--out", str(tmp_path / "s.png"), "--steps", "2", "--keep", "45"]
    assert main(command + ["--frames", "100", "--evaluator", str(SHIPPED_EVALUATOR)]) == 0
    said = capsys.readouterr().out
    assert "reading of frames 10-99 (3 windows of 60 frames)" in said
    table = said.split("windows of 60 frames):\n")[1].splitlines()
    assert "read as trick" in table[0] and table[1].startswith("generated") and table[2].startswith("ground truth")
    assert main(command + ["--frames", "100", "--evaluator", str(SHIPPED_EVALUATOR), "--no-reading"]) == 0
    assert "reading" not in capsys.readouterr().out
    assert main(command + ["--frames", "40", "--evaluator", str(SHIPPED_EVALUATOR)]) == 0
    assert "nothing to read (ask for more --frames)" in capsys.readouterr().out
    assert main(command + ["--frames", "100", "--evaluator", str(tmp_path / "none")]) == 2
    error = capsys.readouterr().err
    assert "no evaluator at" in error and "Traceback" not in error


def test_bench_train_times_a_step_of_each_stage(tiny_data, capsys):
    threads = torch.get_num_threads()
    try:
        assert main(["bench", "train", "--data", str(tiny_data), "--config", "tiny", "--batch-size", "8",
                     "--steps", "2", "--warmup", "0", "--threads", "1"]) == 0
    finally:
        torch.set_num_threads(threads)
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("smgdiff bench train: ") and "1 torch thread(s), batch 8, 2 timed steps" in lines[0]
    rows = {line.split()[0]: line.split() for line in lines[2:]}
    assert set(rows) == {"trajectory", "motion"}
    for fields in rows.values():
        # stage config batch cut-p50 / cut-p99 ms step-p50 / step-p99 ms total ms minutes
        assert fields[1] == "tiny" and fields[2] == "8"
        cut, step, total = (float(fields[3]), float(fields[5])), (float(fields[7]), float(fields[9])), float(fields[11])
        assert 0 < cut[0] <= cut[1] and 0 < step[0] <= step[1]
        assert total == pytest.approx(cut[0] + step[0], abs=1) and float(fields[13]) == pytest.approx(total / 60, abs=0.1)
    assert main(["bench", "train", "--data", str(tiny_data), "--config", "default"]) == 2
    assert "no motion config 'default'" in capsys.readouterr().err
    assert main(["bench", "train", "--data", str(tiny_data), "--steps", "0"]) == 2
    assert "--steps must be at least 1" in capsys.readouterr().err


def test_a_card_notes_file_goes_into_the_card_and_a_bad_one_writes_nothing(tiny_model_dir, tmp_path, capsys):
    notes = tmp_path / "NOTES.md"
    notes.write_text("## Speed and the choice of default\n\nfast: 21.8 ms p50 (measured on step 1000)\n\n"
                     "## Evaluation\n\nFID 0.89\n")
    target = tmp_path / "demo"
    assert main(["models", "ship", str(tiny_model_dir), str(target), "--notes-file", str(notes)]) == 0
    card = (target / "MODEL_CARD.md").read_text()
    # The notes sit between the models' generated sections and the known limits, word for word.
    motion, speed, evaluation, limits = (card.index(h) for h in ("## Motion denoiser", "## Speed and the choice",
                                                                  "## Evaluation", "## Known limits"))
    assert motion < speed < evaluation < limits and "fast: 21.8 ms p50 (measured on step 1000)" in card
    assert f"written by hand in `{notes}`" in card
    assert card.count("## Speed and the choice of default") == 1 and "Run `smgdiff bench model`" not in card
    # Without notes the card says where speed figures come from.
    assert main(["models", "ship", str(tiny_model_dir), str(tmp_path / "plain")]) == 0
    assert "Run `smgdiff bench model` for this machine's figures." in (tmp_path / "plain" / "MODEL_CARD.md").read_text()
    before = {path.name: path.read_bytes() for path in target.iterdir()}
    headless = tmp_path / "headless.md"
    headless.write_text("fast is faster\n")
    empty = tmp_path / "empty.md"
    empty.write_text("\n \n")
    for args, message in (([str(tmp_path / "missing.md")], "cannot read the card notes"),
                          ([str(empty)], "are empty"), ([str(headless)], "must start with a '## ' section heading")):
        assert main(["models", "ship", str(tiny_model_dir), str(target), "--notes-file", *args]) == 2
        assert message in capsys.readouterr().err
    assert main(["models", "ship", str(tiny_model_dir), str(target), "--notes-file", str(notes), "--notes", "x"]) == 2
    assert "not both" in capsys.readouterr().err
    # A motion file that is not a checkpoint leaves the shipped pair and card as they were.
    broken = tmp_path / "broken"
    broken.mkdir()
    other = load_checkpoint(tiny_model_dir / TRAJECTORY_FILE, "trajectory")
    other["meta"] = {**other.get("meta", {}), "seed": 99}   # a trajectory file that differs from the shipped one
    save_checkpoint(broken / TRAJECTORY_FILE, other)
    (broken / MOTION_FILE).write_bytes(b"not a checkpoint")
    assert main(["models", "ship", str(broken), str(target), "--notes-file", str(notes)]) == 2
    capsys.readouterr()
    assert {path.name: path.read_bytes() for path in target.iterdir()} == before
