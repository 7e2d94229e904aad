"""The motion denoiser: (x_t, t, condition) -> clean future frames x0.

Condition = skill, 10 past frames (the full 160-dim vector), 45 future trajectory frames; or, for
the CM baseline (`condition="target"`, smgdiff.models.cm), one target token (direction, speed
and heading, smgdiff.motion.trajectory.TargetSlices) in place of the trajectory, as CAMDM is
steered. Two architectures behind one interface:

- `fast` (default): one transformer over [skill][45 trajectory][10 past] + [45 noisy] tokens with
  a mask that keeps the 56 condition tokens from attending to noisy ones. The condition tokens
  then do not depend on the noisy input or the step, so their keys and values are computed once
  per generation and cached; each denoising step runs only the 45 noisy tokens. The step
  embedding and a second skill embedding are added to the noisy tokens.
- `paper`: one encoder over 147 tokens [t][skill][45 trajectory positions][45 trajectory
  headings][10 past][45 noisy], post-LN, as the authors built it; kept for comparison.

The skill reaches the noisy tokens twice: as a condition token they attend to, and as an
embedding added to each of them (`noisy_skill`; zero-initialised, so a checkpoint from before it
existed loads with it at zero and computes what it did). Training drops the skill for
`skill_drop` of the items (the skill token becomes `null_skill`, the added embedding 0), so the
sampler can guide on the skill as it does on the past.

All inputs are normalised features (see smgdiff.motion.stats.FeatureStats).
"""
from dataclasses import dataclass, fields, replace

import torch
from torch import nn

from ..motion.trajectory import TARGET_DIM
from .batching import leading_rows
from .transformer import Block, TimestepEmbedder, TransformerConfig

CONDITIONS = ("trajectory", "target")


@dataclass
class MotionConfig(TransformerConfig):
    architecture: str = "fast"
    # What the motion follows: "trajectory" (45 future frames, SMGDiff) or "target" (direction,
    # speed and heading: the CM baseline; fast architecture only).
    condition: str = "trajectory"
    feature_dim: int = 160
    trajectory_dim: int = 4
    skills: int = 6
    steps: int = 8                 # diffusion steps in training and sampling
    past_drop: float = 0.15        # share of training samples without past motion (for CFG)
    # Share of training samples without the skill, for guidance on it. Short rare events (a
    # shot's strike, a trick's feint) came out dribble-like when the skill only steered by
    # attention; guidance amplifies what the skill changes.
    skill_drop: float = 0.1
    # The sampler's guidance weight on the skill for this model (1: none). A sampling setting kept
    # with the model, like `steps`, because the weight that works depends on how it was trained.
    skill_guidance: float = 1.0
    # Which skills get that guidance (names; empty: all) and on what share of the steps, the
    # noisiest first; the defaults guide every skill on every step. The shipped models/demo guides
    # shots only, at weight 2 on the first 2 of 8 steps (`make train` ships it so): the other skills
    # barely moved when guided, and guiding only where it pays keeps its cost off every other
    # generation (python_server/docs/models.md, "Skill guidance").
    skill_guidance_skills: tuple = ()
    skill_guidance_share: float = 1.0
    # Loss weights. L_simple is MSE on normalised features; the FK terms are in metres, so their
    # weights bring them to the size of L_simple once training has settled, and none dominates
    # (the terms' sizes: python_server/docs/training.md, "Loss weights"). Early on random rotations
    # make the FK terms far larger; gradient clipping keeps that phase harmless.
    loss_simple: float = 1.0
    loss_velocity: float = 1.0     # MSE of frame-to-frame differences of normalised features
    loss_position: float = 10.0    # MSE of FK joint positions, m^2
    loss_foot: float = 20.0        # squared foot joint velocity (m/frame) where the foot is planted
    # MSE on the ball rows alone (relative ball, velocity, w_b, foot-ball labels: 9 of the 160),
    # on top of their share of L_simple: a weight of 1 counts them about 19 times as much. A
    # shot's strike is a one-frame jump in ball speed that L_simple, averaged over every row,
    # lets the model blur over several frames.
    loss_ball: float = 0.0

    @staticmethod
    def paper() -> "MotionConfig":
        """The authors' size: 4 layers, d 256, 4 heads, ff 1024, dropout 0.2, over 147 tokens."""
        return MotionConfig(architecture="paper", width=256, layers=4, heads=4, ff=1024, dropout=0.2)


@dataclass
class MotionCondition:
    skill: torch.Tensor        # [B] long
    past: torch.Tensor         # [B, 10, 160] normalised
    trajectory: torch.Tensor | None   # [B, 45, 4] normalised; None for a target-conditioned denoiser
    keep_past: torch.Tensor    # [B] bool; False = past motion dropped
    keep_skill: torch.Tensor | None = None   # [B] bool; False = skill dropped; None = all kept
    target: torch.Tensor | None = None       # [B, 5] (TargetSlices, real units) for condition="target"

    @staticmethod
    def of(skill, past, trajectory=None, target=None) -> "MotionCondition":
        """Every item keeps its past and its skill (both masks given: a condition made here has
        the layout of a stacked one, so a compiled or captured call takes either)."""
        keep = torch.ones(skill.shape[0], dtype=torch.bool, device=skill.device)
        return MotionCondition(skill, past, trajectory, keep, keep.clone(), target=target)

    def drop_past(self) -> "MotionCondition":
        return replace(self, keep_past=torch.zeros_like(self.keep_past))

    def drop_skill(self) -> "MotionCondition":
        return replace(self, keep_skill=torch.zeros_like(self.keep_past))

    def batched(self) -> dict:
        """The fields by name, keep_skill filled in (a field not given stays None)."""
        return {field.name: getattr(self, field.name) for field in fields(self)} | {"keep_skill": self.skill_kept()}

    def take(self, items: torch.Tensor) -> "MotionCondition":
        """The items `items` (an index tensor) names, in its order."""
        return MotionCondition(**{name: None if value is None else value[items] for name, value in self.batched().items()})

    def skill_kept(self) -> torch.Tensor:
        return self.keep_skill if self.keep_skill is not None else torch.ones_like(self.keep_past)

    @staticmethod
    def cat(conditions: list["MotionCondition"]) -> "MotionCondition":
        """The conditions stacked along the batch, in order."""
        parts = [condition.batched() for condition in conditions]
        return MotionCondition(**{name: None if value is None else torch.cat([part[name] for part in parts])
                                  for name, value in parts[0].items()})


@dataclass
class EncodedCondition:
    """What a denoiser keeps of a condition between steps of one generation."""

    condition: MotionCondition
    cache: object
    skill_bias: torch.Tensor   # [B, 1, d] added to every noisy token


def encoded_rows(denoiser, condition, rows: int) -> EncodedCondition:
    """`condition` encoded (if it is not yet) and cut to its first `rows` items: a denoiser may be
    given a condition with more rows than x_t (the sampler's stacked guidance variants on a step
    that leaves them out, a padded batch's padding rows), and uses the leading ones."""
    if isinstance(condition, MotionCondition):
        condition = denoiser.encode(condition)
    return condition if condition.skill_bias.shape[0] == rows else leading_rows(condition, rows)


class _Embeddings(nn.Module):
    def __init__(self, config: MotionConfig):
        super().__init__()
        d = config.width
        self.skill = nn.Embedding(config.skills, d)
        self.null_skill = nn.Parameter(torch.zeros(d))
        self.noisy_skill = nn.Embedding(config.skills, d)
        nn.init.zeros_(self.noisy_skill.weight)
        self.past = nn.Linear(config.feature_dim, d)
        self.past_position = nn.Parameter(torch.randn(config.past_frames, d) * 0.02)
        self.null_past = nn.Parameter(torch.zeros(config.past_frames, d))
        self.future_position = nn.Parameter(torch.randn(config.future_frames, d) * 0.02)
        self.noisy = nn.Linear(config.feature_dim, d)

    def skill_token(self, condition: MotionCondition) -> torch.Tensor:
        """[B, 1, d]: the skill's condition token, `null_skill` where the skill is dropped."""
        token = torch.where(condition.skill_kept()[:, None], self.skill(condition.skill), self.null_skill)
        return token[:, None]

    def skill_bias(self, condition: MotionCondition) -> torch.Tensor:
        """[B, 1, d]: the skill embedding added to the noisy tokens (0 where dropped)."""
        bias = self.noisy_skill(condition.skill) * condition.skill_kept()[:, None]
        return bias[:, None]

    def past_tokens(self, condition: MotionCondition) -> torch.Tensor:
        tokens = self.past(condition.past) + self.past_position
        return torch.where(condition.keep_past[:, None, None], tokens, self.null_past + self.past_position)


class FastMotionDenoiser(nn.Module):
    def __init__(self, config: MotionConfig):
        super().__init__()
        self.config = config
        d = config.width
        self.embed = _Embeddings(config)
        if config.condition == "target":
            self.target = nn.Linear(TARGET_DIM, d)
        else:
            self.trajectory = nn.Linear(config.trajectory_dim, d)
        self.time = TimestepEmbedder(d)
        self.blocks = nn.ModuleList(Block(d, config.heads, config.ff, config.dropout, True) for _ in range(config.layers))
        self.norm = nn.LayerNorm(d)
        self.head = nn.Linear(d, config.feature_dim)

    def path_tokens(self, condition: MotionCondition) -> torch.Tensor:
        """What the motion follows: 45 trajectory tokens, or one target token. The target's
        entries are units and speeds of a few m/s, already of the size a linear embedding takes."""
        if self.config.condition == "target":
            return self.target(condition.target)[:, None]
        return self.trajectory(condition.trajectory) + self.embed.future_position

    def condition_tokens(self, condition: MotionCondition) -> torch.Tensor:
        return torch.cat([self.embed.skill_token(condition), self.path_tokens(condition),
                          self.embed.past_tokens(condition)], dim=1)

    def encode(self, condition: MotionCondition) -> EncodedCondition:
        """Run the condition tokens through the layers once; keep each layer's keys and values."""
        h = self.condition_tokens(condition)
        cache = []
        for block in self.blocks[:-1]:
            h, keys_values = block.forward_keeping(h)
            cache.append(keys_values)
        cache.append(self.blocks[-1].keys_values(h))   # the last block's output is not needed
        return EncodedCondition(condition, cache, self.embed.skill_bias(condition))

    def noisy_tokens(self, x_t: torch.Tensor, t: torch.Tensor, skill_bias: torch.Tensor) -> torch.Tensor:
        return self.embed.noisy(x_t) + self.embed.future_position + self.time(t)[:, None] + skill_bias

    def forward(self, x_t: torch.Tensor, t: torch.Tensor, condition) -> torch.Tensor:
        condition = encoded_rows(self, condition, x_t.shape[0])
        h = self.noisy_tokens(x_t, t, condition.skill_bias)
        for block, context in zip(self.blocks, condition.cache):
            h = block(h, context=context)
        return self.head(self.norm(h))

    def forward_full_sequence(self, x_t: torch.Tensor, t: torch.Tensor, condition: MotionCondition) -> torch.Tensor:
        """The same function as `forward` without a cache: all tokens in one sequence and an
        attention mask (condition rows may not see noisy columns). Slower; it shows the cache is
        exact."""
        c = self.condition_tokens(condition)
        h = torch.cat([c, self.noisy_tokens(x_t, t, self.embed.skill_bias(condition))], dim=1)
        n_c, n = c.shape[1], h.shape[1]
        allowed = torch.ones(n, n, dtype=torch.bool, device=h.device)
        allowed[:n_c, n_c:] = False
        for block in self.blocks:
            h = block(h, mask=allowed)
        return self.head(self.norm(h[:, n_c:]))


class PaperMotionDenoiser(nn.Module):
    def __init__(self, config: MotionConfig):
        super().__init__()
        self.config = config
        d = config.width
        self.embed = _Embeddings(config)
        self.trajectory_position = nn.Linear(2, d)
        self.trajectory_heading = nn.Linear(config.trajectory_dim - 2, d)
        self.time = TimestepEmbedder(d)
        tokens = 2 + 2 * config.future_frames + config.past_frames + config.future_frames
        self.position = nn.Parameter(torch.randn(tokens, d) * 0.02)
        self.blocks = nn.ModuleList(Block(d, config.heads, config.ff, config.dropout, False) for _ in range(config.layers))
        self.head = nn.Linear(d, config.feature_dim)

    def encode(self, condition: MotionCondition) -> EncodedCondition:
        """Only the condition embeddings can be kept: every layer mixes them with noisy tokens."""
        trajectory = condition.trajectory
        tokens = torch.cat([self.embed.skill_token(condition),
                            self.trajectory_position(trajectory[..., :2]) + self.embed.future_position,
                            self.trajectory_heading(trajectory[..., 2:]) + self.embed.future_position,
                            self.embed.past_tokens(condition)], dim=1)
        return EncodedCondition(condition, tokens, self.embed.skill_bias(condition))

    def forward(self, x_t: torch.Tensor, t: torch.Tensor, condition) -> torch.Tensor:
        condition = encoded_rows(self, condition, x_t.shape[0])
        noisy = self.embed.noisy(x_t) + self.embed.future_position + condition.skill_bias
        h = torch.cat([self.time(t)[:, None], condition.cache, noisy], dim=1) + self.position
        for block in self.blocks:
            h = block(h)
        return self.head(h[:, -self.config.future_frames:])


def build_motion_denoiser(config: MotionConfig) -> nn.Module:
    if config.condition not in CONDITIONS:
        raise ValueError(f"unknown motion condition {config.condition!r}; use one of {CONDITIONS}")
    if config.condition == "target" and config.architecture != "fast":
        raise ValueError("the target condition (the CM baseline) is built on the fast architecture only")
    if config.architecture == "fast":
        return FastMotionDenoiser(config)
    if config.architecture == "paper":
        return PaperMotionDenoiser(config)
    raise ValueError(f"unknown motion architecture {config.architecture!r}; use 'fast' or 'paper'")
