"""ControlFeel: the parameters a designer tunes to make control feel right, changeable live."""
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from ..errors import UserError
from ..skills import SKILLS


_SHOT_SETTLE = 0.5   # seconds after the strike the run takes to settle to its last speed


def _default_speeds() -> dict:
    # (speed at the lightest press, speed at full press), m/s. Dribbling and tricks are slower
    # than free running; standing never moves the root.
    return {"dribble": (1.0, 5.5), "trick": (0.8, 3.0), "shoot": (1.5, 4.0),
            "stand": (0.0, 0.0), "celebrate": (1.5, 5.0), "move": (1.2, 7.0)}


@dataclass
class ControlFeel:
    speeds: dict = field(default_factory=_default_speeds)
    """Per skill, (slowest, fastest) speed in m/s for a press of intensity just above zero and 1."""
    intensity_curve: float = 1.5
    """Speed follows intensity**curve between the two speeds: above 1, light presses stay gentle."""
    intensity_deadzone: float = 0.05
    """Intensities below this mean no movement (stick noise, a key just released)."""
    acceleration: float = 4.5
    """m/s^2 the wished path speeds up with; higher feels snappier, lower heavier."""
    deceleration: float = 6.5
    """m/s^2 the wished path brakes with when the input lets go or reverses."""
    turn_rate: float = 4.0
    """rad/s the wished direction may turn: how quickly the player answers a new direction."""
    waypoint_horizon: float = 1.5
    """Seconds ahead the wished path is followed; beyond it the path holds its last point."""
    hfte_bias: float = 0.4
    """HFTE position blend: future point i follows the new wish by 1 - (1 - i/45)**bias. Smaller
    hands over to the new trajectory later (smoother); CAMDM's demo uses 0.7."""
    hfte_heading_exponent: float = 2.2
    """The same blend for headings; the larger exponent hands facing over sooner than position."""
    apply_frames: int = 15
    """Frames played from each generation before the next (4-30). Fewer: more responsive, more
    generations per second."""
    regenerate_angle: float = 0.8
    """A direction change of more than this many radians regenerates at once."""
    regenerate_intensity: float = 0.4
    """An intensity jump of more than this regenerates at once."""
    skill_switch: str = "immediate"
    """"immediate": a new skill regenerates at once; "next": it waits for the next generation."""
    shot_brake: float = 1.0
    """Seconds a shot's run brakes for, from the moment the shot begins (or the ball comes into
    reach) to the strike (the built-in data's shots: the run slows over about a second before it)."""
    shot_strike_speed: float = 0.35
    """The run's speed at the strike, as a share of the press's speed (the data: 0.37); it eases
    to two thirds of that over the next half second and holds while shoot stays pressed."""

    def __post_init__(self):
        self.validate()

    def validate(self):
        unknown = set(self.speeds) - set(SKILLS)
        if unknown:
            raise UserError(f"ControlFeel.speeds has unknown skills {sorted(unknown)}; skills are {list(SKILLS)}")
        for skill, pair in self.speeds.items():
            if len(pair) != 2 or not 0 <= pair[0] <= pair[1] <= 12:
                raise UserError(f"ControlFeel.speeds[{skill!r}] must be (slowest, fastest) with "
                                f"0 <= slowest <= fastest <= 12 m/s, got {pair}")
        if not 4 <= self.apply_frames <= 30:
            raise UserError(f"ControlFeel.apply_frames must be 4-30, got {self.apply_frames}")
        if self.skill_switch not in ("immediate", "next"):
            raise UserError(f"ControlFeel.skill_switch must be 'immediate' or 'next', got {self.skill_switch!r}")
        if not 0 <= self.shot_strike_speed <= 1:
            raise UserError(f"ControlFeel.shot_strike_speed must be 0-1 (a share of the press's speed), "
                            f"got {self.shot_strike_speed}")
        for name in ("acceleration", "deceleration", "turn_rate", "waypoint_horizon", "hfte_bias",
                     "hfte_heading_exponent", "intensity_curve", "shot_brake"):
            if not getattr(self, name) > 0:
                raise UserError(f"ControlFeel.{name} must be positive, got {getattr(self, name)}")

    def speed(self, skill: str, intensity: float) -> float:
        """Target speed (m/s) of a press."""
        if intensity < self.intensity_deadzone:
            return 0.0
        slowest, fastest = self.speeds[skill]
        return slowest + (fastest - slowest) * min(intensity, 1.0) ** self.intensity_curve

    def shot_speed_share(self, seconds: np.ndarray) -> np.ndarray:
        """The share of the press's speed a shot's run holds `seconds` after the shot began: from
        1 down to shot_strike_speed at the strike (shot_brake seconds in), then to two thirds of
        that over half a second. A shot is a run that brakes into the strike: the model strikes
        when the path it is given slows, and a path that keeps its speed is a dribble."""
        t = np.asarray(seconds, np.float64)
        strike = self.shot_strike_speed
        braking = 1.0 - (1.0 - strike) * np.clip(t / self.shot_brake, 0.0, 1.0)
        after = strike * (1.0 - np.clip((t - self.shot_brake) / _SHOT_SETTLE, 0.0, 1.0) / 3.0)
        return np.where(t <= self.shot_brake, braking, after)

    def updated(self, changes: dict) -> "ControlFeel":
        """A copy with `changes` applied (the live `config` message); unknown fields are refused."""
        names = {f.name for f in fields(self)}
        unknown = set(changes) - names
        if unknown:
            raise UserError(f"unknown ControlFeel fields {sorted(unknown)}; fields are {sorted(names)}")
        values = asdict(self)
        if "speeds" in changes:
            values["speeds"] = {**values["speeds"], **{k: tuple(v) for k, v in changes["speeds"].items()}}
        values.update({k: v for k, v in changes.items() if k != "speeds"})
        return ControlFeel(**values)

    def to_dict(self) -> dict:
        return asdict(self)
