"""Contact guidance pulls a foot to the ball on a constructed miss."""
import numpy as np
import pytest
import torch

from smgdiff.data.synth.generate import build_clip
from smgdiff.data.synth.players import sample_players
from smgdiff.data.windows import WindowDataset, compute_stats
from smgdiff.motion.window import PAST
from smgdiff.models.diffusion import GuidanceContext, Sampler, Schedule
from smgdiff.models.guidance import ContactGuidance, GuidanceConfig
from smgdiff.motion.contact import contact_distance, contact_events
from smgdiff.motion.layout import Slices
from smgdiff.skeleton import FOOT_JOINTS
from smgdiff.skills import SKILL_INDEX, SKILLS


@pytest.fixture(scope="module")
def missed_touch():
    """A dribble window with a touch, and the same window with the ball 30 cm to the side, so
    the foot swings past it."""
    player = sample_players(2, np.random.default_rng(0))[0]
    clip, _ = build_clip("touches", "dribble", player, np.random.default_rng(5))
    windows = WindowDataset([clip], stride=3)
    stats, _ = compute_stats(windows)
    guidance = ContactGuidance(stats)
    for index in range(len(windows)):
        future = windows[index]["features"][PAST:]
        events, _ = guidance.events_and_distance(stats.normalise(future)[None])
        if events.sum() > 0:
            break
    missed = future.clone()
    missed[:, Slices.BALL_REL] += torch.tensor([0.3, 0.0, 0.0]) * missed[:, Slices.BALL_WEIGHT]
    return stats, stats.normalise(future)[None], stats.normalise(missed)[None]


def event_distance(guidance, x0, events):
    _, distance = guidance.events_and_distance(x0)
    return float((distance * events).sum() / events.sum())


def sample(x0, guidance=None, denoiser=None):
    sampler = Sampler(Schedule(8))
    if guidance is not None:
        guidance.attach(sampler)
    denoiser = denoiser or (lambda x_t, t, condition: x0.expand_as(x_t) + 0 * x_t)
    return sampler.sample(denoiser, tuple(x0.shape), None, generator=torch.Generator().manual_seed(0))


def test_the_constructed_ground_truth_has_its_foot_at_the_ball(missed_touch):
    stats, truth, missed = missed_touch
    guidance = ContactGuidance(stats)
    events, _ = guidance.events_and_distance(truth)
    assert event_distance(guidance, truth, events) < 0.05
    assert event_distance(guidance, missed, events) > 0.15


@pytest.mark.parametrize("wrt", ["x0", "x_t"])
def test_guidance_brings_the_foot_to_a_missed_ball(missed_touch, wrt):
    stats, _, missed = missed_touch
    guidance = ContactGuidance(stats, config=GuidanceConfig(wrt=wrt, step_rule="polyak"))
    events, _ = guidance.events_and_distance(missed)
    # A denoiser that trusts its input at low noise, so guided steps carry through to the end.
    follow = lambda x_t, t, condition: missed + (x_t - missed) * (t == 0).float()[:, None, None]  # noqa: E731
    plain = sample(missed, denoiser=follow)
    guided = sample(missed, guidance, denoiser=follow)
    before, after = event_distance(guidance, plain, events), event_distance(guidance, guided, events)
    assert after < 0.5 * before, (before, after)
    # Only the body's joint rotations move: the ball's path and the root are left alone, so
    # guidance makes no new jolt in the ball (no new contact events).
    for untouched in (Slices.ROOT_POS, Slices.BALL_REL, Slices.BALL_VEL, Slices.BALL_WEIGHT):
        assert torch.allclose(guided[..., untouched], plain[..., untouched], atol=1e-6)


def test_guidance_pulls_the_foot_to_the_played_ball_where_one_is_given(missed_touch):
    """The model's own ball is at the foot (the true window), the played ball lies 30 cm to the
    side: the "played" target brings the foot towards the played ball at the model's contact
    events; the paper's "model" target does not (it pulls to the model's ball)."""
    from smgdiff.motion.features import decode_ball
    stats, truth, missed = missed_touch
    played_path = decode_ball(stats.denormalise(missed)[0])[0][None]
    follow = lambda x_t, t, condition: truth + (x_t - truth) * (t == 0).float()[:, None, None]  # noqa: E731

    def run(target):
        sampler = Sampler(Schedule(8))
        ContactGuidance(stats, config=GuidanceConfig(step_rule="polyak", target=target)).attach(sampler)
        return sampler.sample(follow, tuple(truth.shape), None, generator=torch.Generator().manual_seed(0),
                              ball_path=played_path)
    plain = sample(truth, denoiser=follow)
    played = ContactGuidance(stats, config=GuidanceConfig(target="played"))
    events, _ = played.events_and_distance(truth)

    def to_played(x0):
        _, distance = played.events_and_distance(x0, played_path)
        return float((distance * events).sum() / events.sum())
    assert to_played(run("played")) < 0.75 * to_played(plain)
    assert to_played(run("model")) > 0.95 * to_played(plain)
    with pytest.raises(ValueError, match="target must be one of"):
        GuidanceConfig(target="elsewhere")


def test_the_dsg_step_keeps_the_length_of_the_noise_step(missed_touch):
    stats, _, missed = missed_touch
    guidance = ContactGuidance(stats, config=GuidanceConfig(step_rule="dsg"))
    schedule = Schedule(8)
    t = torch.tensor([1])
    noise = torch.randn(missed.shape, generator=torch.Generator().manual_seed(2))
    mean, variance = schedule.posterior(missed, missed, t)
    context = GuidanceContext(1, missed, missed, mean, variance, noise, None, lambda x: x)
    guided = guidance(context)
    radius = float(variance.sqrt()) * missed[0].numel() ** 0.5
    assert abs(float((guided - mean).norm()) - radius) < 1e-3 * radius
    assert not torch.allclose(guided, mean + variance.sqrt() * noise)


def test_guidance_leaves_motion_without_a_miss_unchanged(missed_touch):
    stats, truth, _ = missed_touch
    assert torch.allclose(sample(truth, ContactGuidance(stats)), sample(truth))


def test_disabled_guidance_attaches_nothing(missed_touch):
    stats, _, _ = missed_touch
    sampler = Sampler(Schedule(8))
    ContactGuidance(stats, config=GuidanceConfig(enabled=False)).attach(sampler)
    assert sampler.hooks == {}
    ContactGuidance(stats).attach(sampler)
    assert sorted(sampler.hooks) == [0, 1]


def test_a_rolling_ball_has_no_contact_events_and_a_kick_has_one():
    t = torch.arange(30, dtype=torch.float32) / 30
    ball = torch.stack([3.0 * t - 0.5 * 0.8 * t**2, torch.full_like(t, 0.11), torch.zeros_like(t)], -1)
    known = torch.ones(30, dtype=torch.bool)
    assert not contact_events(ball, known).any()      # rolling decelerates at 0.8 m/s^2 < tau_a
    kicked = ball.clone()
    kicked[15:, 2] += (t[15:] - t[14]) * 2.0           # a touch sends it sideways at 2 m/s
    assert contact_events(kicked, known).nonzero().flatten().tolist() == [14]


def test_contact_distance_prefers_a_lifted_foot():
    joints = torch.zeros(1, 24, 3)
    joints[0, FOOT_JOINTS[0]] = torch.tensor([0.31, 0.11, 0.0])   # planted, 0.2 m from the surface
    joints[0, FOOT_JOINTS[1]] = torch.tensor([-0.41, 0.11, 0.0])  # lifted, 0.3 m from the surface
    for joint in FOOT_JOINTS[2:]:
        joints[0, joint] = torch.tensor([5.0, 0.0, 0.0])
    ball = torch.tensor([[0.0, 0.11, 0.0]])
    planted = torch.tensor([[1.0, 0.0, 0.0, 0.0]])
    # Weighted, the planted foot counts 0.4 m away, so the lifted one (0.3 m) is the contact foot.
    assert torch.allclose(contact_distance(joints, ball, planted, 2.0), torch.tensor([0.3]), atol=1e-5)


def test_events_need_the_predicted_foot_ball_contact_unless_the_paper_rule_is_asked(missed_touch):
    stats, truth, _ = missed_touch
    no_label = stats.denormalise(truth).clone()
    no_label[..., Slices.FOOT_BALL] = 0.0
    no_label = stats.normalise(no_label)
    gated = ContactGuidance(stats, config=GuidanceConfig(require_contact_label=True))
    paper = ContactGuidance(stats)
    assert gated.events_and_distance(no_label)[0].sum() == 0
    assert paper.events_and_distance(no_label)[0].sum() == paper.events_and_distance(truth)[0].sum() > 0


def test_events_on_the_smoothed_ball_ignore_jitter_and_keep_the_touch(missed_touch):
    """event_sigma: events from the ball as the cleanup will show it. A ball jittering by a few
    millimetres passes the paper's threshold on frames nowhere near a touch; smoothed, the events
    left are at the touches (spread over a few frames by the smoothing)."""
    stats, truth, _ = missed_touch
    features = stats.denormalise(truth).clone()
    generator = torch.Generator().manual_seed(2)
    jitter = 0.003 * torch.randn(features.shape[:-1] + (3,), generator=generator)
    features[..., Slices.BALL_REL] += jitter * features[..., Slices.BALL_WEIGHT]
    jittery = stats.normalise(features)
    touches = ContactGuidance(stats).events_and_distance(truth)[0][0].nonzero().flatten()
    assert len(touches) > 0

    def far_from_touches(config):
        events = ContactGuidance(stats, config=config).events_and_distance(jittery)[0][0].nonzero().flatten()
        near = [bool(((touches - frame).abs() <= 6).any()) for frame in events]
        return len(events) - sum(near), sum(near)
    assert far_from_touches(GuidanceConfig())[0] >= 5
    far, near = far_from_touches(GuidanceConfig(event_sigma=2.0))
    assert far == 0 and near > 0


def test_only_generations_that_begin_with_the_ball_in_reach_are_guided(tiny_payloads):
    """The played ball's rule: without the ball in reach the model's ball is never shown, so the
    guidance leaves those items as the unguided sampler gives them; the paper's rule guides all."""
    from smgdiff.models.pipeline import Pipeline
    eager = GuidanceConfig(acceleration_threshold=0.0, distance_threshold=0.0)   # every known-ball frame pulls
    pipelines = {name: Pipeline(*tiny_payloads, contact_guidance=config) for name, config in
                 (("off", None), ("with ball", eager), ("paper", GuidanceConfig(**{**eager.to_dict(), "only_with_ball": False, "skills": SKILLS})))}
    stats = pipelines["off"].feature_stats
    past = stats.mean.expand(2, PAST, -1).clone()
    past[:, :, Slices.BALL_WEIGHT] = torch.tensor([0.8, 0.0])[:, None, None]   # item 1: the ball out of reach
    past[1, :, Slices.BALL_REL] = 0.0
    trajectory = pipelines["off"].motion_trajectory_stats.mean.expand(2, 45, -1)
    skill = torch.tensor([1, 5])   # a trick, a move
    out = {name: p.future_motion(skill, past, trajectory, torch.Generator().manual_seed(0)) for name, p in pipelines.items()}
    assert pipelines["with ball"].contact_guided(skill, past).tolist() == [True, False]
    assert pipelines["paper"].contact_guided(skill, past) is None and pipelines["off"].contact_guided(skill, past) is None
    assert torch.equal(out["with ball"][1], out["off"][1])
    assert not torch.allclose(out["with ball"][0], out["off"][0])
    assert torch.equal(out["with ball"][0], out["paper"][0])
    assert not torch.allclose(out["paper"][1], out["off"][1])


def test_only_the_guided_skills_are_guided(tiny_payloads):
    """GuidanceConfig.skills: every skill but the dribble by default, every skill (the paper's
    rule), or some of them."""
    from smgdiff.models.pipeline import Pipeline
    eager = GuidanceConfig(acceleration_threshold=0.0, distance_threshold=0.0)
    configs = {"off": None, "no dribbles": eager,
               "every skill": GuidanceConfig(**{**eager.to_dict(), "skills": SKILLS}),
               "tricks only": GuidanceConfig(**{**eager.to_dict(), "skills": ("trick",)})}
    pipelines = {name: Pipeline(*tiny_payloads, contact_guidance=config) for name, config in configs.items()}
    stats = pipelines["off"].feature_stats
    past = stats.mean.expand(3, PAST, -1).clone()
    past[:, :, Slices.BALL_WEIGHT] = 0.8                       # every item has the ball in reach
    trajectory = pipelines["off"].motion_trajectory_stats.mean.expand(3, 45, -1)
    skill = torch.tensor([SKILL_INDEX["dribble"], SKILL_INDEX["trick"], SKILL_INDEX["shoot"]])
    assert pipelines["no dribbles"].contact_guided(skill, past).tolist() == [False, True, True]
    assert pipelines["every skill"].contact_guided(skill, past).tolist() == [True, True, True]
    assert pipelines["tricks only"].contact_guided(skill, past).tolist() == [False, True, False]
    out = {name: p.future_motion(skill, past, trajectory, torch.Generator().manual_seed(0)) for name, p in pipelines.items()}
    assert torch.equal(out["no dribbles"][0], out["off"][0])         # the dribble: as unguided
    assert not torch.allclose(out["every skill"][0], out["off"][0])
    assert torch.equal(out["no dribbles"][1:], out["every skill"][1:])
    assert torch.equal(out["tricks only"][2], out["off"][2]) and torch.equal(out["tricks only"][1], out["no dribbles"][1])
    assert configs["no dribbles"].describe_skills() == "all but dribble" and GuidanceConfig().skills == SKILLS[1:]
    assert configs["every skill"].describe_skills() == "every skill" and configs["tricks only"].describe_skills() == "trick"
    with pytest.raises(ValueError, match="unknown skill.*dribl.*for contact guidance"):
        GuidanceConfig(skills=("dribl",))


def test_contact_guidance_skills_on_the_command_line(tiny_model_dir, tiny_data, tmp_path, capsys):
    from smgdiff.cli import main
    from smgdiff.cli.options import contact_guidance_skills
    assert contact_guidance_skills("all") == SKILLS and contact_guidance_skills("trick, shoot") == ("trick", "shoot")
    out = tmp_path / "s.png"
    command = ["sample", "--model", str(tiny_model_dir), "--data", str(tiny_data), "--clip", "synth_000001_trick",
               "--out", str(out), "--frames", "16", "--steps", "2", "--no-reading"]
    with pytest.raises(SystemExit) as exited:
        main(command + ["--contact-guidance-skills", "dribl"])
    assert exited.value.code == 2
    assert "unknown skill(s) dribl for contact guidance" in capsys.readouterr().err and not out.exists()
    assert main(command + ["--contact-guidance-skills", "all"]) == 0 and out.stat().st_size > 0
