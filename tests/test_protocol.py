"""The wire protocol without a server: the shared vectors both ways, no drift between the
vectors and the message definitions, TCP framing at every split, validation, recordings."""
import json
import math
from pathlib import Path

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from smgdiff.cli import main
from smgdiff.server.protocol import (CLIENT_MESSAGES, MAX_MESSAGE_BYTES, SERVER_MESSAGES, Config, Control, FrameReader,
                                     FramingError, Hello, Ping, ProtocolError, Reset, decode, encode, frame, parse,
                                     parse_client, to_message)
from smgdiff.server.recording import Event, Header, Recording, RecordingError, read_recording, write_recording
from smgdiff.server.vectors import build_vectors, from_json

VECTORS = Path(__file__).parents[1] / "protocol" / "vectors"
MESSAGE_VECTORS = sorted(path.name for path in VECTORS.glob("*.json") if path.name != "framing.json")


def strictly_equal(a, b) -> bool:
    """Equal values of equal types all the way down (1 and 1.0 and True differ on the wire)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, dict):
        return list(a) == list(b) and all(strictly_equal(a[key], b[key]) for key in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(strictly_equal(x, y) for x, y in zip(a, b))
    return a == b


def load(name: str) -> dict:
    return json.loads((VECTORS / name).read_text())


def test_the_vector_files_are_what_the_message_definitions_write():
    written = build_vectors()
    on_disk = sorted(path.name for path in VECTORS.glob("*.json"))
    assert on_disk == sorted(written), "regenerate with `smgdiff protocol vectors`"
    for name, text in written.items():
        assert (VECTORS / name).read_text() == text, f"{name} drifted; regenerate with `smgdiff protocol vectors`"


def test_there_is_a_vector_for_every_message_type():
    types = {load(name)["message"]["type"] for name in MESSAGE_VECTORS}
    assert types == set(CLIENT_MESSAGES) | set(SERVER_MESSAGES)


@pytest.mark.parametrize("name", MESSAGE_VECTORS)
def test_vector_decodes_to_its_message_and_encodes_to_its_bytes(name):
    vector = load(name)
    message, wire = from_json(vector["message"]), bytes.fromhex(vector["msgpack_hex"])
    assert strictly_equal(decode(wire), message)
    assert encode(message) == wire
    # And through the typed messages: validation accepts it and writes it back unchanged.
    registry = {"client": CLIENT_MESSAGES, "server": SERVER_MESSAGES, "either": CLIENT_MESSAGES}[vector["from"]]
    assert strictly_equal(to_message(parse(message, registry)), message)


def test_frames_vector_holds_float32_little_endian_arrays():
    message = parse(decode(bytes.fromhex(load("frames.json")["msgpack_hex"])), SERVER_MESSAGES)
    assert message.count == 2 and message.rotations.shape == (2, 24, 4) and message.rotations.dtype == np.float32
    assert message.trajectory.blended.shape == (45, 4)
    raw = from_json(load("frames.json")["message"])["root"]["data"]
    assert np.frombuffer(raw, "<f4")[5] == np.float32(0.125)   # frame 1, z


def test_framing_vector_every_read_and_every_split():
    vector = load("framing.json")
    messages = [bytes.fromhex(m) for m in vector["messages"]]
    stream = bytes.fromhex(vector["stream"])
    assert stream == b"".join(frame(m) for m in messages)

    def feed(sizes):
        reader, got, at = FrameReader(vector["max_message_bytes"]), [], 0
        for size in sizes:
            got += reader.feed(stream[at:at + size])
            at += size
        assert at == len(stream) and reader.buffered == 0
        return got

    for read in vector["reads"]:
        assert feed(read["sizes"]) == messages, read["name"]
    for split in range(len(stream) + 1):
        assert feed([split, len(stream) - split]) == messages, split
    assert feed([1] * len(stream)) == messages
    for error in vector["errors"]:
        with pytest.raises(FramingError) as caught:
            FrameReader(vector["max_message_bytes"]).feed(bytes.fromhex(error["stream"]))
        assert caught.value.code == error["code"], error["name"]


def test_a_broken_reader_stays_broken_and_a_prefix_at_the_limit_waits():
    reader = FrameReader(8)
    assert reader.feed((8).to_bytes(4, "little") + b"1234567") == [] and reader.buffered == 11
    assert reader.feed(b"8") == [b"12345678"]
    with pytest.raises(FramingError, match="little-endian"):
        reader.feed((9).to_bytes(4, "little"))
    with pytest.raises(FramingError):
        reader.feed(b"")
    assert reader.broken


def control(**changes) -> dict:
    return {"type": "control", "seq": 7, "time": 0.5, "direction": [0.0, 1.0], "intensity": 0.5,
            "skill": "dribble", **changes}


@pytest.mark.parametrize("message, code, fragment", [
    (control(seq=True), "bad_message", "control.seq must be an int, got bool"),
    (control(frames=2.0), "bad_message", "control.frames must be an int"),
    (control(intensity=True), "bad_message", "control.intensity must be a number, got bool"),
    (control(intensity=math.nan), "bad_message", "NaN"),
    (control(direction=[0.0, math.inf]), "bad_message", "control.direction[1] must be finite"),
    (control(direction=[0.0]), "bad_message", "control.direction must be an array of 2"),
    (control(intensity=1.5), "bad_message", "control.intensity must be in 0.0 .. 1.0"),
    (control(frames=46), "bad_message", "control.frames must be in 0 .. 45"),
    (control(seq=-1), "bad_message", "control.seq must be in 0 .. 4294967295"),
    (control(skill="fly"), "unknown_skill", "'fly' is not one of"),
    (control(skill=3), "bad_message", "control.skill must be a str"),
    ({"type": "control", "seq": 7}, "bad_message", "control has no 'time' field"),
    ({"type": "dance", "seq": 7}, "unknown_type", "unknown message type 'dance'"),
    ({"seq": 7}, "bad_message", "type must be a str"),
    ({"type": "hello", "version": "one", "client": "x"}, "bad_message", '"MAJOR.MINOR"'),
    ({"type": "hello", "version": "1.0", "client": "x" * 129}, "bad_message", "at most 128 bytes"),
    ({"type": "config", "seq": 7, "feel": {"bounce": 1}}, "bad_config", "unknown ControlFeel fields ['bounce']"),
    ({"type": "config", "seq": 7, "feel": {"apply_frames": 10.5}}, "bad_config", "apply_frames must be an int"),
    ({"type": "config", "seq": 7, "feel": {"speeds": {"dribble": [1.0]}}}, "bad_config", "[slowest, fastest]"),
    ({"type": "config", "seq": 7, "feel": {"hfte_bias": math.nan}}, "bad_message", "finite"),
])
def test_validation_refuses_with_the_code_and_says_what_is_wrong(message, code, fragment):
    with pytest.raises(ProtocolError) as caught:
        parse_client(encode(message))
    assert caught.value.code == code
    assert fragment in caught.value.message
    seq = message.get("seq")
    assert caught.value.seq == (seq if type(seq) is int and seq >= 0 else None)


@pytest.mark.parametrize("payload, fragment", [
    (b"\xc1", "not one msgpack value"),
    (b"", "not one msgpack value"),
    (encode(control())[:20], "not one msgpack value"),
    (encode(control()) + b"\x00", "not one msgpack value"),
    (msgpack.packb([1, 2]), "must be a msgpack map, got array"),
    (msgpack.packb({1: 2}), "not one msgpack value"),
    # Headers that claim far more than the message holds must not allocate it.
    (b"\xdd\xff\xff\xff\xff", "not one msgpack value"),
    (b"\xc6\x7f\xff\xff\xff", "not one msgpack value"),
])
def test_malformed_msgpack(payload, fragment):
    with pytest.raises(ProtocolError) as caught:
        parse_client(payload)
    assert caught.value.code == "bad_msgpack" and fragment in caught.value.message


def test_unknown_keys_are_ignored_and_defaults_filled():
    hello = parse_client(encode({"type": "hello", "version": "1.7", "client": "future", "colour": "red"}))
    assert hello == Hello(version="1.7", client="future")
    assert parse_client(encode(control())).frames == 1
    assert "frames" in to_message(parse_client(encode(control())))


def test_ints_are_accepted_where_floats_are_asked_for():
    assert parse_client(encode(control(direction=[1, 0], intensity=1, time=3))).direction == (1.0, 0.0)


def test_the_limit_is_a_protocol_constant():
    assert MAX_MESSAGE_BYTES == 1 << 20


def test_recording_round_trip(tmp_path):
    events = [Event(0.0, Control(seq=0, time=0.0, direction=(0.0, 1.0), intensity=0.5, skill="dribble")),
              Event(0.5, Config(seq=0, feel={"apply_frames": 10})), Event(0.5, Reset(seq=0, seed=3)),
              Event(1.0, Ping(seq=0, time=1.0))]
    recording = Recording(Header(format="smgdiff-recording", version="1.0", seed=4, name="round trip"), events)
    write_recording(tmp_path / "r.jsonl", recording)
    assert read_recording(tmp_path / "r.jsonl") == recording
    lines = (tmp_path / "r.jsonl").read_text().splitlines()
    assert json.loads(lines[1]) == {"t": 0.0, "control": {"direction": [0.0, 1.0], "intensity": 0.5,
                                                           "skill": "dribble", "frames": 1}}


HEADER = '{"format": "smgdiff-recording", "version": "1.0", "seed": 1}'
CONTROL = '{"t": 0.5, "control": {"direction": [0, 1], "intensity": 0.5, "skill": "dribble"}}'


@pytest.mark.parametrize("lines, where, fragment", [
    ([], "", "is empty"),
    (['{"format": "other"}'], ":1", "first line must be the header"),
    ([HEADER.replace('"1.0"', '"2.0"')], ":1", "recording format 2.0"),
    ([HEADER.replace(', "seed": 1', "")], ":1", "header has no 'seed' field"),
    ([HEADER[:-1] + ', "assertions": {"max_tik_ms": 3}}'], ":1", "unknown assertions ['max_tik_ms']"),
    ([HEADER, CONTROL, "{not json"], ":3", "not a JSON line"),
    ([HEADER, CONTROL.replace("0.5,", "NaN,", 1)], ":2", "not a JSON line"),
    ([HEADER, CONTROL, CONTROL.replace('"t": 0.5', '"t": 0.25')], ":3", "earlier than the event before"),
    ([HEADER, CONTROL.replace('"dribble"', '"fly"')], ":2", "'fly' is not one of"),
    ([HEADER, CONTROL.replace('"intensity": 0.5', '"intensity": 2')], ":2", "control.intensity must be in"),
    ([HEADER, '{"t": 1.0, "control": {}, "ping": {}}'], ":2", "exactly one of"),
    ([HEADER, '{"t": 1.0, "reset": 3}'], ":2", "reset must be a JSON object"),
])
def test_recording_errors_name_the_line(tmp_path, lines, where, fragment):
    path = tmp_path / "bad.jsonl"
    path.write_text("".join(line + "\n" for line in lines))
    with pytest.raises(RecordingError) as caught:
        read_recording(path)
    assert str(caught.value).startswith(f"{path}{where}") and fragment in str(caught.value)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=64) | st.builds(lambda value: encode({"type": "control", "seq": 1, "time": value}),
                                           st.floats() | st.integers(-2**63, 2**64 - 1) | st.text()))
def test_any_bytes_are_a_message_or_a_protocol_error(payload):
    try:
        parse_client(payload)
    except ProtocolError as error:
        assert error.code in ("bad_msgpack", "bad_message", "unknown_type")


def test_vectors_command_writes_and_checks(tmp_path, capsys):
    assert main(["protocol", "vectors", "--check", "--out", str(VECTORS)]) == 0
    assert main(["protocol", "vectors", "--check", "--out", str(tmp_path)]) == 1
    assert "regenerate with `smgdiff protocol vectors`" in capsys.readouterr().err
    assert main(["protocol", "vectors", "--out", str(tmp_path)]) == 0
    assert sorted(path.name for path in tmp_path.iterdir()) == sorted(build_vectors())
