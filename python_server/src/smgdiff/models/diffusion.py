"""The diffusion schedule and the sampler, independent of any network.

A denoiser is any callable (x_t, t, condition) -> predicted x0. The sampler owns the loop, the
classifier-free guidance on past motion and the guidance hooks that later parts (contact
guidance) attach to chosen steps.
"""
import math
from dataclasses import dataclass
from typing import Callable, Protocol, Sequence, Union

import torch

from ..stages import stage

ALLOWED_STEPS = (2, 4, 8, 16, 32)

# One generator for the whole batch, one per item, or None (torch's global generator).
Generators = Union[torch.Generator, Sequence[torch.Generator], None]


def standard_normal(shape, generator: Generators = None, device=None, dtype=torch.float32) -> torch.Tensor:
    """A standard normal draw of `shape` on `device`. With one generator per item, an item's noise
    is the same whatever else shares its batch: a server session gives the same frames alone or
    with others. A generator draws on its own device (a session's is on the CPU), so a seed gives
    the same noise whatever device the models run on."""
    if isinstance(generator, (list, tuple)):
        if len(generator) != shape[0]:
            raise ValueError(f"{len(generator)} generators for a batch of {shape[0]}")
        return torch.stack([torch.randn(tuple(shape[1:]), generator=g, device=g.device, dtype=dtype)
                            for g in generator]).to(device)
    if generator is None:
        return torch.randn(shape, device=device, dtype=dtype)
    return torch.randn(shape, generator=generator, device=generator.device, dtype=dtype).to(device)


def cosine_alphas_cumprod(steps: int, offset: float = 0.008) -> torch.Tensor:
    """alpha_bar_t for t = 1..steps of the cosine schedule (Nichol and Dhariwal), float64."""
    t = torch.arange(steps + 1, dtype=torch.float64) / steps
    f = torch.cos((t + offset) / (1 + offset) * math.pi / 2) ** 2
    alpha_bar = f / f[0]
    betas = (1 - alpha_bar[1:] / alpha_bar[:-1]).clamp(max=0.999)
    return torch.cumprod(1 - betas, dim=0)


class Schedule:
    """Closed forms of the forward process and the DDPM posterior for a cosine schedule.

    Step indices t run 0..steps-1 (t = steps-1 is the noisiest).
    """

    def __init__(self, steps: int = 8):
        if steps not in ALLOWED_STEPS:
            raise ValueError(f"diffusion steps must be one of {ALLOWED_STEPS}, got {steps}")
        self.steps = steps
        alpha_bar = cosine_alphas_cumprod(steps)
        alpha_bar_prev = torch.cat([torch.ones(1, dtype=torch.float64), alpha_bar[:-1]])
        betas = 1 - alpha_bar / alpha_bar_prev
        self.alpha_bar = alpha_bar.float()
        self.betas = betas.float()
        # q(x_{t-1} | x_t, x0) = N(coef_x0 * x0 + coef_xt * x_t, posterior_variance)
        self.posterior_variance = (betas * (1 - alpha_bar_prev) / (1 - alpha_bar)).float()
        self.posterior_coef_x0 = (betas * alpha_bar_prev.sqrt() / (1 - alpha_bar)).float()
        self.posterior_coef_xt = ((1 - alpha_bar_prev) * (1 - betas).sqrt() / (1 - alpha_bar)).float()

    def to(self, device) -> "Schedule":
        """This schedule with its tables on `device`, in place (where the sampler runs: no copy
        between devices at each step)."""
        for name in ("alpha_bar", "betas", "posterior_variance", "posterior_coef_x0", "posterior_coef_xt"):
            setattr(self, name, getattr(self, name).to(device))
        return self

    def _at(self, values: torch.Tensor, t: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
        return values.to(like.device)[t].reshape(t.shape + (1,) * (like.dim() - t.dim()))

    def q_sample(self, x0: torch.Tensor, t: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """x_t = sqrt(alpha_bar_t) x0 + sqrt(1 - alpha_bar_t) noise; t: [B] step indices."""
        alpha_bar = self._at(self.alpha_bar, t, x0)
        return alpha_bar.sqrt() * x0 + (1 - alpha_bar).sqrt() * noise

    def posterior(self, x0: torch.Tensor, x_t: torch.Tensor, t: torch.Tensor):
        """Mean and variance of q(x_{t-1} | x_t, x0)."""
        mean = self._at(self.posterior_coef_x0, t, x0) * x0 + self._at(self.posterior_coef_xt, t, x0) * x_t
        return mean, self._at(self.posterior_variance, t, x0)


class Denoiser(Protocol):
    def __call__(self, x_t: torch.Tensor, t: torch.Tensor, condition) -> torch.Tensor: ...


@dataclass
class GuidanceContext:
    """What a guidance hook sees at one step."""

    step: int                   # t, steps-1 .. 0
    x_t: torch.Tensor
    x0: torch.Tensor            # the (CFG-combined) prediction
    mean: torch.Tensor          # posterior mean of x_{t-1}
    variance: torch.Tensor      # posterior variance (0 at the last step)
    noise: torch.Tensor         # the standard normal draw the plain step would use
    condition: object
    denoise: Callable           # x_t -> x0 at this step (for gradients through the denoiser)
    # [B, T, 3] where the played ball goes untouched from the last past frame (NaN where its
    # position is not known), for guidance towards it; None when the caller gives none
    ball_path: torch.Tensor | None = None


# A hook returns x_{t-1} for its step in place of mean + sqrt(variance) * noise.
GuidanceHook = Callable[[GuidanceContext], torch.Tensor]


@dataclass
class GuidanceBatch:
    """A condition batch of B items stacked with its guidance counterparts: [conditional B; then one
    group per name in `terms` ("past": without past motion, "skill": without the skill)]. A group
    holds every item, or only the items `items` names for it (a [n] index tensor; None: all B)."""

    stacked: object
    terms: tuple[str, ...]
    items: tuple = ()          # per term, an index tensor or None; () or a short tuple: None


def guided_step_count(steps: int, share: float) -> int:
    """How many of `steps` steps, the noisiest first, a guidance term on `share` of them runs on:
    at least one."""
    return max(1, math.ceil(share * steps - 1e-9))


class Sampler:
    """DDPM ancestral sampling with x0 prediction.

    Classifier-free guidance on past motion: x0 = x0_uncond + w * (x0_cond - x0_uncond), where
    the unconditional pass drops the past motion (the denoiser's `drop_past(condition)`); w = 1
    is the plain conditional output. Guidance on the skill works the same way with its own weight
    and a pass without the skill (`drop_skill`); with both, each adds its
    (w - 1) * (x0_cond - x0_without) to the conditional output.

    The passes are one call: a `GuidanceBatch` condition stacks the conditional batch and the
    guided ones along the batch, and `predict` runs the denoiser once on x_t repeated to match (at
    batch 1 a pass is mostly dispatch overhead, so the stacked call costs little more than one).
    Any other condition is passed to the denoiser as it is, unguided; the caller leaves out the
    variants whose weight is 1, which would add nothing.

    Skill guidance may run on only the noisiest `skill_guidance_share` of the steps, where the
    sample's coarse shape (whether and when a shot is struck) is decided; on the other steps its
    group is not computed. For that the skill's group comes last in the stack, and those steps
    run the denoiser on the rows before it (a denoiser given a condition with more rows than x_t
    uses its leading rows).
    """

    def __init__(self, schedule: Schedule, guidance_weight: float = 1.0, skill_guidance: float = 1.0,
                 skill_guidance_share: float = 1.0):
        if not 0 < skill_guidance_share <= 1:
            raise ValueError(f"skill_guidance_share must be in (0, 1], got {skill_guidance_share}")
        self.schedule = schedule
        self.guidance_weight = guidance_weight
        self.skill_guidance = skill_guidance
        self.skill_guidance_share = skill_guidance_share
        self.skill_guided_steps = guided_step_count(schedule.steps, skill_guidance_share)   # the noisiest ones
        self.hooks: dict[int, GuidanceHook] = {}

    def attach(self, steps, hook: GuidanceHook):
        """Run `hook` at the given step indices (e.g. the last two: [1, 0])."""
        for step in steps:
            self.hooks[int(step)] = hook

    def term_active(self, term: str, step: int | None) -> bool:
        """Whether guidance `term` runs on `step` (None: a step unknown to the caller, all run)."""
        return term != "skill" or step is None or step >= self.schedule.steps - self.skill_guided_steps

    def predict(self, denoiser, x_t: torch.Tensor, t: torch.Tensor, condition, step: int | None = None) -> torch.Tensor:
        if not isinstance(condition, GuidanceBatch):
            return denoiser(x_t, t, condition)
        batch = x_t.shape[0]
        items = tuple(condition.items) + (None,) * (len(condition.terms) - len(condition.items))
        active = [self.term_active(term, step) for term in condition.terms]
        used = max((i + 1 for i, on in enumerate(active) if on), default=0)   # groups to run
        inputs, times, sizes = [x_t], [t], [batch]
        for index in items[:used]:
            inputs.append(x_t if index is None else x_t[index])
            times.append(t if index is None else t[index])
            sizes.append(inputs[-1].shape[0])
        # The stacked condition goes whole: on a step that leaves out the last groups, the
        # denoiser takes the leading rows it needs (as a padded one takes its padding rows).
        outputs = denoiser(torch.cat(inputs), torch.cat(times), condition.stacked)
        x0, *others = outputs.split(sizes)
        guided = x0
        for term, index, other, on in zip(condition.terms, items, others, active):
            if not on:
                continue
            if index is None:
                guided = guided + (self.weights[term] - 1.0) * (x0 - other)
            else:
                guided = guided.index_add(0, index, (self.weights[term] - 1.0) * (x0[index] - other))
        return guided

    @property
    def weights(self) -> dict[str, float]:
        return {"past": self.guidance_weight, "skill": self.skill_guidance}

    def sample(self, denoiser, shape, condition, generator: Generators = None, device=None,
               dtype=torch.float32, hooked: torch.Tensor | None = None,
               ball_path: torch.Tensor | None = None) -> torch.Tensor:
        """x0 [shape] from pure noise. `hooked`: [B] bool, the items the attached hooks may change
        (None: every item); the others take the plain step, and a step with none runs no hook.
        `ball_path`: handed to the hooks (GuidanceContext.ball_path)."""
        x_t = standard_normal(shape, generator, device, dtype)
        if hooked is not None:
            hooked = hooked.to(x_t.device).reshape((-1,) + (1,) * (len(shape) - 1))
        any_hooked = hooked is None or bool(hooked.any())
        for step in reversed(range(self.schedule.steps)):
            t = torch.full((shape[0],), step, dtype=torch.long, device=x_t.device)
            hook = self.hooks.get(step)
            with torch.no_grad():
                x0 = self.predict(denoiser, x_t, t, condition, step)
            if step == 0:
                mean, variance = x0, x0.new_zeros(x0.shape[:1] + (1,) * (x0.dim() - 1))
                noise = torch.zeros_like(x0)
            else:
                mean, variance = self.schedule.posterior(x0, x_t, t)
                noise = standard_normal(shape, generator, x_t.device, dtype)
            plain = mean + variance.sqrt() * noise
            if hook is None or not any_hooked:
                x_t = plain
            else:
                with stage("guidance"):
                    x_t = hook(GuidanceContext(step, x_t, x0, mean, variance, noise, condition,
                                               lambda x: self.predict(denoiser, x, t, condition, step),
                                               ball_path)).detach()
                if hooked is not None:
                    x_t = torch.where(hooked, x_t, plain)
        return x_t.detach()


class RescaledSteps:
    """A denoiser trained with `trained_steps` steps, sampled with `steps`.

    The denoiser knows noise levels by the step index it was trained with. Both schedules are the
    same cosine curve sampled at (t + 1) / steps, so step t of the new schedule has the noise of
    step (t + 1) * trained_steps / steps - 1 of the training one: an exact trained index for fewer
    steps (2, 4 of 8), a fractional one between trained indices for more (the sinusoidal step
    embedding takes it). Passing t unchanged would tell the denoiser the wrong noise level."""

    def __init__(self, denoiser, trained_steps: int, steps: int):
        self.denoiser, self.ratio = denoiser, trained_steps / steps

    @property
    def config(self):
        return self.denoiser.config

    def encode(self, condition):
        return self.denoiser.encode(condition)

    def __call__(self, x_t: torch.Tensor, t: torch.Tensor, condition) -> torch.Tensor:
        return self.denoiser(x_t, (t + 1) * self.ratio - 1, condition)
