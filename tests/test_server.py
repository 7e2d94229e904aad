"""The server as a real process (`smgdiff serve` on a tiny random model) on real sockets: a
session over each transport (ZeroMQ, plain TCP, WebSocket), every kind of bad input answered while another client keeps
playing, batching of concurrent sessions, order, determinism, resume, token, limits, stop."""
import math
import signal
import time

import msgpack
import numpy as np
import pytest

from server_process import ServerProcess, closed_by_server
from smgdiff.cli import main
from smgdiff.control.feel import feel_schema
from smgdiff.server.client import Client, ClientError
from smgdiff.server.protocol import (VERSION, Config, Configured, Control, Error, Frames, Ping, Pong, Ready, Reset,
                                     encode)
from smgdiff.skeleton import JOINT_NAMES, PARENTS, REST_OFFSETS
from smgdiff.skills import SKILLS

TRANSPORTS = ("zmq", "tcp", "ws")
CONNECTED = ("tcp", "ws")   # one connection, one session: a fatal error or bye closes it
LIMIT = 4096          # the test servers' max message size, so an oversized message is cheap
TOKEN = "s3cret"
IDLE_S = 2.0          # the strict server's idle timeout


# Every test of a server runs against the in-process server and one with two worker processes:
# the front answers every protocol error the same way whichever holds the sessions.
@pytest.fixture(scope="module", params=["1", "2"], ids=lambda workers: f"workers{workers}")
def server(tiny_model_dir, tmp_path_factory, request):
    process = ServerProcess(tiny_model_dir, tmp_path_factory.mktemp("server") / "serve.log",
                            "--max-message-bytes", str(LIMIT), "--workers", request.param)
    yield process
    log = process.stop(signal.SIGTERM)
    assert "Traceback" not in log, "bad input must never reach the server's exception handler"


@pytest.fixture(scope="module", params=["1", "2"], ids=lambda workers: f"workers{workers}")
def strict_server(tiny_model_dir, tmp_path_factory, request):
    process = ServerProcess(tiny_model_dir, tmp_path_factory.mktemp("strict") / "serve.log",
                            "--max-message-bytes", str(LIMIT), "--token", TOKEN, "--max-sessions", "2", "--idle-timeout", str(IDLE_S),
                            "--workers", request.param)
    yield process
    process.stop(signal.SIGINT)


class Bystander:
    """A client that keeps playing while others misbehave: its frames must follow on."""

    def __init__(self, client: Client):
        self.client, self.frame = client, 0

    def keeps_playing(self):
        reply = self.client.control((0.0, 1.0), 0.6, "dribble", frames=2)
        assert reply.start_frame == self.frame and reply.count == 2
        self.frame += 2


@pytest.fixture(scope="module")
def bystander(server):
    with server.session("zmq", seed=1) as client:
        yield Bystander(client)


def control(seq=9, **changes) -> dict:
    return {"type": "control", "seq": seq, "time": 0.25, "direction": [1.0, 0.0], "intensity": 0.5,
            "skill": "move", "frames": 1, **changes}


def error_reply(client: Client, code: str, seq=None, fatal=False) -> Error:
    reply = client.receive()
    assert isinstance(reply, Error), reply
    assert (reply.code, reply.seq, reply.fatal) == (code, seq, fatal), reply
    return reply


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_a_session_from_hello_to_bye(server, transport):
    client = server.connect(transport)
    welcome = client.hello(seed=5, feel={"apply_frames": 12})
    assert (welcome.version, welcome.fps, welcome.resumed, welcome.seed) == (VERSION, 30, False, 5)
    assert welcome.joint_names == JOINT_NAMES and welcome.parents == PARENTS and welcome.skills == SKILLS
    np.testing.assert_array_equal(welcome.rest_offsets, REST_OFFSETS.numpy())
    assert welcome.feel["apply_frames"] == 12 and welcome.limits.max_message_bytes == LIMIT
    assert set(welcome.model.__dict__) == {"trajectory", "motion"}

    first = client.control((0.0, 1.0), 0.8, "dribble", time=1.5)
    assert (first.start_frame, first.count, first.skill, first.seams, first.time) == (0, 1, "dribble", (0,), 1.5)
    assert first.rotations.shape == (1, 24, 4) and first.joints.shape == (1, 24, 3) and first.contacts.shape == (1, 6)
    assert first.trajectory.frame == 0 and first.trajectory.blended.shape == (45, 4)
    assert first.timings.batch == 1 and first.timings.model_ms > 0
    np.testing.assert_allclose(np.linalg.norm(first.rotations, axis=-1), 1.0, atol=1e-4)
    more = client.control((0.0, 1.0), 0.8, "dribble", frames=14)
    assert (more.start_frame, more.count) == (1, 14) and 12 in [more.start_frame + i for i in more.seams]
    assert client.control((0.0, 1.0), 0.8, "dribble", frames=0).count == 0

    assert client.config({"hfte_bias": 0.6})["hfte_bias"] == 0.6
    assert client.reset(seed=8) == 8
    assert client.control((0.0, 0.0), 0.0, "stand").start_frame == 0
    assert isinstance(client.ping(time=3.0), Pong)
    client.bye()
    if transport in CONNECTED:
        assert closed_by_server(client)
    else:
        with pytest.raises(ClientError, match="no_session"):
            client.control((0.0, 1.0), 0.8, "dribble")
    client.close()


BAD_MESSAGES = {
    "malformed msgpack": (b"\xc1\x00", "bad_msgpack", None),
    "msgpack cut short": (encode(control())[:30], "bad_msgpack", None),
    "not a map": (msgpack.packb([1, 2, 3]), "bad_msgpack", None),
    "wrong type": (encode(control(seq=3, intensity="high")), "bad_message", 3),
    "bool as int": (encode(control(seq=4, frames=True)), "bad_message", 4),
    "NaN": (encode(control(seq=5, intensity=math.nan)), "bad_message", 5),
    "infinity": (encode(control(seq=6, direction=[math.inf, 0.0])), "bad_message", 6),
    "unknown skill": (encode(control(seq=7, skill="fly")), "unknown_skill", 7),
    "unknown type": (encode({"type": "dance", "seq": 8}), "unknown_type", 8),
    "missing field": (encode({"type": "control", "seq": 9, "time": 0.0}), "bad_message", 9),
    "out of range": (encode(control(seq=10, frames=46)), "bad_message", 10),
    "config out of range": (encode({"type": "config", "seq": 11, "feel": {"apply_frames": 100}}), "bad_config", 11),
    "config unknown field": (encode({"type": "config", "seq": 12, "feel": {"bounce": 2.0}}), "bad_config", 12),
    "hello twice": (encode({"type": "hello", "version": VERSION, "client": "again"}), "already_open", None),
}


@pytest.mark.parametrize("transport", TRANSPORTS)
@pytest.mark.parametrize("case", BAD_MESSAGES)
def test_bad_input_is_answered_and_disturbs_no_one(server, bystander, transport, case):
    payload, code, seq = BAD_MESSAGES[case]
    with server.session(transport) as client:
        client.transport.send(payload)
        reply = error_reply(client, code, seq)
        assert reply.message and code in server.log()
        bystander.keeps_playing()
        assert client.control((0.0, 1.0), 0.5, "dribble").start_frame == 0, "the session goes on"
        client.bye()


def test_welcome_carries_the_feel_schema_and_its_ranges_are_what_config_accepts(server):
    with server.session("tcp") as client:
        schema = {entry["name"]: entry for entry in client.welcome.feel_schema}
        assert list(schema) == list(client.welcome.feel), "one schema entry per feel field, in order"
        assert list(client.welcome.feel_schema) == feel_schema()
        bias = schema["hfte_bias"]
        assert client.config({"hfte_bias": bias["max"]})["hfte_bias"] == bias["max"]
        client.transport.send(encode({"type": "config", "seq": 7, "feel": {"hfte_bias": bias["max"] + 0.5}}))
        refusal = error_reply(client, "bad_config", 7)
        assert f"{bias['min']:g}-{bias['max']:g}" in refusal.message, refusal.message

@pytest.mark.parametrize("transport", TRANSPORTS)
def test_requests_before_hello(server, bystander, transport):
    with server.connect(transport) as client:
        for message, seq in ((control(seq=1), 1), ({"type": "config", "seq": 2, "feel": {}}, 2),
                             ({"type": "reset", "seq": 3}, 3)):
            client.transport.send(encode(message))
            assert "hello first" in error_reply(client, "no_session", seq).message
        assert isinstance(client.ping(), Pong), "ping needs no session"
        with pytest.raises(ClientError, match="bad_config: ControlFeel.apply_frames must be 4-30"):
            client.hello(feel={"apply_frames": 2})
        bystander.keeps_playing()
        client.hello()
        assert client.control((0.0, 1.0), 0.5, "dribble").count == 1


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_version_mismatch_is_fatal(server, transport):
    with server.connect(transport) as client:
        with pytest.raises(ClientError) as caught:
            client.hello(version="2.0")
        assert caught.value.code == "version_mismatch" and caught.value.fatal
        if transport in CONNECTED:
            assert closed_by_server(client)
        else:
            assert client.hello().version == VERSION


def test_an_oversized_zeromq_message_is_refused_and_the_session_goes_on(server, bystander):
    with server.session("zmq") as client:
        client.transport.send(encode(control(pad="x" * LIMIT)))
        assert "over the limit" in error_reply(client, "too_large").message
        bystander.keeps_playing()
        assert client.control((0.0, 1.0), 0.5, "dribble").count == 1


def test_a_zeromq_message_of_several_frames_is_refused(server, bystander):
    with server.session("zmq") as client:
        client.transport.socket.send_multipart([b"", encode(control())])
        assert "one ZeroMQ frame" in error_reply(client, "bad_message").message
        bystander.keeps_playing()


@pytest.mark.parametrize("prefix, code", [((LIMIT + 1).to_bytes(4, "little"), "too_large"),
                                          (bytes(4), "bad_message"),
                                          ((100).to_bytes(4, "big"), "too_large")])
def test_a_broken_tcp_length_prefix_gets_an_error_then_the_connection_closes(server, bystander, prefix, code):
    with server.session("tcp") as client:
        client.transport.send_bytes(prefix + b"\x00" * 8)
        error_reply(client, code, fatal=True)
        assert closed_by_server(client)
        bystander.keeps_playing()


def test_a_tcp_message_split_across_reads_waits_for_its_end(server, bystander):
    with server.session("tcp") as client:
        framed = len(encode(control())).to_bytes(4, "little") + encode(control())
        client.transport.send_bytes(framed[:2])
        bystander.keeps_playing()
        client.transport.send_bytes(framed[2:20])
        with pytest.raises(TimeoutError):
            client.receive(timeout_s=0.3)
        client.transport.send_bytes(framed[20:] + framed)
        assert [client.receive().start_frame, client.receive().start_frame] == [0, 1]


def test_a_tcp_client_vanishing_mid_message_leaves_nothing_behind(server, bystander):
    client = server.session("tcp")
    session = client.welcome.session
    framed = len(encode(control())).to_bytes(4, "little") + encode(control())
    client.transport.send_bytes(framed[:25])
    client.close()
    bystander.keeps_playing()
    with client:
        welcome = client.reconnect(server.address("zmq"))
        assert welcome.resumed and welcome.session == session, "a session whose connection closed waits to be resumed"
        assert client.control((0.0, 1.0), 0.5, "dribble").start_frame == 0, "the cut control was never played"
        client.bye()


@pytest.mark.parametrize("transport", CONNECTED)
def test_queued_requests_are_answered_in_order(server, transport):
    with server.session(transport) as client:
        def move(seq):
            return Control(seq=seq, time=0.0, direction=(0.0, 1.0), intensity=0.9, skill="move", frames=10)
        sent = [Ping(seq=1, time=0.0), move(2), Config(seq=3, feel={"apply_frames": 5}), move(4), Ping(seq=5, time=0.0),
                Reset(seq=6), move(7)]
        for message in sent:   # all at once: they arrive within one tick or a few
            client.send(message)
        replies = [client.receive() for _ in sent]
        assert [reply.seq for reply in replies] == list(range(1, 8))
        assert [type(reply) for reply in replies] == [Pong, Frames, Configured, Frames, Pong, Ready, Frames]
        assert [replies[i].start_frame for i in (1, 3, 6)] == [0, 10, 0]
        assert [replies[3].start_frame + i for i in replies[3].seams] == [10, 15], "the new feel applies"


def test_eight_concurrent_sessions_share_batches(server):
    clients = [server.session(TRANSPORTS[i % len(TRANSPORTS)], seed=i) for i in range(8)]
    batches = []
    for round_ in range(6):
        for i, client in enumerate(clients):   # every client's control is out before any reply is read
            client.send(client.control_message((math.sin(i), math.cos(i)), 0.8, "dribble", frames=15))
        for client in clients:
            reply = client.receive()
            assert isinstance(reply, Frames) and (reply.start_frame, reply.count) == (15 * round_, 15)
            assert np.isfinite(reply.root).all()
            batches.append(reply.timings.batch)
    assert max(batches) >= 2, f"controls that arrived together went through the model alone: {batches}"
    for client in clients:
        client.bye()
        client.close()


def play_script(client: Client) -> list[np.ndarray]:
    client.hello(seed=11)
    frames = []
    for step, (skill, frames_wanted) in enumerate([("dribble", 5), ("dribble", 20), ("shoot", 7), ("move", 16)]):
        if step == 2:
            client.config({"apply_frames": 6})
        reply = client.control((math.sin(step), math.cos(step)), 0.3 + 0.2 * step, skill, frames=frames_wanted)
        frames += [reply.root, reply.rotations, reply.ball, reply.contacts]
    client.bye()
    client.close()
    return frames


def test_the_same_seed_and_messages_give_the_same_frames(server):
    first, *others = (play_script(server.connect(transport)) for transport in TRANSPORTS)
    for other in others:
        for a, b in zip(first, other):
            np.testing.assert_array_equal(a, b)


def test_a_zeromq_client_resumes_its_session_from_a_new_connection(server):
    old = server.session("zmq", seed=4)
    assert old.control((0.0, 1.0), 0.5, "dribble", frames=5).count == 5
    with server.session("zmq", resume=old.welcome.session, seed=99) as new:
        assert new.welcome.resumed and new.welcome.seed == 4
        assert new.control((0.0, 1.0), 0.5, "dribble").start_frame == 5
        with pytest.raises(ClientError, match="no_session"):
            old.control((0.0, 1.0), 0.5, "dribble")
        with server.session("tcp", resume="no-such-session") as stranger:
            assert not stranger.welcome.resumed
        new.bye()
    old.close()


@pytest.mark.parametrize("transport", CONNECTED)
def test_a_session_held_by_a_live_connection_is_not_taken_over(server, transport):
    with server.session(transport) as holder, server.session("zmq", resume=holder.welcome.session) as other:
        assert not other.welcome.resumed and other.welcome.session != holder.welcome.session
        assert holder.control((0.0, 1.0), 0.5, "dribble").count == 1


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_the_token_is_required(strict_server, transport):
    for token in (None, "guess"):
        with strict_server.connect(transport) as client:
            with pytest.raises(ClientError) as caught:
                client.hello(token=token)
            assert caught.value.code == "unauthorized" and caught.value.fatal
            if transport in CONNECTED:
                assert closed_by_server(client)
    with strict_server.session(transport, token=TOKEN) as client:
        client.bye()


def test_max_sessions(strict_server):
    first, second = (strict_server.session(transport, token=TOKEN) for transport in ("zmq", "ws"))
    with strict_server.connect("tcp") as third:
        with pytest.raises(ClientError) as caught:
            third.hello(token=TOKEN)
        assert caught.value.code == "server_full" and caught.value.fatal and closed_by_server(third)
    first.bye()
    with strict_server.session("zmq", token=TOKEN) as third:
        third.bye()
    second.bye()
    first.close()
    second.close()


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_idle_sessions_time_out_and_pinging_ones_do_not(strict_server, transport):
    idle, busy = strict_server.session(transport, token=TOKEN), strict_server.session("zmq", token=TOKEN)
    began = time.monotonic()
    while time.monotonic() - began < IDLE_S * 1.5:
        busy.ping()
        time.sleep(IDLE_S / 4)
    assert "send ping" in error_reply(idle, "idle_timeout", fatal=True).message
    if transport in CONNECTED:
        assert closed_by_server(idle)
    assert busy.control((0.0, 1.0), 0.5, "dribble").count == 1
    busy.bye()
    idle.close()
    busy.close()


def test_serve_refuses_to_listen_off_loopback_without_a_token(tiny_model_dir, monkeypatch, capsys):
    monkeypatch.delenv("SMGDIFF_TOKEN", raising=False)
    assert main(["serve", "--model", str(tiny_model_dir), "--host", "0.0.0.0"]) == 2
    assert "--token" in capsys.readouterr().err


def test_every_command_has_help(capsys):
    for command in (["serve"], ["protocol"], ["protocol", "vectors"]):
        with pytest.raises(SystemExit) as exited:
            main([*command, "--help"])
        assert exited.value.code == 0
    assert "ZeroMQ" in capsys.readouterr().out


def test_serve_says_when_its_port_is_taken(server, tiny_model_dir, capsys):
    assert main(["serve", "--model", str(tiny_model_dir), "--port", "0", "--tcp-port", str(server.ports["tcp"])]) == 2
    assert "Address already in use" in capsys.readouterr().err
