"""The diffusion schedule and sampler against closed forms; the denoisers' shapes and cache."""
import math
from dataclasses import replace

import pytest
import torch

from smgdiff.bench.model import untrained_payloads
from smgdiff.models.diffusion import ALLOWED_STEPS, GuidanceBatch, RescaledSteps, Sampler, Schedule
from smgdiff.models.motion import MotionCondition, MotionConfig, build_motion_denoiser
from smgdiff.models.pipeline import Pipeline, SkillGuidance
from smgdiff.models.trajectory import TrajectoryCondition, TrajectoryConfig, TrajectoryModel
from smgdiff.models.transformer import Block, dropout_attention


def closed_form_alpha_bar(t: int, steps: int, s: float = 0.008) -> float:
    f = lambda u: math.cos((u / steps + s) / (1 + s) * math.pi / 2) ** 2  # noqa: E731
    return f(t + 1) / f(0)


@pytest.mark.parametrize("steps", ALLOWED_STEPS)
def test_cosine_schedule_matches_its_closed_form(steps):
    schedule = Schedule(steps)
    expected = torch.tensor([closed_form_alpha_bar(t, steps) for t in range(steps)])
    # The last beta is clipped at 0.999 as usual; everything before it is the plain formula.
    assert torch.allclose(schedule.alpha_bar[:-1], expected[:-1].float(), atol=1e-6)
    assert schedule.alpha_bar[-1] < 1e-3  # the noisiest step is nearly pure noise
    assert torch.all(schedule.alpha_bar[1:] < schedule.alpha_bar[:-1])


def test_unsupported_step_count_is_refused():
    with pytest.raises(ValueError, match="one of"):
        Schedule(5)


def test_q_sample_is_the_closed_form():
    schedule = Schedule(8)
    x0, noise = torch.randn(4, 45, 160), torch.randn(4, 45, 160)
    t = torch.tensor([0, 3, 5, 7])
    alpha_bar = schedule.alpha_bar[t][:, None, None]
    assert torch.allclose(schedule.q_sample(x0, t, noise), alpha_bar.sqrt() * x0 + (1 - alpha_bar).sqrt() * noise)


def test_posterior_matches_bayes_rule_for_gaussians():
    """q(x_{t-1} | x_t, x0) is the product of q(x_{t-1} | x0) and q(x_t | x_{t-1}), normalised:
    check mean and variance against that product computed directly."""
    schedule = Schedule(8)
    x0, x_t = torch.randn(3, 5), torch.randn(3, 5)
    for step in range(1, 8):
        t = torch.full((3,), step)
        mean, variance = schedule.posterior(x0, x_t, t)
        a_prev = schedule.alpha_bar[step - 1].double()
        beta = schedule.betas[step].double()
        # Prior from x0: N(sqrt(a_prev) x0, 1 - a_prev); likelihood of x_t: N(sqrt(1 - beta) x_{t-1}, beta).
        precision = 1 / (1 - a_prev) + (1 - beta) / beta
        expected_mean = (a_prev.sqrt() * x0.double() / (1 - a_prev) + (1 - beta).sqrt() * x_t.double() / beta) / precision
        assert torch.allclose(variance.double().squeeze(), 1 / precision, rtol=1e-4)
        assert torch.allclose(mean.double(), expected_mean, atol=1e-5)


def constant_denoiser(value: torch.Tensor):
    return lambda x_t, t, condition: value.expand_as(x_t) + 0 * x_t


def test_sampler_ends_exactly_at_a_constant_prediction():
    target = torch.randn(1, 45, 3)
    sampler = Sampler(Schedule(8))
    out = sampler.sample(constant_denoiser(target), (2, 45, 3), condition=None, generator=torch.Generator().manual_seed(0))
    assert torch.allclose(out, target.expand(2, 45, 3))


def test_sampler_is_seeded_per_call():
    denoiser = lambda x_t, t, condition: 0.5 * x_t  # noqa: E731
    sampler = Sampler(Schedule(8))
    run = lambda seed: sampler.sample(denoiser, (1, 4, 2), None, generator=torch.Generator().manual_seed(seed))  # noqa: E731
    assert torch.equal(run(3), run(3))
    assert not torch.equal(run(3), run(4))


def row_values(x_t, t, condition):
    """A denoiser whose output row i is condition[i]: each stacked group returns its own value.
    Like the real ones it takes the leading rows of a condition with more rows than x_t."""
    return x_t * 0 + condition[:x_t.shape[0], None]


def test_guidance_weight_one_equals_the_conditional_output_and_other_weights_extrapolate():
    x_t, t = torch.randn(2, 3), torch.zeros(2, dtype=torch.long)
    stacked = GuidanceBatch(torch.tensor([2.0, 2.0, 1.0, 1.0]), ("past",))   # [conditional; without past]
    plain = Sampler(Schedule(8), guidance_weight=1.0).predict(row_values, x_t, t, stacked)
    assert torch.allclose(plain, torch.full((2, 3), 2.0))
    assert torch.equal(plain, Sampler(Schedule(8)).predict(row_values, x_t, t, torch.tensor([2.0, 2.0])))
    guided = Sampler(Schedule(8), guidance_weight=3.0).predict(row_values, x_t, t, stacked)
    assert torch.allclose(guided, torch.full((2, 3), 1.0 + 3.0 * (2.0 - 1.0)))


def test_hooks_run_only_on_the_steps_they_are_attached_to():
    seen = []

    def hook(context):
        seen.append(context.step)
        return context.mean + context.variance.sqrt() * context.noise

    sampler = Sampler(Schedule(8))
    sampler.attach([1, 0], hook)
    sampler.sample(lambda x_t, t, c: 0.9 * x_t, (1, 4, 2), None, generator=torch.Generator().manual_seed(0))
    assert seen == [1, 0]


def test_a_hook_that_repeats_the_plain_step_changes_nothing():
    denoiser = lambda x_t, t, condition: 0.7 * x_t  # noqa: E731
    plain = Sampler(Schedule(8)).sample(denoiser, (1, 5, 3), None, generator=torch.Generator().manual_seed(1))
    hooked = Sampler(Schedule(8))
    hooked.attach(range(8), lambda c: c.mean + c.variance.sqrt() * c.noise)
    again = hooked.sample(denoiser, (1, 5, 3), None, generator=torch.Generator().manual_seed(1))
    assert torch.allclose(plain, again)


def test_hooks_change_only_the_items_they_may_and_none_run_without_any():
    denoiser = lambda x_t, t, condition: 0.7 * x_t  # noqa: E731
    calls = []

    def push(context):
        calls.append(context.step)
        return context.mean + context.variance.sqrt() * context.noise + 1.0

    run = lambda sampler, hooked: sampler.sample(denoiser, (3, 5, 2), None, hooked=hooked,  # noqa: E731
                                                  generator=torch.Generator().manual_seed(2))
    plain = run(Sampler(Schedule(8)), None)
    sampler = Sampler(Schedule(8))
    sampler.attach([1, 0], push)
    some = run(sampler, torch.tensor([True, False, True]))
    assert torch.equal(some[1], plain[1]) and not torch.allclose(some[[0, 2]], plain[[0, 2]])
    assert torch.equal(some[[0, 2]], run(sampler, None)[[0, 2]])
    calls.clear()
    assert torch.equal(run(sampler, torch.zeros(3, dtype=torch.bool)), plain) and calls == []


def motion_condition(batch: int) -> MotionCondition:
    generator = torch.Generator().manual_seed(0)
    return MotionCondition.of(torch.arange(batch) % 6, torch.randn(batch, 10, 160, generator=generator),
                              torch.randn(batch, 45, 4, generator=generator))


@pytest.mark.parametrize("config", [MotionConfig(width=32, layers=2, ff=64),
                                    MotionConfig.paper()], ids=["fast", "paper"])
def test_both_architectures_map_noisy_frames_to_frames(config):
    model = build_motion_denoiser(config).eval()
    x_t = torch.randn(3, 45, 160)
    out = model(x_t, torch.tensor([0, 4, 7]), motion_condition(3))
    assert out.shape == (3, 45, 160)
    assert torch.isfinite(out).all()


def test_the_paper_architecture_reads_147_tokens():
    model = build_motion_denoiser(MotionConfig.paper())
    assert model.position.shape[0] == 147


def test_fast_cache_is_exact():
    """Cached condition keys/values give what one masked sequence over all tokens gives."""
    torch.manual_seed(0)
    model = build_motion_denoiser(MotionConfig(width=64, layers=3, ff=128)).eval()
    condition = motion_condition(2)
    encoded = model.encode(condition)
    with torch.no_grad():
        for step in range(8):
            x_t = torch.randn(2, 45, 160)
            t = torch.full((2,), step)
            assert torch.allclose(model(x_t, t, encoded), model.forward_full_sequence(x_t, t, condition), atol=1e-5)


def test_training_attention_is_scaled_dot_product_attention_with_dropout():
    """The written-out training attention: without dropout it is F.scaled_dot_product_attention
    (mask included); with dropout a masked key still gets no weight, and the weights it keeps are
    scaled up by 1 / (1 - p)."""
    torch.manual_seed(0)
    q, k, v = torch.randn(2, 4, 7, 8), torch.randn(2, 4, 9, 8), torch.randn(2, 4, 9, 8)
    mask = torch.rand(7, 9) > 0.4
    mask[:, 0] = True
    torch.testing.assert_close(dropout_attention(q, k, v, mask, 0.0),
                               torch.nn.functional.scaled_dot_product_attention(q, k, v, attn_mask=mask))
    mask[:, 3] = False                       # no query may look at key 3
    v_masked = v.clone()
    v_masked[:, :, 3] = 1e6
    dropped = dropout_attention(q, k, v_masked, mask, 0.5)
    assert dropped.abs().max() < 100, "a masked key's value reached the output"
    # Values of 1: each output is the kept weights' sum times 2, so between 0 and 2, and not 1
    # (1 on average: 1024 rows over 64 keys each).
    q, k = torch.randn(8, 4, 32, 8), torch.randn(8, 4, 64, 8)
    ones = dropout_attention(q, k, torch.ones(8, 4, 64, 8), None, 0.5)
    assert not torch.allclose(ones, torch.ones_like(ones))
    assert ones.min() >= 0 and ones.max() <= 2 + 1e-5
    torch.testing.assert_close(ones.mean(), torch.tensor(1.0), atol=0.15, rtol=0)


def test_a_blocks_forward_keeping_gives_its_forward_and_its_keys_and_values():
    """The condition encoder's one-projection pass equals the two it replaces, in both norm orders
    and with a context."""
    torch.manual_seed(0)
    x, context = torch.randn(2, 6, 16), (torch.randn(2, 2, 3, 8), torch.randn(2, 2, 3, 8))
    for norm_first in (True, False):
        block = Block(16, 2, 32, 0.1, norm_first).eval()
        out, (k, v) = block.forward_keeping(x, context)
        torch.testing.assert_close(out, block(x, context))
        for mine, theirs in zip((k, v), block.keys_values(x)):
            assert torch.equal(mine, theirs)


def test_fast_condition_tokens_ignore_the_noisy_input():
    """The premise of the cache: changing x_t changes the output only through the noisy stream,
    so the same encoded condition serves every step."""
    model = build_motion_denoiser(MotionConfig(width=32, layers=2, ff=64)).eval()
    condition = motion_condition(1)
    first = [k.clone() for k, _ in model.encode(condition).cache]
    model(torch.randn(1, 45, 160), torch.tensor([3]), condition)
    assert all(torch.equal(a, k) for a, (k, _) in zip(first, model.encode(condition).cache))


def test_dropping_past_motion_changes_the_output():
    model = build_motion_denoiser(MotionConfig(width=32, layers=2, ff=64)).eval()
    condition = motion_condition(2)
    x_t, t = torch.randn(2, 45, 160), torch.tensor([2, 2])
    with_past = model(x_t, t, condition)
    without = model(x_t, t, condition.drop_past())
    assert not torch.allclose(with_past, without)
    # Without past motion the past values themselves no longer matter.
    other = MotionCondition(condition.skill, torch.randn_like(condition.past), condition.trajectory, condition.keep_past)
    assert torch.allclose(without, model(x_t, t, other.drop_past()))


def test_trajectory_model_gives_different_trajectories_for_different_noise():
    model = TrajectoryModel(TrajectoryConfig(width=32, layers=2, ff=64)).eval()
    condition = TrajectoryCondition.of(torch.tensor([0, 1]), torch.randn(2, 3, 4), torch.randn(2, 10, 4))
    a = model.sample(condition, torch.Generator().manual_seed(0))
    b = model.sample(condition, torch.Generator().manual_seed(1))
    assert a.shape == (2, 45, 4)
    assert not torch.allclose(a, b)
    assert torch.equal(a, model.sample(condition, torch.Generator().manual_seed(0)))


def test_fewer_steps_tell_the_denoiser_the_noise_level_it_was_trained_on():
    seen = []
    rescaled = RescaledSteps(lambda x_t, t, condition: seen.append(t.tolist()) or x_t, trained_steps=8, steps=4)
    for step in range(4):
        rescaled(torch.zeros(1), torch.tensor([step]), None)
    assert seen == [[1.0], [3.0], [5.0], [7.0]]
    trained, fewer = Schedule(8).alpha_bar, Schedule(4).alpha_bar
    torch.testing.assert_close(fewer[:3], trained[[1, 3, 5]])   # the same noise (the last is clamped)


def test_a_pipeline_sampled_with_other_steps_rescales_them(tiny_payloads):
    pipeline = Pipeline(*tiny_payloads)
    assert pipeline.step_denoiser is pipeline.denoiser
    pipeline.set_steps(4)
    assert isinstance(pipeline.step_denoiser, RescaledSteps) and pipeline.sampler.schedule.steps == 4


def test_skill_guidance_adds_its_own_term_and_weight_one_skips_it():
    """x0 = cond + (w_past - 1)(cond - no past) + (w_skill - 1)(cond - no skill)."""
    x_t, t = torch.randn(2, 3), torch.zeros(2, dtype=torch.long)
    # [conditional 2.0; without past 1.0; without skill 0.5], two items each
    stacked = GuidanceBatch(torch.tensor([2.0, 2.0, 1.0, 1.0, 0.5, 0.5]), ("past", "skill"))
    plain = Sampler(Schedule(8), skill_guidance=1.0).predict(row_values, x_t, t, stacked)
    assert torch.allclose(plain, torch.full((2, 3), 2.0))
    skill_only = Sampler(Schedule(8), skill_guidance=2.0).predict(row_values, x_t, t, stacked)
    assert torch.allclose(skill_only, torch.full((2, 3), 2.0 + 1.0 * (2.0 - 0.5)))
    both = Sampler(Schedule(8), guidance_weight=3.0, skill_guidance=2.0).predict(row_values, x_t, t, stacked)
    assert torch.allclose(both, torch.full((2, 3), 2.0 + 2.0 * (2.0 - 1.0) + 1.0 * (2.0 - 0.5)))


def with_random_skill_embeddings(model):
    """A denoiser whose zero-initialised skill parameters have been trained away from zero."""
    with torch.no_grad():
        model.embed.noisy_skill.weight.normal_()
        model.embed.null_skill.normal_()
    return model


@pytest.mark.parametrize("config", [MotionConfig(width=32, layers=2, ff=64),
                                    MotionConfig(architecture="paper", width=32, layers=2, ff=64)], ids=["fast", "paper"])
def test_dropping_the_skill_hides_which_skill_it_was(config):
    torch.manual_seed(0)
    model = with_random_skill_embeddings(build_motion_denoiser(config)).eval()
    condition = motion_condition(2)
    x_t, t = torch.randn(2, 45, 160), torch.tensor([5, 5])
    other_skill = replace(condition, skill=(condition.skill + 3) % 6)
    with torch.no_grad():
        assert not torch.allclose(model(x_t, t, condition), model(x_t, t, other_skill))
        dropped = model(x_t, t, condition.drop_skill())
        assert torch.allclose(dropped, model(x_t, t, other_skill.drop_skill()))
        assert not torch.allclose(dropped, model(x_t, t, condition))


def test_the_added_skill_embedding_starts_at_zero_and_the_cache_carries_it():
    """A fresh denoiser's noisy-token skill embedding is 0 (so older checkpoints compute what
    they did); once it is not, the cached path still equals one masked sequence."""
    torch.manual_seed(0)
    model = build_motion_denoiser(MotionConfig(width=32, layers=2, ff=64)).eval()
    assert torch.count_nonzero(model.embed.noisy_skill.weight) == 0
    with_random_skill_embeddings(model)
    condition = motion_condition(2)
    x_t, t = torch.randn(2, 45, 160), torch.tensor([1, 6])
    with torch.no_grad():
        for each in (condition, condition.drop_skill()):
            assert torch.allclose(model(x_t, t, model.encode(each)), model.forward_full_sequence(x_t, t, each), atol=1e-5)


@pytest.mark.parametrize("weights", [(1.0, 2.0), (1.5, 1.0), (1.5, 2.5)], ids=["skill", "past", "both"])
def test_a_stacked_guidance_batch_gives_what_separate_passes_give(weights):
    torch.manual_seed(0)
    model = with_random_skill_embeddings(build_motion_denoiser(MotionConfig(width=32, layers=2, ff=64))).eval()
    condition = motion_condition(3)
    sampler = Sampler(Schedule(8), *weights)
    terms = tuple(term for term, weight in sampler.weights.items() if weight != 1.0)
    variants = {"past": condition.drop_past(), "skill": condition.drop_skill()}
    stacked = GuidanceBatch(model.encode(MotionCondition.cat([condition] + [variants[t] for t in terms])), terms)
    encoded = {term: model.encode(variants[term]) for term in terms}

    def separate_passes(x, step, _):
        """The guided x0 the long way: one denoiser call per variant, combined by hand."""
        x0 = model(x, step, model.encode(condition))
        return x0 + sum((sampler.weights[term] - 1.0) * (x0 - model(x, step, encoded[term])) for term in terms)
    x_t, t = torch.randn(3, 45, 160), torch.tensor([4, 4, 4])
    with torch.no_grad():
        one_call = sampler.predict(model, x_t, t, stacked)
        passes = separate_passes(x_t, t, None)
        assert not torch.allclose(passes, model(x_t, t, condition), atol=1e-3)
        assert torch.allclose(one_call, passes, atol=1e-5)
        run = lambda d, c: sampler.sample(d, (3, 45, 160), c, generator=torch.Generator().manual_seed(2))  # noqa: E731
        assert torch.allclose(run(model, stacked), run(separate_passes, None), atol=1e-4)


@pytest.mark.parametrize("steps,share,guided", [(8, 0.25, 2), (8, 1.0, 8), (2, 0.25, 1), (32, 0.25, 8),
                                                (8, 0.01, 1), (4, 0.5, 2)])
def test_a_share_of_the_steps_counts_the_noisiest_first_and_at_least_one(steps, share, guided):
    sampler = Sampler(Schedule(steps), skill_guidance=2.0, skill_guidance_share=share)
    assert sampler.skill_guided_steps == guided
    assert [step for step in range(steps) if sampler.term_active("skill", step)] == list(range(steps - guided, steps))
    assert all(sampler.term_active("past", step) for step in range(steps))


def test_skill_guidance_on_a_share_of_the_steps_leaves_its_group_out_of_the_others():
    """Rows: [conditional 2.0; without past 1.0; without skill 0.5], two items each. On an unguided
    step the denoiser runs on only the rows before the skill's group (given the whole stacked
    condition, it takes the leading rows)."""
    rows_seen = []

    def recording(x_t, t, condition):
        rows_seen.append(x_t.shape[0])
        return row_values(x_t, t, condition)
    x_t, t = torch.randn(2, 3), torch.zeros(2, dtype=torch.long)
    stacked = GuidanceBatch(torch.tensor([2.0, 2.0, 1.0, 1.0, 0.5, 0.5]), ("past", "skill"))
    sampler = Sampler(Schedule(8), guidance_weight=3.0, skill_guidance=2.0, skill_guidance_share=0.25)
    guided = sampler.predict(recording, x_t, t, stacked, step=7)
    assert torch.allclose(guided, torch.full((2, 3), 2.0 + 2.0 * (2.0 - 1.0) + 1.0 * (2.0 - 0.5)))
    unguided = sampler.predict(recording, x_t, t, stacked, step=5)
    assert torch.allclose(unguided, torch.full((2, 3), 2.0 + 2.0 * (2.0 - 1.0)))
    assert rows_seen == [6, 4]
    skill_only = GuidanceBatch(torch.tensor([2.0, 2.0, 0.5, 0.5]), ("skill",))
    assert torch.allclose(sampler.predict(recording, x_t, t, skill_only, step=0), torch.full((2, 3), 2.0))
    assert rows_seen[-1] == 2


def test_a_guidance_group_of_some_items_guides_only_those():
    """Three items; the skill's group holds items 0 and 2 only (values 0.5 and 0.25)."""
    x_t, t = torch.randn(3, 2), torch.zeros(3, dtype=torch.long)
    stacked = GuidanceBatch(torch.tensor([2.0, 3.0, 4.0, 0.5, 0.25]), ("skill",), (torch.tensor([0, 2]),))
    out = Sampler(Schedule(8), skill_guidance=2.0).predict(row_values, x_t, t, stacked, step=7)
    assert torch.allclose(out[:, 0], torch.tensor([2.0 + (2.0 - 0.5), 3.0, 4.0 + (4.0 - 0.25)]))


@pytest.mark.parametrize("architecture", ["fast", "paper"])
def test_skill_guidance_on_some_skills_and_steps_is_what_guiding_those_items_alone_gives(architecture):
    """A batch of a shot and a dribble, guided on shoot for the first 2 of 8 steps: the dribble
    comes out as unguided, the shot as guidance on the shot alone, and neither as guidance on
    every step. (The unguided steps run on the leading rows of the encoded condition, whose
    layout differs between the architectures.)"""
    torch.manual_seed(0)
    tiny = {"width": 32, "layers": 1, "heads": 2, "ff": 64}
    tiny_payloads = untrained_payloads(MotionConfig(architecture=architecture, **tiny), TrajectoryConfig(**tiny))
    skill, past, future = torch.tensor([2, 0]), torch.randn(2, 10, 160), torch.randn(2, 45, 4)

    def sample(pipeline, items=(0, 1)):
        items = list(items)
        generators = [torch.Generator().manual_seed(10 + i) for i in items]
        return pipeline.future_motion(skill[items], past[items], future[items], generators)
    shoot = Pipeline(*tiny_payloads, skill_guidance=SkillGuidance(3.0, ("shoot",), 0.25))
    assert shoot.describe_skill_guidance() == "3 on shoot, the first 2 of 8 steps"
    every_skill = Pipeline(*tiny_payloads, skill_guidance=SkillGuidance(3.0, share=0.25))
    every_step = Pipeline(*tiny_payloads, skill_guidance=SkillGuidance(3.0, ("shoot",)))
    unguided = Pipeline(*tiny_payloads, skill_guidance=SkillGuidance(1.0))
    both = sample(shoot)
    torch.testing.assert_close(both[1:], sample(unguided, [1]), atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(both[:1], sample(every_skill, [0]), atol=1e-5, rtol=1e-5)
    assert not torch.allclose(both[:1], sample(unguided, [0]), atol=1e-3)
    assert not torch.allclose(both[:1], sample(every_step, [0]), atol=1e-3)
    assert shoot.guidance_groups(MotionCondition.of(torch.tensor([0, 3]), past, future)) == []


def test_bad_skill_guidance_settings_are_refused_with_what_was_wrong():
    with pytest.raises(ValueError, match="unknown skill.*header"):
        SkillGuidance(2.0, ("header",))
    with pytest.raises(ValueError, match=r"share must be in \(0, 1\]"):
        SkillGuidance(2.0, share=0.0)
    with pytest.raises(ValueError, match=">= 0"):
        SkillGuidance(-1.0)
