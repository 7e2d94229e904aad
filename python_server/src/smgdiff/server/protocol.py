"""The wire protocol (protocol/PROTOCOL.md): msgpack codec, TCP framing, and every message.

Each message is a dataclass whose fields carry their wire kind (`wire(kind)`): that one
declaration drives encoding (key order = field order = the canonical order of PROTOCOL.md),
decoding with validation, the Python client, the recording format and the test vectors.
A field with a default is optional on the wire; it is left out when its value is None.
"""
import dataclasses
import math
import re
import struct
import typing
from dataclasses import dataclass, field
from typing import ClassVar

import msgpack
import numpy as np

from ..control.feel import ControlFeel, feel_schema
from ..motion.clip import BALL_RADIUS, FPS
from ..skeleton import JOINT_NAMES, PARENTS, REST_OFFSETS
from ..skills import SKILLS, skill_table

VERSION = "1.2"                     # 1.1: welcome.feel_schema; 1.2: control.new_ball, frames.new_balls, welcome.skill_table
MAX_MESSAGE_BYTES = 1 << 20         # client to server, per message
MAX_SESSIONS = 64
MAX_PENDING = 64                    # TCP and WebSocket connections open without a session (no hello yet)
IDLE_TIMEOUT_S = 30.0
TOKEN_BURST = 10                    # wrong tokens a client address may send at once ...
TOKEN_RETRY_S = 2.0                 # ... then one per this many seconds (a hello meanwhile: rate_limited)
MAX_FRAMES_PER_CONTROL = 45         # one generation; fixed by the model, not an option
MAX_CLIENT_NAME_BYTES = 128
MAX_ID_BYTES = 256                  # tokens and session ids
MAX_ERROR_MESSAGE_BYTES = 1024     # an error's message, so no reply grows with what it refuses
MAX_FEEL_DEPTH = 4                  # nesting of a feel map (speeds -> skill -> pair is 3)

# code -> fatal (too_large is fatal on TCP only: the server decides there).
ERROR_CODES = {
    "bad_msgpack": False, "bad_message": False, "unknown_type": False, "unknown_skill": False,
    "no_session": False, "already_open": False, "bad_config": False, "version_mismatch": True,
    "unauthorized": True, "server_full": True, "too_large": False, "idle_timeout": True,
    "internal": False, "not_reading": True,
    "shutting_down": True, "rate_limited": False, "worker_failed": True,
}


class ProtocolError(Exception):
    """A message the receiver cannot act on: `code` is one of ERROR_CODES, `message` says what
    was wrong in words a person can act on, `seq` is the seq of the message when it was read."""

    def __init__(self, code: str, message: str, seq: int | None = None):
        assert code in ERROR_CODES, code
        super().__init__(f"{code}: {message}")
        self.code, self.message, self.seq = code, message, seq


class FramingError(ProtocolError):
    """The TCP byte stream cannot be trusted any more: the connection must close."""


# ---------------------------------------------------------------------------------------------
# msgpack codec

def encode(message: dict) -> bytes:
    """Canonical msgpack bytes of a message dict (section 3): shortest ints, float64 floats,
    str and bin types, keys in the dict's order."""
    return msgpack.packb(message, use_bin_type=True, use_single_float=False)


def decode(payload: bytes) -> dict:
    """One msgpack map from `payload`. Length limits are bounded by the payload itself, so a
    short hostile message cannot make the decoder allocate much."""
    size = len(payload)
    try:
        value = msgpack.unpackb(payload, raw=False, strict_map_key=True, use_list=True,
                                max_str_len=size, max_bin_len=size, max_array_len=size,
                                max_map_len=size // 2, max_ext_len=0)
    except (ValueError, TypeError, msgpack.UnpackException) as error:
        raise ProtocolError("bad_msgpack", "the message is not one msgpack value "
                            f"({str(error) or 'bytes no msgpack encoder writes'})") from None
    if not isinstance(value, dict):
        raise ProtocolError("bad_msgpack", f"a message must be a msgpack map, got {type_name(value)}")
    return value


def type_name(value) -> str:
    names = {bool: "bool", int: "int", float: "float", str: "str", bytes: "bin", list: "array",
             dict: "map", type(None): "nil"}
    return names.get(type(value), type(value).__name__)


# ---------------------------------------------------------------------------------------------
# TCP framing: a 4-byte little-endian length, then that many bytes

LENGTH_PREFIX = struct.Struct("<I")


def frame(payload: bytes) -> bytes:
    if not payload:
        raise ValueError("an empty payload cannot be framed: N = 0 is not a valid message")
    return LENGTH_PREFIX.pack(len(payload)) + payload


class FrameReader:
    """Turns TCP reads into whole messages, however the stream is split across reads."""

    def __init__(self, max_message_bytes: int = MAX_MESSAGE_BYTES):
        self.max_message_bytes = max_message_bytes
        self._buffer = bytearray()
        self._broken: FramingError | None = None

    @property
    def broken(self) -> bool:
        return self._broken is not None

    @property
    def buffered(self) -> int:
        """Bytes held for a message not yet complete."""
        return len(self._buffer)

    def feed(self, data: bytes) -> list[bytes]:
        """The messages completed by `data`. Raises FramingError for a length prefix of 0 or over
        the limit; the reader then stays broken (the connection must be closed)."""
        if self._broken:
            raise self._broken
        self._buffer += data
        payloads = []
        while len(self._buffer) >= LENGTH_PREFIX.size:
            (length,) = LENGTH_PREFIX.unpack_from(self._buffer)
            if length == 0 or length > self.max_message_bytes:
                self._buffer.clear()
                self._broken = FramingError(
                    "too_large" if length else "bad_message",
                    f"TCP length prefix {length} is over the limit of {self.max_message_bytes} bytes "
                    "(is the prefix 4 bytes little-endian?)" if length else
                    "TCP length prefix 0: every message has at least one byte, so the framing is lost")
                raise self._broken
            end = LENGTH_PREFIX.size + length
            if len(self._buffer) < end:
                break
            payloads.append(bytes(self._buffer[LENGTH_PREFIX.size:end]))
            del self._buffer[:end]
        return payloads


# ---------------------------------------------------------------------------------------------
# Wire kinds: how one field is checked on the way in and written on the way out

def _bad(path: str, expected: str, value) -> ProtocolError:
    return ProtocolError("bad_message", f"{path} must be {expected}, got {_shown(value)}")


def _shown(value) -> str:
    if isinstance(value, (bool, int, float)) or value is None:
        return f"{type_name(value)} {value!r}"
    if isinstance(value, str):
        return f"str {value[:40]!r}"
    return type_name(value)


class Int:
    def __init__(self, lowest: int, highest: int):
        self.lowest, self.highest = lowest, highest

    def decode(self, value, path):
        # bool is an int in Python but not on the wire: true is not 1.
        if type(value) is not int:
            raise _bad(path, "an int", value)
        if not self.lowest <= value <= self.highest:
            raise _bad(path, f"in {self.lowest} .. {self.highest}", value)
        return value

    def encode(self, value):
        return int(value)


class Float:
    """Any finite msgpack number (an int is accepted where a float is asked for)."""

    def __init__(self, lowest: float = -math.inf, highest: float = math.inf):
        self.lowest, self.highest = lowest, highest

    def decode(self, value, path):
        if type(value) not in (int, float):
            raise _bad(path, "a number", value)
        if not math.isfinite(value):
            raise _bad(path, "finite (NaN and infinity are refused)", value)
        if not self.lowest <= value <= self.highest:
            raise _bad(path, f"in {self.lowest} .. {self.highest}", value)
        return float(value)

    def encode(self, value):
        return float(value)


class Str:
    def __init__(self, max_bytes: int | None = None, choices: tuple | None = None,
                 choice_code: str = "bad_message", pattern: tuple[str, str] | None = None):
        """`pattern`: (regular expression, the form it asks for in words)."""
        self.max_bytes, self.choices, self.choice_code = max_bytes, choices, choice_code
        self.pattern, self.form = (re.compile(pattern[0]), pattern[1]) if pattern else (None, None)

    def decode(self, value, path):
        if type(value) is not str:
            raise _bad(path, "a str", value)
        if self.max_bytes is not None and len(value.encode()) > self.max_bytes:
            raise _bad(path, f"at most {self.max_bytes} bytes", value)
        if self.pattern and not self.pattern.fullmatch(value):
            raise _bad(path, self.form, value)
        if self.choices is not None and value not in self.choices:
            raise ProtocolError(self.choice_code, f"{path} {value[:40]!r} is not one of {list(self.choices)}")
        return value

    def encode(self, value):
        return str(value)


class Token(Str):
    """hello.token: any wrong one, of whatever type or size, is `unauthorized` (fatal), so a
    connection cannot try tokens without limit behind non-fatal type errors."""

    def __init__(self):
        super().__init__(max_bytes=MAX_ID_BYTES)

    def decode(self, value, path):
        try:
            return super().decode(value, path)
        except ProtocolError:
            raise ProtocolError("unauthorized", f"{path} must be the server's token (a str); got "
                                f"{type_name(value)}") from None


class Bool:
    def decode(self, value, path):
        if type(value) is not bool:
            raise _bad(path, "a bool", value)
        return value

    def encode(self, value):
        return bool(value)


class Nullable:
    def __init__(self, inner):
        self.inner = inner

    def decode(self, value, path):
        return None if value is None else self.inner.decode(value, path)

    def encode(self, value):
        return None if value is None else self.inner.encode(value)


class ListOf:
    def __init__(self, inner, length: int | None = None):
        self.inner, self.length = inner, length

    def decode(self, value, path):
        if type(value) is not list or (self.length is not None and len(value) != self.length):
            count = f" of {self.length}" if self.length is not None else ""
            raise _bad(path, f"an array{count}", value if type(value) is not list else f"{len(value)} items")
        return tuple(self.inner.decode(item, f"{path}[{i}]") for i, item in enumerate(value))

    def encode(self, value):
        return [self.inner.encode(item) for item in value]


class Floats:
    """A float array: {"shape": [...], "data": bin of little-endian float32}. `shape` None
    entries match any length."""

    def __init__(self, *shape: int | None):
        self.shape = shape

    def decode(self, value, path):
        if type(value) is not dict or type(value.get("shape")) is not list or type(value.get("data")) is not bytes:
            raise _bad(path, "a float array {shape: [..], data: bin}", value)
        shape = value["shape"]
        if len(shape) != len(self.shape) or any(type(d) is not int or d < 0 for d in shape) or any(
                want is not None and d != want for d, want in zip(shape, self.shape)):
            wanted = ", ".join("n" if d is None else str(d) for d in self.shape)
            raise ProtocolError("bad_message", f"{path} must have shape [{wanted}], got {shape}")
        if len(value["data"]) != 4 * math.prod(shape):
            raise ProtocolError("bad_message", f"{path} has {len(value['data'])} data bytes; shape {shape} "
                                f"needs {4 * math.prod(shape)}")
        return np.frombuffer(value["data"], dtype="<f4").reshape(shape).astype(np.float32)

    def encode(self, value):
        array = np.ascontiguousarray(value, dtype="<f4")
        return {"shape": list(array.shape), "data": array.tobytes()}


def _plain(value, path, depth):
    """A JSON-like value with str keys and finite numbers, as msgpack-ready plain data."""
    if depth > MAX_FEEL_DEPTH:
        raise ProtocolError("bad_message", f"{path} is nested more than {MAX_FEEL_DEPTH} levels deep")
    if isinstance(value, dict):
        for key in value:
            if type(key) is not str:
                raise _bad(f"{path} keys", "str", key)
        return {key: _plain(item, f"{path}.{key}", depth + 1) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(item, f"{path}[{i}]", depth + 1) for i, item in enumerate(value)]
    if type(value) is float and not math.isfinite(value):
        raise _bad(path, "finite (NaN and infinity are refused)", value)
    if type(value) not in (bool, int, float, str):
        raise _bad(path, "a bool, number, str, array or map", value)
    return value


class PlainMap:
    """A map of plain data (a feel as the server reports it): kept as it is, unknown keys too."""

    def decode(self, value, path):
        if type(value) is not dict:
            raise _bad(path, "a map", value)
        return _plain(value, path, 0)

    def encode(self, value):
        return _plain(value, "map", 0)


class FeelChanges(PlainMap):
    """ControlFeel changes a client asks for: field names and value types are checked here
    (`bad_config`); ranges are ControlFeel's to check."""

    def decode(self, value, path):
        changes = super().decode(value, path)
        hints = typing.get_type_hints(ControlFeel)
        unknown = sorted(set(changes) - set(hints))
        if unknown:
            raise ProtocolError("bad_config", f"{path} names unknown ControlFeel fields {unknown}; "
                                f"fields are {sorted(hints)}")
        for name, change in changes.items():
            _check_feel_value(hints[name], change, f"{path}.{name}")
        return changes


def _check_feel_value(kind, value, path):
    if kind is dict:  # speeds: skill -> [slowest, fastest]
        if type(value) is not dict:
            raise ProtocolError("bad_config", f"{path} must be a map of skill -> [slowest, fastest], got {_shown(value)}")
        for skill, pair in value.items():
            if skill not in SKILLS:
                raise ProtocolError("bad_config", f"{path} names unknown skill {skill!r}; skills are {list(SKILLS)}")
            if type(pair) is not list or len(pair) != 2 or any(type(v) not in (int, float) for v in pair):
                raise ProtocolError("bad_config", f"{path}.{skill} must be [slowest, fastest] in m/s, got {_shown(pair)}")
        return
    accepted, expected = {float: ((int, float), "a number"), int: ((int,), "an int"),
                          str: ((str,), "a str"), bool: ((bool,), "a bool")}[kind]
    if type(value) not in accepted:
        raise ProtocolError("bad_config", f"{path} must be {expected}, got {_shown(value)}")


class Nested:
    """A map whose fields a dataclass declares (like a message without `type`)."""

    def __init__(self, cls):
        self.cls = cls

    def decode(self, value, path):
        if type(value) is not dict:
            raise _bad(path, "a map", value)
        return from_fields(self.cls, value, path)

    def encode(self, value):
        return to_fields(value)


def wire(kind, **options):
    """A dataclass field with its wire kind; `default=` or `default_factory=` makes it optional."""
    return field(metadata={"kind": kind}, **options)


def _optional(spec: dataclasses.Field) -> bool:
    return spec.default is not dataclasses.MISSING or spec.default_factory is not dataclasses.MISSING


def to_fields(obj) -> dict:
    """The fields of a wire dataclass as a msgpack-ready dict, in declaration order."""
    values = {}
    for spec in dataclasses.fields(obj):
        value = getattr(obj, spec.name)
        if value is None and _optional(spec):
            continue
        values[spec.name] = spec.metadata["kind"].encode(value)
    return values


def from_fields(cls, mapping: dict, path: str):
    """A wire dataclass from a decoded map; unknown keys are ignored (section 1)."""
    values = {}
    for spec in dataclasses.fields(cls):
        if spec.name in mapping:
            values[spec.name] = spec.metadata["kind"].decode(mapping[spec.name], f"{path}.{spec.name}")
        elif not _optional(spec):
            raise ProtocolError("bad_message", f"{path} has no {spec.name!r} field")
    return cls(**values)


# ---------------------------------------------------------------------------------------------
# Messages

VERSION_FORM = (r"\d+\.\d+", '"MAJOR.MINOR", like "1.0"')
SEQ = Int(0, 2**32 - 1)
SEED = Int(0, 2**63 - 1)
COUNT = Int(0, 2**31 - 1)
SKILL = Str(choices=SKILLS, choice_code="unknown_skill")


class Message:
    TYPE: ClassVar[str]


@dataclass(kw_only=True)
class Hello(Message):
    TYPE: ClassVar[str] = "hello"
    version: str = wire(Str(max_bytes=16, pattern=VERSION_FORM))
    client: str = wire(Str(max_bytes=MAX_CLIENT_NAME_BYTES))
    token: str | None = wire(Token(), default=None)
    seed: int = wire(SEED, default=0)
    feel: dict | None = wire(FeelChanges(), default=None)
    resume: str | None = wire(Str(max_bytes=MAX_ID_BYTES), default=None)


@dataclass(kw_only=True)
class Control(Message):
    TYPE: ClassVar[str] = "control"
    seq: int = wire(SEQ)
    time: float = wire(Float())
    direction: tuple[float, float] = wire(ListOf(Float(), length=2))
    intensity: float = wire(Float(0.0, 1.0))
    skill: str = wire(SKILL)
    frames: int = wire(Int(0, MAX_FRAMES_PER_CONTROL), default=1)
    # true: a new ball at rest at the player's feet before these frames (since 1.2)
    new_ball: bool | None = wire(Bool(), default=None)


@dataclass(kw_only=True)
class Config(Message):
    TYPE: ClassVar[str] = "config"
    seq: int = wire(SEQ)
    feel: dict = wire(FeelChanges())


@dataclass(kw_only=True)
class Reset(Message):
    TYPE: ClassVar[str] = "reset"
    seq: int = wire(SEQ)
    seed: int | None = wire(SEED, default=None)


@dataclass(kw_only=True)
class Ping(Message):
    TYPE: ClassVar[str] = "ping"
    seq: int = wire(SEQ)
    time: float = wire(Float())


@dataclass(kw_only=True)
class Bye(Message):
    """Sent by either side: the client ends its session, the server answers it."""
    TYPE: ClassVar[str] = "bye"


@dataclass(kw_only=True)
class ModelIds:
    trajectory: str = wire(Str())
    motion: str = wire(Str())


@dataclass(kw_only=True)
class Limits:
    max_message_bytes: int = wire(COUNT)
    max_sessions: int = wire(COUNT)
    idle_timeout_s: float = wire(Float(0.0))
    max_frames_per_control: int = wire(COUNT)
    max_waiting: int | None = wire(COUNT, default=None)   # requests waiting per connection (since 1.1)


@dataclass(kw_only=True)
class Welcome(Message):
    TYPE: ClassVar[str] = "welcome"
    version: str = wire(Str(pattern=VERSION_FORM))
    server: str = wire(Str())
    model: ModelIds = wire(Nested(ModelIds))
    session: str = wire(Str())
    resumed: bool = wire(Bool())
    seed: int = wire(SEED)
    fps: int = wire(Int(1, 1000))
    joint_names: tuple[str, ...] = wire(ListOf(Str()))
    parents: tuple[int, ...] = wire(ListOf(Int(-1, 2**31 - 1)))
    rest_offsets: np.ndarray = wire(Floats(None, 3))
    skills: tuple[str, ...] = wire(ListOf(Str()))
    ball_radius: float = wire(Float(0.0))
    feel: dict = wire(PlainMap())
    limits: Limits = wire(Nested(Limits))
    feel_schema: tuple[dict, ...] | None = wire(ListOf(PlainMap()), default=None)  # since 1.1
    skill_table: tuple[dict, ...] | None = wire(ListOf(PlainMap()), default=None)  # since 1.2
    # Why hello.resume did not resume (RESUME_FAILURES); absent when it did or none was asked.
    resume_failed: str | None = wire(Str(), default=None)


RESUME_FAILURES = ("ended", "in_use", "server_restarted")


def build_welcome(*, server: str, model: ModelIds, session: str, resumed: bool, seed: int, feel: dict,
                  limits: Limits, resume_failed: str | None = None) -> Welcome:
    """A welcome carrying this build's model facts: skeleton, fps, skills and how each is played,
    ball, the feel's schema."""
    return Welcome(version=VERSION, server=server, model=model, session=session, resumed=resumed, seed=seed,
                   fps=FPS, joint_names=JOINT_NAMES, parents=PARENTS, rest_offsets=REST_OFFSETS.numpy(),
                   skills=SKILLS, ball_radius=BALL_RADIUS, feel=feel, limits=limits, feel_schema=feel_schema(),
                   skill_table=skill_table(), resume_failed=resume_failed)


@dataclass(kw_only=True)
class Trajectory:
    """Rows (x, z, sin h, cos h) of the newest generation, world frame, from session `frame`."""
    frame: int = wire(COUNT)
    wished: np.ndarray = wire(Floats(None, 4))
    predicted: np.ndarray = wire(Floats(None, 4))
    blended: np.ndarray = wire(Floats(None, 4))


@dataclass(kw_only=True)
class Timings:
    tick_ms: float = wire(Float(0.0))
    model_ms: float = wire(Float(0.0))
    batch: int = wire(COUNT)


PER_FRAME_ARRAYS = ("root", "rotations", "joints", "ball", "ball_control", "contacts")


@dataclass(kw_only=True)
class Frames(Message):
    TYPE: ClassVar[str] = "frames"
    seq: int = wire(SEQ)
    time: float = wire(Float())
    start_frame: int = wire(COUNT)
    count: int = wire(Int(0, MAX_FRAMES_PER_CONTROL))
    skill: str = wire(Str())
    root: np.ndarray = wire(Floats(None, 3))
    rotations: np.ndarray = wire(Floats(None, None, 4))
    joints: np.ndarray = wire(Floats(None, None, 3))
    ball: np.ndarray = wire(Floats(None, 3))
    ball_control: np.ndarray = wire(Floats(None))
    contacts: np.ndarray = wire(Floats(None, 6))
    seams: tuple[int, ...] = wire(ListOf(Int(0, MAX_FRAMES_PER_CONTROL - 1)))
    trajectory: Trajectory | None = wire(Nullable(Nested(Trajectory)))
    timings: Timings = wire(Nested(Timings))
    # indices of frames here that show a new ball (since 1.2): a client plays the ball there as
    # it is, not blended from the ball before; absent when none
    new_balls: tuple[int, ...] | None = wire(ListOf(Int(0, MAX_FRAMES_PER_CONTROL - 1)), default=None)

    def __post_init__(self):
        for name in PER_FRAME_ARRAYS:
            if len(getattr(self, name)) != self.count:
                raise ProtocolError("bad_message", f"frames.{name} has {len(getattr(self, name))} frames, "
                                    f"but count is {self.count}")


@dataclass(kw_only=True)
class Configured(Message):
    TYPE: ClassVar[str] = "configured"
    seq: int = wire(SEQ)
    feel: dict = wire(PlainMap())


@dataclass(kw_only=True)
class Ready(Message):
    TYPE: ClassVar[str] = "ready"
    seq: int = wire(SEQ)
    seed: int = wire(SEED)


@dataclass(kw_only=True)
class Pong(Message):
    TYPE: ClassVar[str] = "pong"
    seq: int = wire(SEQ)
    time: float = wire(Float())
    server_time: float = wire(Float())


@dataclass(kw_only=True)
class Error(Message):
    TYPE: ClassVar[str] = "error"
    code: str = wire(Str())
    message: str = wire(Str())
    seq: int | None = wire(Nullable(SEQ))
    fatal: bool = wire(Bool())

    @staticmethod
    def of(error: ProtocolError, fatal: bool | None = None) -> "Error":
        message = error.message
        if len(message.encode()) > MAX_ERROR_MESSAGE_BYTES:   # e.g. a feel of 100,000 unknown keys, listed
            message = message.encode()[:MAX_ERROR_MESSAGE_BYTES - 40].decode(errors="ignore") + " ... (cut to the limit)"
        return Error(code=error.code, message=message, seq=error.seq,
                     fatal=ERROR_CODES[error.code] if fatal is None else fatal)


CLIENT_MESSAGES = {cls.TYPE: cls for cls in (Hello, Control, Config, Reset, Ping, Bye)}
SERVER_MESSAGES = {cls.TYPE: cls for cls in (Welcome, Frames, Configured, Ready, Pong, Bye, Error)}


def to_message(message: Message) -> dict:
    return {"type": message.TYPE, **to_fields(message)}


def encode_message(message: Message) -> bytes:
    return encode(to_message(message))


def parse(mapping: dict, registry: dict) -> Message:
    """A decoded map as the message its `type` names, validated; errors carry its seq."""
    seq = mapping.get("seq")
    seq = seq if type(seq) is int and 0 <= seq < 2**32 else None
    kind = mapping.get("type")
    if type(kind) is not str:
        raise ProtocolError("bad_message", f"type must be a str naming the message, got {_shown(kind)}", seq)
    if kind not in registry:
        raise ProtocolError("unknown_type", f"unknown message type {kind[:40]!r}; known types are "
                            f"{sorted(registry)}", seq)
    try:
        return from_fields(registry[kind], mapping, kind)
    except ProtocolError as error:
        raise type(error)(error.code, error.message, seq) from None


def parse_client(payload: bytes) -> Message:
    return parse(decode(payload), CLIENT_MESSAGES)


def parse_server(payload: bytes) -> Message:
    return parse(decode(payload), SERVER_MESSAGES)


def major(version: str) -> int:
    return int(version.split(".")[0])
