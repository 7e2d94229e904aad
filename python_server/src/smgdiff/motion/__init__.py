"""The per-frame motion representation: layout, clip container, contacts, features, frames."""
from .layout import FEATURE_DIM, Slices
from .clip import Clip
from .features import ContactParams, encode_clip, decode_features, ball_control_weight
from .canonical import Anchor, to_canonical, to_world

__all__ = ["FEATURE_DIM", "Slices", "Clip", "ContactParams", "encode_clip", "decode_features",
           "ball_control_weight", "Anchor", "to_canonical", "to_world"]
