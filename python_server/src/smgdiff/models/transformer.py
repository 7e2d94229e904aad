"""Transformer pieces shared by the trajectory model and the motion denoiser.

Attention takes the keys and values of extra context tokens, so a stream of tokens can attend to
a cached condition without the condition attending back: that is what makes the motion
denoiser's condition encoding reusable across denoising steps.
"""
import math
from dataclasses import asdict, dataclass

import torch
import torch.nn.functional as F
from torch import nn


@dataclass
class TransformerConfig:
    """Sizes both stages share; each model's config adds its own fields."""

    width: int = 128
    layers: int = 4
    heads: int = 4
    ff: int = 512
    dropout: float = 0.1
    past_frames: int = 10
    future_frames: int = 45

    def to_dict(self) -> dict:
        return asdict(self)


class Attention(nn.Module):
    def __init__(self, width: int, heads: int, dropout: float):
        super().__init__()
        self.heads = heads
        self.qkv = nn.Linear(width, 3 * width)
        self.out = nn.Linear(width, width)
        self.dropout = dropout

    def split(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """[B, N, D] -> q, k, v as [B, heads, N, D / heads]."""
        b, n, _ = x.shape
        return self.qkv(x).view(b, n, 3, self.heads, -1).permute(2, 0, 3, 1, 4).unbind(0)

    def forward(self, x: torch.Tensor, context: tuple | None = None, mask: torch.Tensor | None = None):
        return self.attend(*self.split(x), context, mask)

    def attend(self, q: torch.Tensor, k: torch.Tensor, v: torch.Tensor, context: tuple | None = None,
               mask: torch.Tensor | None = None) -> torch.Tensor:
        """The attention of queries q over keys k and values v (from `split`), after the context's."""
        if context is not None:
            k, v = torch.cat([context[0], k], dim=2), torch.cat([context[1], v], dim=2)
        if self.training and self.dropout > 0:
            y = dropout_attention(q, k, v, mask, self.dropout)
        else:
            y = F.scaled_dot_product_attention(q, k, v, attn_mask=mask)
        return self.out(y.transpose(1, 2).flatten(2))


def dropout_attention(q: torch.Tensor, k: torch.Tensor, v: torch.Tensor, mask: torch.Tensor | None,
                      dropout: float) -> torch.Tensor:
    """Scaled dot-product attention with dropout on the weights, written out: what
    F.scaled_dot_product_attention computes in training, without its guard against rows that
    mask every key (none of ours does), which costs a tenth of a CPU training step. mask: bool,
    True where a query may attend to a key."""
    scores = (q * q.shape[-1] ** -0.5) @ k.transpose(-2, -1)
    if mask is not None:
        scores = scores.masked_fill(~mask, float("-inf"))
    return F.dropout(scores.softmax(dim=-1), dropout, training=True) @ v


class Block(nn.Module):
    """Self-attention + MLP. `norm_first` picks pre-LN (stable for small fast models) or post-LN
    (the authors' choice)."""

    def __init__(self, width: int, heads: int, ff: int, dropout: float, norm_first: bool):
        super().__init__()
        self.attention = Attention(width, heads, dropout)
        self.mlp = nn.Sequential(nn.Linear(width, ff), nn.GELU(), nn.Linear(ff, width))
        self.norm1, self.norm2 = nn.LayerNorm(width), nn.LayerNorm(width)
        self.drop = nn.Dropout(dropout)
        self.norm_first = norm_first

    def attention_input(self, x: torch.Tensor) -> torch.Tensor:
        return self.norm1(x) if self.norm_first else x

    def forward(self, x: torch.Tensor, context: tuple | None = None, mask: torch.Tensor | None = None):
        return self.forward_keeping(x, context, mask)[0]

    def forward_keeping(self, x: torch.Tensor, context: tuple | None = None,
                        mask: torch.Tensor | None = None) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor]]:
        """(forward(x), keys_values(x)) from one projection of x."""
        q, k, v = self.attention.split(self.attention_input(x))
        attended = self.drop(self.attention.attend(q, k, v, context, mask))
        if self.norm_first:
            x = x + attended
            return x + self.drop(self.mlp(self.norm2(x))), (k, v)
        x = self.norm1(x + attended)
        return self.norm2(x + self.drop(self.mlp(x))), (k, v)

    def keys_values(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Keys and values this block's attention makes from tokens x (for a cache)."""
        _, k, v = self.attention.split(self.attention_input(x))
        return k, v


def timestep_embedding(t: torch.Tensor, width: int) -> torch.Tensor:
    """Sinusoidal embedding of integer steps [B] -> [B, width]."""
    half = width // 2
    frequencies = torch.exp(-math.log(10000.0) * torch.arange(half, device=t.device, dtype=torch.float32) / half)
    angles = t.float()[:, None] * frequencies[None]
    return torch.cat([torch.sin(angles), torch.cos(angles)], dim=-1)


class TimestepEmbedder(nn.Module):
    def __init__(self, width: int):
        super().__init__()
        self.width = width
        self.mlp = nn.Sequential(nn.Linear(width, width), nn.SiLU(), nn.Linear(width, width))

    def forward(self, t: torch.Tensor) -> torch.Tensor:
        return self.mlp(timestep_embedding(t, self.width))
