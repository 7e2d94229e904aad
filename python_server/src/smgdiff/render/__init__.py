"""Pictures of motion: stick figures with the ball, as GIF animations and PNG frame strips."""
from .figure import Scene, Track
from .output import render_frames

__all__ = ["Scene", "Track", "render_frames"]
