"""ControlFeel: the parameters a designer tunes to make control feel right, changeable live."""
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from ..errors import UserError
from ..motion.played_ball import OUT_OF_PLAY_DISTANCE
from ..skills import SKILL_TABLE, SKILLS


_SHOT_SETTLE = 0.5   # seconds after the strike the run takes to settle to its last speed
MAX_SPEED = 12.0     # m/s, the fastest any skill's run may be asked to go


def _default_speeds() -> dict:
    # (speed at the lightest press, speed at full press), m/s: each skill's, from the skill table.
    return {skill.name: skill.speeds for skill in SKILL_TABLE}


def tunable(default, low, high, unit: str, help: str, since: str = "1.0"):
    """A ControlFeel field with the range the server accepts (inclusive) and its help: the one
    definition the checks, `welcome.feel_schema` and every client's sliders come from. `since`
    is the protocol version that added the field (PROTOCOL.md section 1): a server older than it
    refuses the field with `bad_config`, so a client leaves it out of what it sends such a server
    (the Unity client's built-in schema carries it, unity_client/tools/builtins.py)."""
    return field(default=default, metadata={"min": low, "max": high, "unit": unit, "help": help, "since": since})


@dataclass
class ControlFeel:
    speeds: dict = field(default_factory=_default_speeds, metadata={
        "min": 0.0, "max": MAX_SPEED, "unit": "m/s",
        "help": "Per skill, (slowest, fastest) speed for a press of intensity just above zero and 1."})
    intensity_curve: float = tunable(1.5, 0.2, 4.0, "", (
        "Speed follows intensity**curve between the two speeds: above 1, light presses stay gentle."))
    intensity_deadzone: float = tunable(0.05, 0.0, 0.5, "", (
        "Intensities below this mean no movement (stick noise, a key just released)."))
    acceleration: float = tunable(4.5, 0.5, 20.0, "m/s^2", (
        "How fast the wished path speeds up: higher feels snappier, lower heavier."))
    deceleration: float = tunable(6.5, 0.5, 30.0, "m/s^2", (
        "How fast the wished path brakes when the input lets go or reverses."))
    turn_rate: float = tunable(4.0, 0.5, 20.0, "rad/s", (
        "How fast the wished direction may turn: how quickly the player answers a new direction."))
    # At most one generation's 45 frames: the model sees no further ahead.
    waypoint_horizon: float = tunable(1.5, 0.2, 1.5, "s", (
        "How far ahead the wished path is followed; beyond it the path holds its last point."))
    hfte_bias: float = tunable(0.4, 0.05, 2.0, "", (
        "HFTE position blend: future point i follows the new wish by 1 - (1 - i/45)**bias. Smaller "
        "hands over to the new trajectory later (smoother); CAMDM's demo uses 0.7."))
    hfte_heading_exponent: float = tunable(2.2, 0.2, 5.0, "", (
        "The same blend for headings; the larger exponent hands facing over sooner than position."))
    apply_frames: int = tunable(15, 4, 30, "frames", (
        "Frames played from each generation before the next. Fewer: more responsive, more "
        "generations per second."))
    regenerate_angle: float = tunable(0.8, 0.1, 3.2, "rad", (
        "A direction change of more than this regenerates at once."))
    regenerate_intensity: float = tunable(0.4, 0.05, 1.0, "", (
        "An intensity jump of more than this regenerates at once."))
    skill_switch: str = field(default="immediate", metadata={"options": ("immediate", "next"), "help": (
        '"immediate": a new skill regenerates at once; "next": it waits for the next generation.')})
    shot_brake: float = tunable(1.0, 0.2, 3.0, "s", (
        "How long a shot's run brakes, from the moment the shot begins (or the ball comes into "
        "reach) to the strike (the built-in data's shots slow over about a second before it)."))
    shot_strike_speed: float = tunable(0.35, 0.0, 1.0, "", (
        "The run's speed at the strike, as a share of the press's speed (the data: 0.37); it eases "
        "to two thirds of that over the next half second and holds while shoot stays pressed."))
    # "off" by default so that a session, a client or a recording made before the field existed
    # plays exactly as it did; the interactive clients (web page, Unity) ask for "auto".
    ball_return: str = field(default="off", metadata={"options": ("off", "auto"), "since": "1.2", "help": (
        '"auto": once the ball has been out of play for ball_return_delay (at rest out of reach, or '
        f"on the pitch coming to rest over {OUT_OF_PLAY_DISTANCE:.0f} m away, as a shot's ball once it "
        'lands), a new ball is put at the feet; "off": a new ball only when the client asks '
        "(control.new_ball).")})
    ball_return_delay: float = tunable(1.0, 0.0, 10.0, "s", (
        'With ball_return "auto": how long the ball must be out of play before a new one is put at '
        "the feet."), since="1.2")

    def __post_init__(self):
        self.validate()

    def validate(self):
        """Every value inside its schema range (a refusal names the field and the range)."""
        unknown = set(self.speeds) - set(SKILLS)
        if unknown:
            raise UserError(f"ControlFeel.speeds has unknown skills {sorted(unknown)}; skills are {list(SKILLS)}")
        for skill, pair in self.speeds.items():
            if len(pair) != 2 or not 0 <= pair[0] <= pair[1] <= MAX_SPEED:
                raise UserError(f"ControlFeel.speeds[{skill!r}] must be (slowest, fastest) with "
                                f"0 <= slowest <= fastest <= {MAX_SPEED:g} m/s, got {pair}")
        for spec in fields(self):
            value, meta = getattr(self, spec.name), spec.metadata
            if "options" in meta and value not in meta["options"]:
                raise UserError(f"ControlFeel.{spec.name} must be one of {list(meta['options'])}, got {value!r}")
            if spec.name != "speeds" and "min" in meta and not meta["min"] <= value <= meta["max"]:
                unit = f" {meta['unit']}" if meta["unit"] else ""
                raise UserError(f"ControlFeel.{spec.name} must be {meta['min']:g}-{meta['max']:g}{unit}, got {value}")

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


def feel_since() -> dict:
    """{field name: the protocol version that added it} ("1.0" for the first fields)."""
    return {spec.name: spec.metadata.get("since", "1.0") for spec in fields(ControlFeel)}


def feel_schema() -> list[dict]:
    """Every ControlFeel field as `welcome.feel_schema` describes it (PROTOCOL.md section 6),
    in declaration order: name, type, unit, range or options, default and help."""
    kinds = {float: "float", int: "int", str: "str", dict: "speeds"}
    defaults = ControlFeel().to_dict()
    schema = []
    for spec in fields(ControlFeel):
        meta = spec.metadata
        entry = {"name": spec.name, "type": kinds[spec.type]}
        if meta.get("unit"):
            entry["unit"] = meta["unit"]
        if "min" in meta:
            entry["min"], entry["max"] = float(meta["min"]), float(meta["max"])
        if "options" in meta:
            entry["options"] = list(meta["options"])
        default = defaults[spec.name]
        entry["default"] = {k: list(v) for k, v in default.items()} if isinstance(default, dict) else default
        entry["help"] = meta["help"]
        schema.append(entry)
    return schema
