"""Recorded input streams (PROTOCOL.md section 8): a header line, then one timed event a line.

Events carry protocol messages without `type` and `seq`; they are read through the protocol's
own message definitions, so a recording accepts exactly what a live client may send.
"""
import json
from dataclasses import dataclass
from pathlib import Path

from ..atomic import atomic_path
from ..errors import UserError
from .protocol import (CLIENT_MESSAGES, SEED, VERSION_FORM, Bool, Config, Control, FeelChanges, Float, Int,
                       ListOf, Nested, Ping, ProtocolError, Reset, Str, Welcome, from_fields, major,
                       parse, to_fields, wire)

FORMAT = "smgdiff-recording"
RECORDING_VERSION = "1.1"          # 1.1: a control event may carry new_ball (protocol 1.2)
EVENT_KINDS = ("control", "config", "reset", "ping")


class RecordingError(UserError):
    """A recording that cannot be read: says which file and line, and what to change there."""


@dataclass(kw_only=True)
class Expect:
    """What the server must offer before a replay starts."""
    protocol: str | None = wire(Str(pattern=VERSION_FORM), default=None)
    fps: int | None = wire(Int(1, 1000), default=None)
    skills: tuple[str, ...] | None = wire(ListOf(Str()), default=None)


@dataclass(kw_only=True)
class Assertions:
    """What the replayed frames must satisfy (each checked only when given)."""
    finite: bool | None = wire(Bool(), default=None)
    min_height_m: float | None = wire(Float(), default=None)
    max_tick_p99_ms: float | None = wire(Float(0.0), default=None)
    max_foot_slide: float | None = wire(Float(0.0), default=None)
    max_contact_distance_m: float | None = wire(Float(0.0), default=None)
    skills_played: tuple[str, ...] | None = wire(ListOf(Str()), default=None)
    min_travel_m: float | None = wire(Float(0.0), default=None)
    # the fastest the ball flies while a shot is played or within a second after: a shot strikes
    min_shot_ball_speed_m_s: float | None = wire(Float(0.0), default=None)
    # the evaluation's ball physics checks (smgdiff.motion.ball_checks) on the served ball: frames
    # whose ball velocity changes with no foot at it, the largest distance of a free flight from
    # its ballistic path, and the strongest strike's release speed and the bend of its flight
    max_ghost_touches: int | None = wire(Int(0, 1_000_000), default=None)
    max_flight_deviation_m: float | None = wire(Float(0.0), default=None)
    min_strike_speed_m_s: float | None = wire(Float(0.0), default=None)
    max_strike_bend_deg: float | None = wire(Float(0.0), default=None)
    # balls (between resets and new balls) struck at min_strike_speed_m_s or faster (any strike without it)
    min_strikes: int | None = wire(Int(0, 1_000_000), default=None)


@dataclass(kw_only=True)
class Header:
    format: str = wire(Str(choices=(FORMAT,)))
    version: str = wire(Str(pattern=VERSION_FORM))
    name: str | None = wire(Str(), default=None)
    created: str | None = wire(Str(), default=None)
    client: str | None = wire(Str(), default=None)
    seed: int = wire(SEED)
    feel: dict | None = wire(FeelChanges(), default=None)
    expect: Expect | None = wire(Nested(Expect), default=None)
    assertions: Assertions | None = wire(Nested(Assertions), default=None)


@dataclass
class Event:
    t: float                               # seconds since the recording started
    message: Control | Config | Reset | Ping


@dataclass
class Recording:
    header: Header
    events: list[Event]


def unmet_expectations(expect: Expect | None, welcome: Welcome) -> list[str]:
    """What the server's welcome lacks of a recording's `expect`, in words (empty: all met)."""
    if expect is None:
        return []
    unmet = []
    if expect.protocol is not None and major(expect.protocol) != major(welcome.version):
        unmet.append(f"protocol {expect.protocol} expected, the server speaks {welcome.version}")
    if expect.fps is not None and expect.fps != welcome.fps:
        unmet.append(f"{expect.fps} fps expected, the server plays {welcome.fps}")
    missing = [skill for skill in expect.skills or () if skill not in welcome.skills]
    if missing:
        unmet.append(f"skills {missing} expected, the server offers {list(welcome.skills)}")
    return unmet


def _refuse_constant(name):
    raise ValueError(f"{name} is not a number a recording may hold")


def _json_line(text: str, where: str):
    try:
        return json.loads(text, parse_constant=_refuse_constant)
    except ValueError as error:
        raise RecordingError(f"{where}: not a JSON line ({error})") from None


def _event_message(kind: str, body: dict, t: float):
    """The wire map an event stands for (replay numbers seq; a control's time is its t)."""
    if kind == "config":
        return {"type": "config", "seq": 0, "feel": body}
    timed = {"time": t} if kind in ("control", "ping") else {}
    return {**body, "type": kind, "seq": 0, **timed}


def _read_event(value, where: str, earliest: float) -> Event:
    if type(value) is not dict:
        raise RecordingError(f"{where}: an event must be a JSON object like {{\"t\": 0.5, \"control\": {{...}}}}")
    kinds = [kind for kind in EVENT_KINDS if kind in value]
    if len(kinds) != 1:
        raise RecordingError(f"{where}: an event must hold exactly one of {list(EVENT_KINDS)}, "
                             f"found {kinds or 'none'}")
    kind = kinds[0]
    try:
        t = Float(0.0).decode(value.get("t"), "t")
        if type(value[kind]) is not dict:
            raise ProtocolError("bad_message", f"{kind} must be a JSON object")
        message = parse(_event_message(kind, value[kind], t), CLIENT_MESSAGES)
    except ProtocolError as error:
        raise RecordingError(f"{where}: {error.message}") from None
    if t < earliest:
        raise RecordingError(f"{where}: t = {t} is earlier than the event before ({earliest}); "
                             "events must be in time order")
    return Event(t, message)


def _read_header(value, where: str) -> Header:
    if type(value) is not dict or value.get("format") != FORMAT:
        raise RecordingError(f"{where}: the first line must be the header, a JSON object with "
                             f"\"format\": \"{FORMAT}\"")
    try:
        header = from_fields(Header, value, "header")
    except ProtocolError as error:
        raise RecordingError(f"{where}: {error.message}") from None
    if major(header.version) != major(RECORDING_VERSION):
        raise RecordingError(f"{where}: recording format {header.version}; this smgdiff reads "
                             f"{major(RECORDING_VERSION)}.x")
    # An assertion replay does not know cannot be checked: a typo must not pass silently.
    known = {name for name in Assertions.__dataclass_fields__}
    unknown = sorted(set(value.get("assertions") or {}) - known)
    if unknown:
        raise RecordingError(f"{where}: unknown assertions {unknown}; known are {sorted(known)}")
    return header


def read_recording(path) -> Recording:
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as error:
        raise RecordingError(f"cannot read recording {path}: {error}") from None
    numbered = [(number, line) for number, line in enumerate(lines, 1) if line.strip()]
    if not numbered:
        raise RecordingError(f"{path} is empty; a recording starts with a header line (PROTOCOL.md section 8)")
    number, line = numbered[0]
    header = _read_header(_json_line(line, f"{path}:{number}"), f"{path}:{number}")
    events, earliest = [], 0.0
    for number, line in numbered[1:]:
        where = f"{path}:{number}"
        event = _read_event(_json_line(line, where), where, earliest)
        events.append(event)
        earliest = event.t
    return Recording(header, events)


def event_line(event: Event) -> dict:
    message = event.message
    body = message.feel if isinstance(message, Config) else {
        key: value for key, value in to_fields(message).items() if key not in ("seq", "time")}
    return {"t": event.t, message.TYPE: body}


def write_recording(path, recording: Recording) -> None:
    lines = [to_fields(recording.header)] + [event_line(event) for event in recording.events]
    with atomic_path(path) as temporary:
        temporary.write_text("".join(json.dumps(line, allow_nan=False) + "\n" for line in lines), encoding="utf-8")
