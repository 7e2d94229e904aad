"""The shared test vectors (protocol/vectors/, PROTOCOL.md section 9), built from the message
definitions themselves; `smgdiff protocol vectors` writes them and `--check` finds drift."""
import dataclasses
import json
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..control.feel import ControlFeel
from ..motion.clip import BALL_RADIUS
from ..skeleton import JOINT_NAMES, PARENTS, REST_OFFSETS
from .protocol import (IDLE_TIMEOUT_S, MAX_FRAMES_PER_CONTROL, MAX_MESSAGE_BYTES, MAX_SESSIONS, VERSION, Bye,
                       Config, Configured, Control, Error, Frames, Hello, Limits, ModelIds, Ping, Pong,
                       Ready, Reset, Timings, Trajectory, Welcome, build_welcome, encode, frame, to_message)

DEFAULT_OUT = Path("protocol/vectors")
HORIZON = 45   # rows of a generation's trajectory


def to_json(value):
    """A message value as JSON: bin becomes {"$bin": hex}."""
    if isinstance(value, bytes):
        return {"$bin": value.hex()}
    if isinstance(value, dict):
        return {key: to_json(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_json(item) for item in value]
    return value


def from_json(value):
    """The inverse of to_json."""
    if isinstance(value, dict):
        if list(value) == ["$bin"]:
            return bytes.fromhex(value["$bin"])
        return {key: from_json(item) for key, item in value.items()}
    if isinstance(value, list):
        return [from_json(item) for item in value]
    return value


def spaced_hex(data: bytes) -> str:
    return data.hex(" ")


def rest_pose_joints(root: np.ndarray) -> np.ndarray:
    """[n, 24, 3] joint positions of the rest pose (all rotations identity) at each root."""
    offsets = REST_OFFSETS.numpy()
    joints = np.zeros((len(root), len(JOINT_NAMES), 3), dtype=np.float32)
    joints[:, 0] = root
    for joint in range(1, len(JOINT_NAMES)):
        joints[:, joint] = joints[:, PARENTS[joint]] + offsets[joint]
    return joints


def straight_path(start_z: float, step: float) -> np.ndarray:
    """[45, 4] rows (x, z, sin h, cos h) of a walk along +Z."""
    z = start_z + step * np.arange(HORIZON, dtype=np.float32)
    return np.stack([np.zeros(HORIZON), z, np.zeros(HORIZON), np.ones(HORIZON)], axis=1).astype(np.float32)


def example_frames() -> Frames:
    root = np.array([[0.0, 0.92, 0.0], [0.0, 0.92, 0.125]], dtype=np.float32)
    rotations = np.zeros((2, len(JOINT_NAMES), 4), dtype=np.float32)
    rotations[..., 0] = 1.0
    return Frames(
        seq=41, time=1.375, start_frame=40, count=2, skill="dribble", root=root, rotations=rotations,
        joints=rest_pose_joints(root),
        ball=np.array([[0.0, BALL_RADIUS, 0.375], [0.0, BALL_RADIUS, 0.5]], dtype=np.float32),
        ball_control=np.array([1.0, 0.75], dtype=np.float32),
        contacts=np.array([[1, 1, 1, 1, 0, 0], [0, 1, 0, 1, 0, 0.5]], dtype=np.float32),
        seams=(0,),
        trajectory=Trajectory(frame=40, wished=straight_path(0.0, 0.25), predicted=straight_path(0.0, 0.125),
                              blended=straight_path(0.0, 0.1875)),
        timings=Timings(tick_ms=9.5, model_ms=7.25, batch=3))


def empty_frames() -> Frames:
    """A control with frames = 0 on a fresh session: no frames, no generation yet."""
    def nothing(*shape):
        return np.zeros((0,) + shape, dtype=np.float32)
    return Frames(seq=0, time=0.0, start_frame=0, count=0, skill="stand", root=nothing(3),
                  rotations=nothing(len(JOINT_NAMES), 4), joints=nothing(len(JOINT_NAMES), 3), ball=nothing(3),
                  ball_control=nothing(), contacts=nothing(6), seams=(), trajectory=None,
                  timings=Timings(tick_ms=0.5, model_ms=0.0, batch=0))


def example_welcome() -> Welcome:
    return build_welcome(
        server="smgdiff-rt 0.1.0", model=ModelIds(trajectory="default-3f9a0c2b7d11", motion="fast-8e41d5a09b6c"),
        session="5b0e7c3a9d2f4e61a8c4b7d0e3f6a9c2", resumed=False, seed=7, feel=ControlFeel().to_dict(),
        limits=Limits(max_message_bytes=MAX_MESSAGE_BYTES, max_sessions=MAX_SESSIONS,
                      idle_timeout_s=IDLE_TIMEOUT_S, max_frames_per_control=MAX_FRAMES_PER_CONTROL))


# (file stem, who sends it, description, message)
def examples() -> list:
    return [
        ("hello", "client", "opens a session with every optional field",
         Hello(version=VERSION, client="smgdiff-unity 0.1.0", token="correct-horse", seed=7,
               feel={"apply_frames": 12, "speeds": {"dribble": [1.0, 5.0]}}, resume="5b0e7c3a9d2f4e61a8c4b7d0e3f6a9c2")),
        ("hello-minimal", "client", "opens a session with the required fields only",
         Hello(version=VERSION, client="smgdiff-headless 0.1.0")),
        ("control", "client", "asks for one frame, dribbling forward at 80%",
         Control(seq=41, time=1.375, direction=(0.0, 1.0), intensity=0.8, skill="dribble", frames=1)),
        ("control-new_ball", "client", "asks for a new ball at the feet, then one frame, standing (since 1.2)",
         Control(seq=46, time=3.5, direction=(0.0, 0.0), intensity=0.0, skill="stand", frames=1, new_ball=True)),
        ("config", "client", "changes two ControlFeel fields live",
         Config(seq=42, feel={"hfte_bias": 0.6, "speeds": {"move": [1.5, 7.5]}})),
        ("reset", "client", "puts the player back at frame 0 with a new seed", Reset(seq=43, seed=3)),
        ("ping", "client", "measures the round trip", Ping(seq=44, time=2.0625)),
        ("bye", "either", "the client ends its session; the server answers the same message", Bye()),
        ("welcome", "server", "answers hello: skeleton, skills, feel, limits", example_welcome()),
        ("frames", "server", "answers control with 2 frames (a generation starts at the first)", example_frames()),
        ("frames-new_ball", "server", "answers control-new_ball: 2 frames, the first showing the new ball (since 1.2)",
         dataclasses.replace(example_frames(), seq=46, time=3.5, new_balls=(0,))),
        ("frames-empty", "server", "answers a control with frames = 0 before the first generation", empty_frames()),
        ("configured", "server", "answers config with the whole new feel",
         Configured(seq=42, feel=ControlFeel().updated({"hfte_bias": 0.6}).to_dict())),
        ("ready", "server", "answers reset", Ready(seq=43, seed=3)),
        ("pong", "server", "answers ping", Pong(seq=44, time=2.0625, server_time=5123.25)),
        ("error-bad_message", "server", "a refused control; the session goes on",
         Error(code="bad_message", message="control.intensity must be in 0.0 .. 1.0, got float 1.5", seq=45, fatal=False)),
        ("error-too_large", "server", "a TCP length prefix over the limit; the server then closes the connection",
         Error(code="too_large", message="TCP length prefix 16777216 is over the limit of 1048576 bytes", seq=None, fatal=True)),
        ("error-version_mismatch", "server", "hello with another major version; the session is not opened",
         Error(code="version_mismatch", message=f"client speaks 2.0, this server {VERSION}", seq=None, fatal=True)),
    ]


def message_vector(name: str, sender: str, description: str, message) -> dict:
    mapping = to_message(message)
    return {"name": name, "from": sender, "description": description, "message": to_json(mapping),
            "msgpack_hex": spaced_hex(encode(mapping))}


def framing_vector() -> dict:
    payloads = [encode(to_message(message)) for message in (
        Ping(seq=1, time=0.5), Control(seq=2, time=0.5, direction=(1.0, 0.0), intensity=1.0, skill="move"), Bye())]
    stream = b"".join(frame(payload) for payload in payloads)
    first = len(frame(payloads[0]))
    reads = {
        "all at once": [len(stream)],
        "one message per read": [len(frame(payload)) for payload in payloads],
        "split inside the first length prefix": [2, len(stream) - 2],
        "split inside a payload, then the rest of it with the next prefix": [first + 7, len(stream) - first - 7],
    }
    return {
        "name": "framing", "description": "TCP framing: each message is a 4-byte little-endian length, then "
        "the msgpack bytes. Feeding `stream` in reads of the sizes listed (and split at any byte) yields "
        "`messages` in order; each of `errors` is a stream the reader must refuse with its code.",
        "messages": [spaced_hex(payload) for payload in payloads], "stream": spaced_hex(stream),
        "reads": [{"name": name, "sizes": sizes} for name, sizes in reads.items()],
        "max_message_bytes": MAX_MESSAGE_BYTES,
        "errors": [
            {"name": "zero length", "stream": "00 00 00 00", "code": "bad_message"},
            {"name": "one byte over the limit", "stream": spaced_hex((MAX_MESSAGE_BYTES + 1).to_bytes(4, "little")),
             "code": "too_large"},
        ],
    }


def build_vectors() -> dict[str, str]:
    """file name -> file text of every vector."""
    vectors = [message_vector(*example) for example in examples()] + [framing_vector()]
    return {f"{vector['name']}.json": json.dumps(vector, indent=2) + "\n" for vector in vectors}


def drifted(out: Path) -> list[str]:
    """Vector files in `out` that are missing or differ from what this code writes."""
    return sorted(name for name, text in build_vectors().items()
                  if not (out / name).is_file() or (out / name).read_text() != text)


def write_vectors(out: Path) -> list[str]:
    """Writes the vectors that changed; returns their names."""
    changed = drifted(out)
    for name, text in build_vectors().items():
        if name in changed:
            with atomic_path(out / name) as temporary:
                temporary.write_text(text)
    return changed
