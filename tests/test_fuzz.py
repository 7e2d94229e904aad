"""Property-based fuzzing (Hypothesis) of the codec and of whole messages sent to a real server
on real sockets. Seeded (derandomize) and bounded in examples, so `make test` repeats the same
cases in a minute or two; every failure it found is kept below as an `@example` or a test."""
import math
import signal

import msgpack
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from server_process import ServerProcess
from smgdiff.server.client import ServerClosed
from smgdiff.server.protocol import (CLIENT_MESSAGES, SERVER_MESSAGES, Error, FrameReader, FramingError, Frames,
                                     ProtocolError, encode, encode_message, frame, parse_client, to_message)
from smgdiff.skills import SKILLS

TRANSPORTS = ("zmq", "tcp", "ws")
FUZZ = settings(derandomize=True, deadline=None, max_examples=150, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
SERVER_FUZZ = settings(FUZZ, max_examples=60)

# Any msgpack value a hostile client could write: every number size, NaN, strings, bytes, nesting.
numbers = st.one_of(st.integers(min_value=-2**63, max_value=2**64 - 1), st.floats(allow_nan=True, allow_infinity=True),
                    st.booleans(), st.none())
scalars = st.one_of(numbers, st.text(max_size=20), st.binary(max_size=20))
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(st.text(max_size=8), inner, max_size=4)),
                      max_leaves=12)
FIELDS = {"type", "seq", "time", "direction", "intensity", "skill", "frames", "feel", "seed", "version", "client",
          "token", "resume"}

# Plausible messages, the kind a client with a bug sends: the right keys, some values wrong.
directions = st.lists(st.one_of(st.floats(allow_nan=False, allow_infinity=False), st.integers(-2**63, 2**63 - 1)),
                      min_size=0, max_size=3)
controls = st.fixed_dictionaries({
    "type": st.just("control"), "seq": st.integers(0, 2**32 - 1), "time": st.floats(allow_nan=False),
    "direction": directions, "intensity": st.one_of(st.floats(0.0, 1.0), st.floats()),
    "skill": st.one_of(st.sampled_from(SKILLS), st.text(max_size=8)), "frames": st.integers(-2, 50)})
configs = st.fixed_dictionaries({
    "type": st.just("config"), "seq": st.integers(0, 2**32 - 1),
    "feel": st.dictionaries(st.sampled_from(["apply_frames", "hfte_bias", "turn_rate", "intensity_deadzone",
                                             "regenerate_angle", "skill_switch", "speeds", "bounce"]),
                            values, max_size=3)})
others = st.one_of(
    st.fixed_dictionaries({"type": st.just("reset"), "seq": st.integers(0, 2**32 - 1),
                           "seed": st.one_of(st.integers(-1, 2**64), values)}),
    st.fixed_dictionaries({"type": st.just("ping"), "seq": st.integers(0, 2**32 - 1), "time": numbers}),
    st.fixed_dictionaries({"type": st.sampled_from(sorted(CLIENT_MESSAGES) + ["dance", ""]), "seq": values}),
    st.dictionaries(st.sampled_from(sorted(FIELDS)), values, max_size=6))
messages = st.one_of(controls, configs, others)


def control(**changes) -> dict:
    return {"type": "control", "seq": 1, "time": 0.0, "direction": [0.0, 1.0], "intensity": 0.5, "skill": "dribble",
            "frames": 1, **changes}


# -- the codec ----------------------------------------------------------------------------------------

@FUZZ
@given(st.binary(max_size=200))
def test_any_bytes_parse_to_a_message_or_a_protocol_error(payload):
    try:
        message = parse_client(payload)
    except ProtocolError as error:
        assert error.message
    else:
        assert type(message) in CLIENT_MESSAGES.values()


@FUZZ
@given(st.one_of(messages, values))
@example(control(direction=[1e39, 0.0]))
@example({"type": "hello", "version": "1.0", "client": "x", "token": 7})
def test_any_msgpack_value_parses_to_a_valid_message_or_a_protocol_error(value):
    try:
        message = parse_client(encode(value))
    except ProtocolError as error:
        assert error.message and (error.seq is None or 0 <= error.seq < 2**32)
        return
    # What is accepted holds only finite numbers, and encodes back to what it parsed from.
    assert all_finite(to_message(message)), message
    assert parse_client(encode_message(message)) == message


def all_finite(value) -> bool:
    if isinstance(value, dict):
        return all(all_finite(item) for item in value.values())
    if isinstance(value, (list, tuple)):
        return all(all_finite(item) for item in value)
    return type(value) is not float or math.isfinite(value)


@FUZZ
@given(st.lists(st.binary(min_size=1, max_size=60), max_size=6), st.lists(st.integers(1, 40), max_size=12))
def test_a_tcp_stream_split_anywhere_gives_back_its_messages(payloads, cuts):
    stream = b"".join(frame(payload) for payload in payloads)
    reader, got, start = FrameReader(1 << 10), [], 0
    for cut in [*cuts, len(stream)]:
        got += reader.feed(stream[start:start + cut])
        start += cut
    got += reader.feed(stream[start:])
    assert got == payloads and reader.buffered == 0


@FUZZ
@given(st.binary(max_size=80))
def test_any_tcp_bytes_give_messages_or_a_framing_error(data):
    reader = FrameReader(64)
    try:
        for payload in reader.feed(data):
            assert 0 < len(payload) <= 64
    except FramingError as error:
        assert error.code in ("too_large", "bad_message") and reader.broken


# -- whole messages to a real server --------------------------------------------------------------------

@pytest.fixture(scope="module")
def server(tiny_model_dir, tmp_path_factory):
    process = ServerProcess(tiny_model_dir, tmp_path_factory.mktemp("fuzz") / "serve.log", "--max-message-bytes", "4096")
    yield process
    log = process.stop(signal.SIGTERM)
    assert "Traceback" not in log, "no fuzzed message may reach the server's exception handler"


class Players:
    """One session per transport, opened again when a fuzzed message ended it, and a bystander
    whose frames must follow on whatever the others sent."""

    def __init__(self, server):
        self.server, self.clients = server, {}
        self.bystander, self.frame = server.session("zmq", seed=1), 0

    def client(self, transport):
        if transport not in self.clients:
            self.clients[transport] = self.server.session(transport)
        return self.clients[transport]

    def ended(self, transport):
        self.clients.pop(transport).close()

    def bystander_plays(self):
        reply = self.bystander.control((0.0, 1.0), 0.6, "dribble", frames=3)
        assert reply.start_frame == self.frame and np.isfinite(reply.root).all()
        self.frame += 3


@pytest.fixture(scope="module")
def players(server):
    return Players(server)


@pytest.mark.parametrize("transport", TRANSPORTS)
@SERVER_FUZZ
@given(message=messages)
@example(message=control(direction=[1e39, 0.0], frames=5))
@example(message=control(direction=[-1.7e308, 1e-300], frames=5))
@example(message={"type": "config", "seq": 3, "feel": {"turn_rate": 1e300}})
def test_every_fuzzed_message_gets_one_reply_and_only_finite_frames(players, transport, message):
    client = players.client(transport)
    client.transport.send(msgpack.packb(message, use_bin_type=True))
    try:
        reply = client.receive()
    except ServerClosed:
        pytest.fail(f"the server closed the connection without a fatal error after {message!r}")
    assert type(reply) in SERVER_MESSAGES.values()
    if isinstance(reply, Frames):
        for name in ("root", "rotations", "joints", "ball", "ball_control", "contacts"):
            assert np.isfinite(getattr(reply, name)).all(), f"{name} not finite after {message!r}"
    if isinstance(reply, Error) and reply.fatal or message.get("type") == "bye":
        players.ended(transport)
    players.bystander_plays()
