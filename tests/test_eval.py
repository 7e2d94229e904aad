"""Evaluation: each metric on constructed motion with a known answer, the evaluator, the planners,
motion matching, and `smgdiff eval` end to end on the tiny dataset with tiny random models."""
import json
import math

import pytest
import torch

from smgdiff.cli import main
from smgdiff.data.windows import WindowDataset
from smgdiff.motion.window import PAST
from smgdiff.eval import fid as fid_metric
from smgdiff.eval import metrics
from smgdiff.motion import contact
from smgdiff.eval.features import EVALUATOR_FILE, Evaluator, evaluator_input
from smgdiff.eval.harness import run_method, segment_conditions
from smgdiff.eval.methods import KEEP, camdm_trajectory, comparison_methods, polyline_trajectory
from smgdiff.motion.physics import GRAVITY
from smgdiff.eval.motion_matching import MotionDatabase, MotionMatching, inertialize
from smgdiff.models.pipeline import Pipeline, SkillGuidance
from smgdiff.motion.canonical import Anchor, to_world
from smgdiff.motion.clip import BALL_RADIUS, FPS
from smgdiff.motion.features import decode_features, encode_clip
from smgdiff.motion.trajectory import trajectory_from_features, waypoints_from_trajectory
from smgdiff.server.protocol import Control
from smgdiff.server.recording import Event, Header, Recording, write_recording
from smgdiff.skeleton import FOOT_JOINTS, NUM_JOINTS, Skeleton

TRAIN_PLAYERS = ("p00", "p01")   # the tiny set's split (conftest.tiny_data): p02 is its test player


pytestmark = pytest.mark.usefixtures("one_thread")


def still_body(frames: int) -> torch.Tensor:
    """[1, frames, 24, 3] joints standing at the origin, every joint 1 m up."""
    return torch.zeros(1, frames, NUM_JOINTS, 3) + torch.tensor([0.0, 1.0, 0.0])


def test_a_toe_dragged_at_half_the_root_speed_slides_one_half():
    joints = still_body(31)
    frame = torch.arange(31.0)
    joints[0, :, :, 0] = 0.05 * frame[:, None]                    # everything travels 5 cm a frame
    toes = list(contact.TOE_JOINTS)
    joints[0, :, toes[0], 0] = 0.025 * frame                     # the left toe drags on the ground
    joints[0, :, toes[0], 1] = 0.02
    assert contact.foot_slide(joints) == pytest.approx(0.5, rel=1e-5)
    joints[0, :, toes[0], 1] = 0.2                                # lifted: swinging is not sliding
    assert contact.foot_slide(joints) == 0.0
    assert math.isnan(contact.foot_slide(still_body(5)))          # no root motion to compare with


def test_camdm_foot_slide_grounds_each_clip_and_averages_clips():
    """CAMDM's definition worked by hand on three clips of 11 frames.
    Clip 0: the body travels 4 cm a frame; the left toe is 30 cm up on frames 0-5 (the lowest toe
    height: after grounding that is the ground) and drags 1 cm a frame from 0 to 5, then lifts
    5 cm and stays; the right toe stays at 30 cm, still. Contact toe-frames: left 0-5, right all
    11 = 17; slides 5 x 1 cm; the root moves 4 cm a frame.
    Clip 1: the left toe rises 5 cm a frame from 30 cm: only its frame 0 is in contact, and it
    moves 4 cm with the body to frame 1; the right toe is far up.
    Clip 2: the root is still (the divisor is 1); the left toe slides 2 mm a frame on the ground
    on all 11 frames (the last has no step)."""
    joints = still_body(11).repeat(3, 1, 1, 1)
    frame = torch.arange(11.0)
    left, right = contact.TOE_JOINTS
    joints[0, :, :, 0] = 0.04 * frame[:, None]
    joints[0, :, left, 1] = torch.where(frame <= 5, 0.3, 0.35)
    joints[0, :, left, 0] = 0.01 * frame.clamp(max=5)
    joints[0, :, right] = torch.tensor([0.0, 0.3, 0.0])
    joints[1, :, :, 0] = 0.04 * frame[:, None]
    joints[1, :, left, 1] = 0.3 + 0.05 * frame
    joints[1, :, right, 1] = 0.5
    joints[2, :, left, 1] = 0.0
    joints[2, :, left, 0] = 0.002 * frame
    expected = torch.tensor([(5 * 0.01 / 17) / 0.04, (0.04 / 1) / 0.04, (10 * 0.002 / 11) / 1.0], dtype=torch.float64)
    per_clip = metrics.camdm_foot_slide_per_clip(joints)
    torch.testing.assert_close(per_clip, expected, rtol=1e-5, atol=1e-7)
    assert metrics.camdm_foot_slide(joints) == pytest.approx(float(expected.mean()), rel=1e-5)
    assert metrics.camdm_foot_slide_per_clip(still_body(4)).tolist() == [0.0]   # still feet: no slide


def test_identical_feature_sets_have_no_fid_and_a_shift_costs_its_square():
    generator = torch.Generator().manual_seed(0)
    features = torch.randn(400, 8, generator=generator)
    assert abs(fid_metric.fid(features, features)) < 1e-9
    shift = torch.tensor([2.0, 0, 0, 0, 0, 0, 0, 0])
    assert fid_metric.fid(features + shift, features) == pytest.approx(4.0 / 8, rel=1e-6)
    # fewer samples than dimensions: still defined, still 0 for the same set
    assert abs(fid_metric.fid(features[:5], features[:5])) < 1e-6
    skills = torch.arange(400) % 2
    per_skill = fid_metric.fid_per_skill(features + shift, skills, features, skills)
    assert set(per_skill) == {0, 1} and all(value == pytest.approx(0.5, rel=1e-6) for value in per_skill.values())


def test_constant_acceleration_is_measured_in_metres_per_second_squared():
    joints = still_body(20)
    seconds = torch.arange(20.0) / FPS
    joints[0, :, :, 2] = 0.5 * 3.0 * seconds[:, None] ** 2
    assert metrics.acceleration(joints) == pytest.approx(3.0, rel=1e-4)


def heading_path(heading_degrees, frames: int = 30, speed: float = 0.05) -> torch.Tensor:
    """[1, frames, 4] walking straight along `heading_degrees`, facing that way."""
    heading = torch.full((frames,), math.radians(heading_degrees))
    distance = speed * torch.arange(frames)
    return torch.stack([distance * heading.sin(), distance * heading.cos(), heading.sin(), heading.cos()], -1)[None]


def test_a_rotated_copy_has_the_rotation_as_its_errors_and_angles_wrap():
    wished, turned = heading_path(10.0), heading_path(40.0)
    assert metrics.orientation_error(turned, wished) == pytest.approx(30.0, abs=1e-3)
    assert metrics.trajectory_error(turned, wished) == pytest.approx(30.0, abs=1e-3)
    # 179 and -179 degrees are 2 degrees apart, not 358; errors are absolute, so +-30 do not cancel
    assert metrics.orientation_error(heading_path(179.0), heading_path(-179.0)) == pytest.approx(2.0, abs=1e-3)
    both_ways = torch.cat([heading_path(40.0), heading_path(-20.0)])
    assert metrics.orientation_error(both_ways, torch.cat([wished, wished])) == pytest.approx(30.0, abs=1e-3)
    assert metrics.root_position_error(wished, wished) == 0.0
    assert math.isnan(metrics.trajectory_error(wished, heading_path(0.0, speed=0.0)))  # no wished travel


def test_diversity_and_skill_accuracy():
    features = torch.randn(10, 4)
    assert metrics.diversity(features, features) == 0.0
    assert metrics.diversity(features, features + torch.tensor([0.0, 3.0, 0.0, 0.0])) == pytest.approx(3.0)
    logits = torch.eye(6)[[0, 1, 2, 2]]
    assert metrics.skill_accuracy(logits, torch.tensor([0, 1, 2, 3])) == 0.75


def test_ball_touch_share_counts_the_frames_the_ball_sits_on_a_foot():
    frames = 20
    joints = still_body(frames)
    ball = joints[:, :, FOOT_JOINTS[3]] + torch.tensor([0.0, 0.0, 0.12])   # 12 cm in front of a toe
    ball[0, ::2, 0] += 1.0                                                 # a metre aside on every other frame
    known = torch.ones(1, frames, dtype=torch.bool)
    assert metrics.ball_touch_share(joints, ball, known) == pytest.approx(0.5)
    on_the_foot = known.clone()
    on_the_foot[0, ::2] = False                                            # only the touching frames count
    assert metrics.ball_touch_share(joints, ball, on_the_foot) == 1.0
    assert math.isnan(metrics.ball_touch_share(joints, ball, torch.zeros_like(known)))


def test_contact_error_is_the_foot_to_ball_gap_at_the_kick_and_penetration_the_depth():
    frames = 20
    joints = still_body(frames)
    ball = torch.zeros(1, frames, 3) + torch.tensor([0.3, BALL_RADIUS, 0.0])
    ball[0, 10:, 2] = 0.2 * torch.arange(0.0, frames - 10)   # kicked at frame 10: 6 m/s from rest
    joints[0, :, FOOT_JOINTS[1]] = ball[0, 10] + torch.tensor([BALL_RADIUS + 0.04, 0.0, 0.0])
    known = torch.ones(1, frames, dtype=torch.bool)
    distance, events = contact.contact_error(joints, ball, known)
    assert events == 1 and distance == pytest.approx(0.04, abs=1e-5)
    assert contact.contact_error(joints, ball, torch.zeros_like(known))[1] == 0   # ball out of reach
    coming_into_reach = known.clone()
    coming_into_reach[0, :5] = False
    assert contact.contact_error(joints, ball, coming_into_reach)[1] == 1
    flight = torch.zeros(1, frames, 3)
    seconds = torch.arange(frames) / FPS
    flight[0, :, 1] = 1.0 + 4.0 * seconds - 0.5 * GRAVITY * seconds**2   # thrown up, falling freely
    assert not contact.contact_events(flight, known).any()
    assert metrics.foot_penetration(joints) == 0.0
    joints[0, ::2, FOOT_JOINTS[0], 1] = -0.02                 # sunk 2 cm on every other frame
    assert metrics.foot_penetration(joints) == pytest.approx(0.01, rel=1e-5)
    ball[..., 1] = BALL_RADIUS - 0.03
    assert metrics.ball_penetration(ball, known) == pytest.approx(0.03, rel=1e-5)


def test_ball_acceleration_and_strike_jump_measure_a_steady_ball_and_a_sharp_kick():
    frames = 20
    ball = torch.zeros(1, frames, 3)
    ball[0, :, 2] = 0.1 * torch.arange(frames)              # 3 m/s, steady
    known = torch.ones(1, frames, dtype=torch.bool)
    assert metrics.ball_acceleration(ball, known) == pytest.approx(0.0, abs=1e-3)
    ball[0, 10, 1] = 0.01                                     # one frame 1 cm up: 9 m/s^2 over 3 of 18 frames
    assert metrics.ball_acceleration(ball, known) == pytest.approx((9 + 18 + 9) / 18, rel=1e-3)
    known[0, 9:12] = False                                     # ... unknown there: not counted
    assert metrics.ball_acceleration(ball, known) == pytest.approx(0.0, abs=1e-3)
    assert math.isnan(metrics.ball_acceleration(ball, torch.zeros_like(known)))
    sharp, ramp = torch.zeros(2, frames, 3), torch.zeros(frames, 3)
    sharp[0, 12:, 0], sharp[1, 5:, 2] = 20.0, -10.0           # strikes from rest: 20 and 10 m/s in a frame
    ramp[10:, 0] = torch.linspace(4.0, 20.0, 5).repeat_interleave(2)[:10]   # 20 m/s over several frames
    assert metrics.strike_speed_jump(sharp) == pytest.approx(15.0)
    assert metrics.strike_speed_jump(ramp) == pytest.approx(4.0)
    assert math.isnan(metrics.strike_speed_jump(torch.zeros(0, frames, 3)))


def test_evaluator_input_does_not_depend_on_where_or_facing_which_way(tiny_clips):
    clip = tiny_clips["synth_000001_trick"]
    window = encode_clip(clip)[None, :60]
    moved = to_world(window, Anchor(torch.tensor([[3.0, 0.0, -7.0]]), torch.tensor([2.0])))
    torch.testing.assert_close(evaluator_input(moved, clip.skeleton), evaluator_input(window, clip.skeleton),
                               atol=1e-4, rtol=0)


@pytest.fixture(scope="module")
def evaluator_dir(tiny_data, tmp_path_factory):
    out = tmp_path_factory.mktemp("evaluator")
    assert main(["train", "evaluator", "--data", str(tiny_data), "--out", str(out), "--epochs", "2",
                 "--stride", "20"]) == 0
    return out


def test_trained_evaluator_ships_small_with_a_card_and_loads_back(evaluator_dir, tiny_clips):
    assert (evaluator_dir / EVALUATOR_FILE).stat().st_size < 2e6
    card = (evaluator_dir / "MODEL_CARD.md").read_text()
    assert "Accuracy on the held-out test players" in card and "Training time" in card
    evaluator = Evaluator.load(evaluator_dir)
    clip = tiny_clips["synth_000004_celebrate"]
    inputs = evaluator_input(encode_clip(clip)[None, :60], clip.skeleton)
    features, logits = evaluator.embed(inputs)
    assert features.shape == (1, evaluator.model.config.feature_dim) and logits.shape == (1, 6)
    assert 0 <= evaluator.meta["test"]["accuracy"] <= 1


def test_polyline_passes_through_the_waypoints_and_camdm_hands_over_from_the_body():
    waypoints = torch.tensor([[[0.0, 1.0, 0.0, 1.0], [1.0, 2.0, 1.0, 0.0], [1.0, 4.0, 0.0, 1.0]]])
    past = torch.zeros(1, PAST, 4)
    past[..., 3] = 1.0
    past[0, :, 1] = 0.05 * torch.arange(-PAST + 1.0, 1.0)     # walking +z at 5 cm a frame, now at 0
    line = polyline_trajectory(waypoints, past)
    torch.testing.assert_close(waypoints_from_trajectory(line), waypoints)
    torch.testing.assert_close(line[0, 5, :2], torch.tensor([0.0, 0.4]))   # frame 6 of 15 to the first
    camdm = camdm_trajectory(waypoints, past)
    torch.testing.assert_close(camdm[0, 0, :2], torch.tensor([0.0, 0.05]), atol=2e-3, rtol=0)  # keeps going
    torch.testing.assert_close(camdm[0, -1], waypoints[0, -1])                  # ends where the input points
    assert torch.allclose(camdm[..., 2:].norm(dim=-1), torch.ones(1, 45))


@pytest.fixture(scope="module")
def database(tiny_clips):
    return MotionDatabase([clip for clip in tiny_clips.values() if clip.player in TRAIN_PLAYERS])


def query(clip, start: int = 20):
    """(skill, canonical past, future trajectory) of a window of `clip`."""
    item = WindowDataset([clip], stride=1)[start]
    return item["skill"][None], item["features"][None, :PAST], item["future_trajectory"][None]


def test_motion_matching_finds_the_database_frame_it_is_shown_and_plays_on_from_it(database):
    entry = database.windows.windows.index((0, 40))
    window = database.window(torch.tensor([entry]))
    skill, past, future = database.skill[entry:entry + 1], window[:, :PAST], trajectory_from_features(window[:, PAST:])
    matcher = MotionMatching(database)
    assert matcher.search(skill, past, future).tolist() == [entry]
    # nothing to blend away: exactly the database's next 45 frames
    torch.testing.assert_close(matcher.future_motion(skill, past, future), window[:, PAST:], atol=1e-4, rtol=0)


def seam_and_rest(past: torch.Tensor, future: torch.Tensor) -> tuple[float, float]:
    """Largest joint acceleration (m/frame^2) across the seam between two pieces of motion, and
    the largest within either piece: a jump in pose shows as a spike at the seam."""
    def second_difference(features):
        joints = decode_features(features, Skeleton.default()).joints
        return (joints[2:] - 2 * joints[1:-1] + joints[:-2]).norm(dim=-1).amax(dim=-1)
    across = second_difference(torch.cat([past, future]))
    return float(across[PAST - 2:PAST].max()), max(float(second_difference(past).max()), float(second_difference(future).max()))


def test_motion_matching_transitions_without_jumps(database, tiny_clips):
    skill, past, future = query(tiny_clips["synth_000004_celebrate"])   # a test player's: not in the database
    matcher = MotionMatching(database)
    found = database.window(matcher.search(skill, past, future))
    # what it plays is the database's motion once the transition has decayed
    torch.testing.assert_close(matcher.future_motion(skill, past, future)[0, -1], found[0, -1], atol=1e-3, rtol=0)
    # a switch from a celebration to a shot's run-up
    shot = database.window(torch.tensor([database.windows.windows.index((1, 55))]))
    raw_seam, raw_rest = seam_and_rest(past[0], shot[0, PAST:])
    seam, rest = seam_and_rest(past[0], inertialize(past, shot[:, PAST - 2:])[0])
    assert raw_seam > 1.2 * raw_rest        # switching pose outright jumps
    assert seam < min(rest, 0.25 * raw_seam)  # inertialized, the seam is smoother than the motion itself
    no_blend = inertialize(past, shot[:, PAST - 2:], halflife=1e-4)
    torch.testing.assert_close(no_blend, shot[:, PAST:], atol=1e-4, rtol=0)


def test_a_condition_gets_the_same_motion_in_any_batch(tiny_model_dir, tiny_clips, database):
    test_clips = [clip for clip in tiny_clips.values() if clip.player not in TRAIN_PLAYERS]
    conditions = segment_conditions(test_clips, frames=PAST + 2 * KEEP)
    smgdiff = comparison_methods(Pipeline.load(tiny_model_dir), database)[0]
    together = run_method(smgdiff, conditions, 1, seed=5, batch=len(conditions)).samples[0]
    alone = run_method(smgdiff, conditions, 1, seed=5, batch=1).samples[0]
    # the same up to float rounding (a batch's matrix products round differently), which the
    # rollout carries along; another seed differs by far more
    torch.testing.assert_close(alone, together, atol=1e-2, rtol=1e-3)
    other_seed = run_method(smgdiff, conditions, 1, seed=6, batch=1).samples[0]
    assert (other_seed - alone).abs().amax() > 100 * (together - alone).abs().amax()


def test_the_skill_guidance_ablation_is_there_when_the_pipeline_guides_on_the_skill(tiny_model_dir, database):
    plain = comparison_methods(Pipeline.load(tiny_model_dir), database)
    assert "w/o skill guidance" not in [method.name for method in plain]
    guided = {method.name: method for method in comparison_methods(Pipeline.load(tiny_model_dir, skill_guidance=SkillGuidance(2.0)), database)}
    assert guided["SMGDiff"].model.skill_guidance == guided["SMGDiff"].model.sampler.skill_guidance == 2.0
    assert guided["w/o skill guidance"].model.sampler.skill_guidance == 1.0
    assert guided["w/o skill guidance"].model.denoiser is guided["SMGDiff"].model.denoiser


def test_the_contact_guidance_row_guides_the_other_set_of_skills(tiny_model_dir, database):
    from smgdiff.models.guidance import GuidanceConfig
    from smgdiff.skills import SKILLS
    methods = {method.name: method for method in comparison_methods(Pipeline.load(tiny_model_dir), database)}
    assert methods["SMGDiff"].model.contact_guidance == GuidanceConfig() and GuidanceConfig().skills == SKILLS[1:]
    assert methods["CGM on every skill"].model.contact_guidance == GuidanceConfig(skills=SKILLS)
    assert methods["CGM on every skill"].model.denoiser is methods["SMGDiff"].model.denoiser
    every = comparison_methods(Pipeline.load(tiny_model_dir), database, GuidanceConfig(skills=SKILLS))
    assert [m.model.contact_guidance for m in every if m.name == "CGM w/o dribbles"] == [GuidanceConfig()]
    assert "CGM on every skill" not in [method.name for method in every]


def test_the_true_trajectory_row_follows_the_truth_and_the_others_the_waypoints(tiny_model_dir, tiny_clips, database):
    """"on the true trajectory" is the rollout `smgdiff sample` makes (use_tgm off); SMGDiff's own
    row regenerates each trajectory from the waypoints with the TGM."""
    from smgdiff.models.rollout import rollout
    methods = {method.name: method for method in comparison_methods(Pipeline.load(tiny_model_dir), database)}
    truth = methods["on the true trajectory"]
    assert truth.true_trajectory and truth.model is methods["SMGDiff"].model
    assert not any(method.true_trajectory for name, method in methods.items() if name != "on the true trajectory")
    test_clips = [clip for clip in tiny_clips.values() if clip.player not in TRAIN_PLAYERS]
    c = segment_conditions(test_clips, frames=PAST + 2 * KEEP).part(slice(0, 1))

    def generate(method, seed=4):
        return method.generate(c.features[:, :PAST], c.trajectory, c.skill, c.frames,
                               torch.Generator().manual_seed(seed), c.skeleton, c.ball)[0]
    sampled = rollout(truth.model, c.features[:, :PAST], c.trajectory, c.skill, c.frames, KEEP,
                      torch.Generator().manual_seed(4), use_tgm=False, cleanup=truth.cleanup, skeleton=c.skeleton,
                      ball_start=c.ball)
    torch.testing.assert_close(generate(truth), sampled)
    assert (generate(methods["SMGDiff"]) - sampled).abs().amax() > 1e-3


def tiny_recording(path, frames: int = 75):
    controls = [Event((i + 1) / FPS, Control(seq=0, time=(i + 1) / FPS, direction=(0.0, 1.0), intensity=0.6,
                                             skill="dribble" if i < 40 else "trick")) for i in range(frames)]
    write_recording(path, Recording(Header(format="smgdiff-recording", version="1.0", name="tiny", seed=3), controls))


def test_eval_runs_end_to_end_and_writes_the_tables(tiny_model_dir, tiny_data, evaluator_dir, tmp_path, capsys):
    recordings = tmp_path / "recordings"
    tiny_recording(recordings / "tiny.jsonl")
    out = tmp_path / "reports"
    assert main(["eval", "--model", str(tiny_model_dir), "--data", str(tiny_data), "--evaluator", str(evaluator_dir),
                 "--subset", "2", "--out", str(out), "--recordings", str(recordings), "--skill-guidance", "2"]) == 0
    report = json.loads((out / "eval.json").read_text())
    true = report["true_trajectories"]
    assert true["conditions"]["count"] == 2 and set(true["conditions"]["per_skill"]) >= {"trick", "celebrate"}
    methods = ["SMGDiff", "w/o skill guidance", "CGM on every skill", "w/o cleanup", "w/o TGM", "w/o CGM",
               "CM (SMGDiff denoiser)", "Motion matching", "Motion matching (raw)"]
    assert list(true["methods"]) == methods[:5] + ["on the true trajectory"] + methods[5:]
    assert list(report["recorded_inputs"]["methods"]) == methods
    assert [row["steps"] for row in true["runtime"]] == [2, 4, 8, 16, 32]
    assert report["split"]["rule"] == "manifest" and report["split"]["test"]["players"] == ["p02"]
    assert report["settings"]["split"] == "test"
    for name, result in true["methods"].items():
        figures = result["figures"]
        for metric in ("fid", "camdm_foot_slide", "skill_accuracy", "ghost_touch_rate"):
            figure = figures[metric]
            assert figure["low"] <= figure["value"] <= figure["high"] or metric == "fid", (name, metric, figure)
        assert figures["fid"]["value"] >= 0 and 0 <= figures["skill_accuracy"]["value"] <= 1
        assert result["latency_p50_ms"] > 0
        assert (figures["diversity"]["value"] > 0) == (not name.startswith("Motion matching"))
        if name == "SMGDiff":
            assert "vs_baseline" not in figures["fid"]
        else:
            difference = figures["camdm_foot_slide"]["vs_baseline"]
            assert difference["separable"] == (not difference["low"] <= 0 <= difference["high"])
        assert set(result["per_skill"]["skill_accuracy"]) == {"trick", "celebrate"}
    floor = true["fid_floor"]
    assert floor["dimension"] == 16 and set(floor["train_vs_test"]) == {"value", "low", "high"}
    assert report["machine"]["torch"] and report["machine"]["commit"] and "bootstrap" in report["seeds"]
    markdown = (out / "eval.md").read_text()
    assert "| Method | FID | Foot slide (CAMDM) | Toe slide (5 cm) |" in markdown and "| Motion matching |" in markdown
    assert "FID floor, real against real" in markdown and "| Ghost touches (% frames) |" in markdown
    assert "| Steps | FID | ms p50 | ms p99 |" in markdown and "Protocol 2: recorded input streams" in markdown
    assert "Skill accuracy per skill" in markdown and "| Method | trick | celebrate |" in markdown
    printed = capsys.readouterr().out
    assert "Protocol 1, test players:" in printed and "FID floor, real against real" in printed


def test_eval_against_the_same_pair_gives_its_row_the_same_figures_and_no_separable_difference(
        tiny_model_dir, tiny_data, evaluator_dir, tmp_path, capsys):
    """--against runs another pair on the same conditions and noise: the same pair again must read
    exactly as SMGDiff does, every paired difference 0."""
    out = tmp_path / "reports"
    assert main(["eval", "--model", str(tiny_model_dir), "--against", str(tiny_model_dir), "--data", str(tiny_data),
                 "--evaluator", str(evaluator_dir), "--subset", "2", "--protocol", "true", "--out", str(out)]) == 0
    report = json.loads((out / "eval.json").read_text())
    methods = report["true_trajectories"]["methods"]
    row = f"SMGDiff ({tiny_model_dir})"
    assert list(methods)[:2] == ["SMGDiff", row] and report["settings"]["against"] == str(tiny_model_dir)
    for metric in ("fid", "camdm_foot_slide", "skill_accuracy", "trajectory_error", "ball_on_foot"):
        mine, other = methods["SMGDiff"]["figures"][metric], methods[row]["figures"][metric]
        assert other["value"] == mine["value"], metric
        assert not other["vs_baseline"]["separable"] and other["vs_baseline"]["low"] == other["vs_baseline"]["high"] == 0
    assert f"| {row} |" in (out / "eval.md").read_text()
    assert main(["eval", "--model", str(tiny_model_dir), "--against", str(tmp_path), "--data", str(tiny_data),
                 "--evaluator", str(evaluator_dir), "--out", str(out)]) == 2
    assert "holds no trajectory.pt or motion.pt" in capsys.readouterr().err


def test_eval_says_when_the_recordings_are_missing(tiny_model_dir, tiny_data, evaluator_dir, tmp_path, capsys):
    assert main(["eval", "--model", str(tiny_model_dir), "--data", str(tiny_data), "--evaluator", str(evaluator_dir),
                 "--protocol", "recorded", "--recordings", str(tmp_path), "--out", str(tmp_path)]) == 2
    error = capsys.readouterr().err
    assert "recordings are missing" in error and "Traceback" not in error
    assert main(["eval", "--model", str(tiny_model_dir), "--data", str(tiny_data),
                 "--evaluator", str(tmp_path / "none"), "--out", str(tmp_path)]) == 2
    assert "smgdiff train evaluator" in capsys.readouterr().err


def test_eval_contacts_prints_every_variant(tiny_model_dir, tiny_data, tmp_path, capsys):
    assert main(["eval", "contacts", "--model", str(tiny_model_dir), "--data", str(tiny_data), "--subset", "2",
                 "--json", str(tmp_path / "contacts.json")]) == 0
    lines = capsys.readouterr().out.splitlines()
    variants = {f"{wrt} {rule} {events}" for wrt in ("x0", "x_t") for rule in ("polyak", "dsg") for events in ("label", "accel")}
    variants |= {"x0 polyak smooth", "x_t polyak smooth", "x0 polyak all items", "x0 polyak every skill"}
    for variant in variants | {"ground truth", "no CGM"}:
        assert any(line.startswith(variant + " ") for line in lines), variant
    figures = json.loads((tmp_path / "contacts.json").read_text())
    assert set(figures["variants"]) == variants | {"no CGM"}
    truth = figures["ground_truth"]
    assert truth["ghost_touch_rate"]["value"] == 0.0          # the data's ball obeys its physics
    for row in figures["variants"].values():
        share = row["ball_on_foot"]
        assert share["value"] is None or share["low"] <= share["value"] <= share["high"] <= 1


def test_eval_ball_prints_every_rule_and_the_datas_ball_has_no_ghost(tiny_model_dir, tiny_data, evaluator_dir, tmp_path,
                                                                     capsys):
    assert main(["eval", "ball", "--model", str(tiny_model_dir), "--data", str(tiny_data), "--evaluator",
                 str(evaluator_dir), "--split", "validation", "--subset", "2", "--json", str(tmp_path / "ball.json")]) == 0
    out = capsys.readouterr().out
    assert "smgdiff eval ball: 2 segments" in out and "Ball on foot per skill:" in out
    figures = json.loads((tmp_path / "ball.json").read_text())
    assert figures["split"] == "validation" and figures["conditions"] == 2
    assert set(figures["rows"]) == {"Ground truth", "touches ball (default)", "carried ball",
                                    "touches ball, CGM to the played ball", "touches ball, w/o CGM"}
    for name in ("Ground truth", "touches ball (default)"):   # the data's ball obeys its physics; touches by construction
        assert figures["rows"][name]["figures"]["ghost_touch_rate"]["value"] == 0.0, name


def test_eval_ball_reads_the_dribble_lead_with_its_interval(tiny_model_dir, tiny_data, evaluator_dir, tmp_path, capsys):
    # the tiny set's train players hold its dribble (its validation player has none)
    assert main(["eval", "ball", "--model", str(tiny_model_dir), "--data", str(tiny_data), "--evaluator",
                 str(evaluator_dir), "--split", "train", "--subset", "2", "--json", str(tmp_path / "ball.json")]) == 0
    header = next(line for line in capsys.readouterr().out.splitlines() if "Ghost touches (% frames)" in line)
    assert "Dribble lead (m)" in header and "Lead at a touch (m)" in header
    figures = json.loads((tmp_path / "ball.json").read_text())
    assert any("dribble" in name for name in figures["names"]), figures["names"]
    truth = figures["rows"]["Ground truth"]["figures"]
    for metric in ("dribble_lead", "dribble_lead_at_touch"):   # the data's dribbler keeps the ball ahead
        lead = truth[metric]
        assert 0.3 < lead["value"] < 0.9 and lead["low"] <= lead["value"] <= lead["high"], (metric, lead)
    assert "vs_baseline" in figures["rows"]["carried ball"]["figures"]["dribble_lead"]

