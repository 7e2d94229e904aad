"""Issue 24 against a real `smgdiff serve` on real sockets: no session is ever sent a non-finite
value or keeps a non-finite past; a session the server ends is told why and its connection
closed; a flood waits its turn and its excess is answered; a dropped connection's session
resumes; a wrong token of any type is fatal; an error's size is bounded."""
import contextlib
import math
import re
import signal
import socket
import threading
import time

import numpy as np
import pytest

from server_process import WAIT_S, ServerProcess, closed_by_server
from smgdiff.cli import main
from smgdiff.control.controller import Control as Input
from smgdiff.control.controller import Engine, FrameChunk
from smgdiff.models.checkpoint import load_checkpoint, save_checkpoint
from smgdiff.models.pipeline import MOTION_FILE, TRAJECTORY_FILE
from smgdiff.server.client import ServerClosed
from smgdiff.server.protocol import (MAX_ERROR_MESSAGE_BYTES, PER_FRAME_ARRAYS, Config, Error, Frames, encode,
                                     encode_message)
from smgdiff.skills import SKILLS

TRANSPORTS = ("zmq", "tcp", "ws")
CONNECTED = ("tcp", "ws")   # transports whose peers are connections, closed with their session
POISONED_SKILL = "shoot"
TOKEN_GUESS = "s3cret"
FLOOD_S = 90.0    # a busy machine takes a while to read a flood of 30,000 messages


def wait_for_log(server, text: str, timeout_s: float = WAIT_S) -> str:
    deadline = time.monotonic() + timeout_s
    while text not in (log := server.log()):
        assert time.monotonic() < deadline, f"the server never logged {text!r}:\n{log[-3000:]}"
        time.sleep(0.05)
    return log


def assert_finite(frames: Frames) -> None:
    arrays = {name: getattr(frames, name) for name in PER_FRAME_ARRAYS}
    if frames.trajectory is not None:
        arrays.update({f"trajectory.{name}": getattr(frames.trajectory, name) for name in ("wished", "predicted", "blended")})
    for name, array in arrays.items():
        assert np.isfinite(array).all(), f"frames {frames.seq}: {name} is not finite"


@pytest.fixture(scope="module")
def server(tiny_model_dir, tmp_path_factory):
    process = ServerProcess(tiny_model_dir, tmp_path_factory.mktemp("server") / "serve.log")
    yield process
    log = process.stop(signal.SIGTERM)
    assert "Traceback" not in log


@pytest.fixture(scope="module")
def poisoned_model_dir(tiny_model_dir, tmp_path_factory):
    """The tiny model with the trajectory model's embedding of one skill set to NaN: every
    generation of that skill comes out NaN, as a broken checkpoint or an overflow would."""
    out = tmp_path_factory.mktemp("poisoned")
    trajectory = load_checkpoint(tiny_model_dir / TRAJECTORY_FILE)
    trajectory["ema"]["skill.weight"][SKILLS.index(POISONED_SKILL)] = math.nan
    save_checkpoint(out / TRAJECTORY_FILE, trajectory)
    save_checkpoint(out / MOTION_FILE, load_checkpoint(tiny_model_dir / MOTION_FILE))
    return out


def kill(process) -> None:
    """Ends a test's own server if the test failed before stopping it."""
    if process.process.poll() is None:
        process.process.kill()
        process.process.wait()


# -- poisoned sessions -----------------------------------------------------------------------------

HUGE_DIRECTIONS = [(1e39, 0.0), (0.0, -1e39), (1e308, 1e308), (-1.7e308, 1e-300),
                   (float(np.finfo(np.float32).max),) * 2, (3e38, 0.0)]


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_a_huge_direction_is_played_as_its_heading_and_leaves_the_session_finite(server, transport):
    with server.session(transport, seed=3) as client, server.session("zmq", seed=3) as same:
        for direction in HUGE_DIRECTIONS:
            reply = client.control(direction, 0.8, "dribble", frames=5)
            assert_finite(reply)
            unit = np.array(direction) / max(abs(d) for d in direction)
            twin = same.control(tuple(unit / np.linalg.norm(unit)), 0.8, "dribble", frames=5)
            np.testing.assert_allclose(reply.root, twin.root, atol=1e-5, err_msg="its length is ignored")
        for _ in range(3):
            assert_finite(client.control((0.0, 1.0), 0.8, "dribble", frames=15))


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_a_generation_that_comes_out_not_finite_is_not_played_and_the_session_recovers(
        poisoned_model_dir, tmp_path, transport):
    process = ServerProcess(poisoned_model_dir, tmp_path / "serve.log")
    try:
        with process.session(transport) as client, process.session("zmq") as batch_mate:
            before = client.control((0.0, 1.0), 0.8, "dribble", frames=20)
            assert_finite(before)
            # Both ask at once, so the poisoned generation shares its batch.
            client.send(client.control_message((0.0, 1.0), 0.8, POISONED_SKILL, frames=30))
            batch_mate.send(batch_mate.control_message((1.0, 0.0), 0.8, "dribble", frames=30))
            poisoned, beside = client.receive(), batch_mate.receive()
            assert isinstance(poisoned, Frames) and isinstance(beside, Frames)
            assert_finite(poisoned)
            assert_finite(beside)
            # The player holds its last good frame (the last one sent before) where the model failed.
            np.testing.assert_allclose(poisoned.root, np.repeat(before.root[-1:], 30, axis=0), atol=1e-4)
            assert np.ptp(beside.root[:, 0]) > 0, "a batch-mate plays on"
            assert_finite(client.control((0.0, 1.0), 0.8, POISONED_SKILL, frames=30))
            after = client.control((0.0, 1.0), 0.8, "dribble", frames=30)
            assert_finite(after)
            assert after.start_frame == 80 and np.linalg.norm(after.root[-1] - after.root[0]) > 0.01, \
                "a finite generation plays again"
        log = process.stop(signal.SIGTERM)
    finally:
        kill(process)
    assert log.count("was not finite") == 1, "logged once per session, not once per generation"
    held = re.search(r"(\d+) of its generations were not finite", log)
    assert held and int(held[1]) >= 2, log[-2000:]
    assert "Traceback" not in log


# -- half-dead connections ---------------------------------------------------------------------------

def flood_without_reading(client, count: int) -> None:
    payload = encode_message(client.control_message((0.0, 1.0), 0.5, "dribble", frames=0))
    for _ in range(count):
        client.transport.send(payload)


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_a_client_that_stops_reading_gets_a_fatal_error_and_a_closed_connection(server, transport):
    with server.session(transport) as client, server.session("zmq") as bystander:
        session = client.welcome.session
        flood_without_reading(client, 30000)
        wait_for_log(server, f"session {session[:8]} ended (its replies went unread", timeout_s=FLOOD_S)
        assert bystander.control((0.0, 1.0), 0.5, "dribble").count == 1, "others play on"
        replies = []
        while True:
            try:
                replies.append(client.receive(timeout_s=WAIT_S))
            except ServerClosed:
                assert transport in CONNECTED
                break
            if isinstance(replies[-1], Error) and replies[-1].fatal:
                break
        # Before it: frames, and the controls sent past the waiting limit answered rate_limited.
        assert all(isinstance(reply, Frames) or (reply.code, reply.fatal) == ("rate_limited", False)
                   for reply in replies[:-1]) and len(replies) > 100
        last = replies[-1]
        assert isinstance(last, Error) and (last.code, last.fatal) == ("not_reading", True), last
        assert "read" in last.message
        if transport in CONNECTED:
            assert closed_by_server(client), "the connection is closed after the fatal error"
        else:
            assert no_session_after_replies(client)


def no_session_after_replies(client) -> bool:
    """A ZeroMQ peer whose session ended: what it still gets are answers to controls it sent
    after, all `no_session`, then its ping's pong."""
    client.send(client.control_message((0.0, 1.0), 0.5, "dribble"))
    while True:
        reply = client.receive(timeout_s=WAIT_S)
        if isinstance(reply, Error) and reply.code == "no_session":
            return True
        assert isinstance(reply, Error) and reply.code in ("no_session", "rate_limited"), reply


@pytest.fixture(scope="module")
def quick_server(tiny_model_dir, tmp_path_factory):
    """A server whose idle timeout (and so its close grace and resume window) is 2 s."""
    process = ServerProcess(tiny_model_dir, tmp_path_factory.mktemp("quick") / "serve.log", "--idle-timeout", "2")
    yield process
    log = process.stop(signal.SIGTERM)
    assert "Traceback" not in log


def test_a_tcp_client_that_never_reads_again_is_closed_after_the_grace(quick_server):
    """Its session ends with a fatal error (not_reading, or idle_timeout while the server reads
    the flood), and the connection is closed within the grace even though nothing is read."""
    client = quick_server.session("tcp")
    client.transport.socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    # From a thread: once the server closes, a blocked send learns it only at TCP's next probe.
    def flood():
        with contextlib.suppress(OSError):   # the reset, when the server closes before it is done
            flood_without_reading(client, 30000)
    flooding = threading.Thread(target=flood, daemon=True)
    flooding.start()
    log = wait_for_log(quick_server, f"session {client.welcome.session[:8]} ended (", timeout_s=FLOOD_S)
    assert re.search(f"session {client.welcome.session[:8]} ended \\((its replies went unread|fatal idle_timeout)", log)
    client.transport.socket.settimeout(WAIT_S)
    with pytest.raises((ConnectionResetError, ServerClosed)):
        while True:
            if not client.transport.socket.recv(1 << 20):
                raise ServerClosed("closed")
    client.close()


# -- fairness under floods ---------------------------------------------------------------------------

def drain(client) -> list:
    """The replies that have arrived, without waiting for more."""
    replies = []
    while True:
        try:
            replies.append(client.receive(timeout_s=0.001))
        except TimeoutError:
            return replies


def flooder_frames_while_waiting(good, flooder, rounds: int, flooded: list) -> list[int]:
    """For each of `rounds` controls of `good`, how many of the flooder's Frames replies came
    while it waited for its own (all of them gathered in `flooded`); every good reply must
    follow on from the one before."""
    counts, frame = [], good.control((0.0, 1.0), 0.6, "dribble").start_frame + 1
    for _ in range(rounds):
        flooded += drain(flooder)
        good.send(good.control_message((0.0, 1.0), 0.6, "dribble", frames=2))
        seen = 0
        while True:
            replies = drain(flooder)
            flooded += replies
            seen += sum(isinstance(reply, Frames) for reply in replies)
            try:
                reply = good.receive(timeout_s=0.002)
                break
            except TimeoutError:
                continue
        assert isinstance(reply, Frames) and reply.start_frame == frame, reply
        frame += 2
        counts.append(seen)
    return counts


@pytest.mark.parametrize("transport", TRANSPORTS)
@pytest.mark.parametrize("frames", [1, 45])
def test_a_flood_gets_one_control_a_round_and_its_excess_is_answered_rate_limited(server, transport, frames):
    with server.session(transport) as flooder, server.session("zmq") as good:
        sent = [flooder.control_message((1.0, 0.0), 0.9, "move", frames=frames) for _ in range(300)]
        for message in sent:
            flooder.send(message)
        replies = []
        counts = flooder_frames_while_waiting(good, flooder, 10, replies)
        # One round a tick: a few flooder replies per wait; before the rounds, the good session
        # waited behind every control the flooder had queued (hundreds). The median, since the
        # count is seen from here: replies sent earlier can arrive late when this busy machine
        # deschedules the test, as one wait in ten sometimes shows.
        assert sorted(counts)[len(counts) // 2] <= 4, f"the good session waited behind {counts} flooder controls"
        while len(replies) < len(sent):
            replies.append(flooder.receive())
    played = [reply for reply in replies if isinstance(reply, Frames)]
    refused = [reply for reply in replies if not isinstance(reply, Frames)]
    assert all(isinstance(reply, Error) and (reply.code, reply.fatal) == ("rate_limited", False)
               for reply in refused), {(type(reply).__name__, getattr(reply, "code", "")) for reply in refused}
    assert refused and "waiting" in refused[0].message
    assert sorted(reply.seq for reply in replies) == [message.seq for message in sent], "one reply each"
    assert [reply.seq for reply in played] == sorted(reply.seq for reply in played), "played in order"
    assert [reply.start_frame for reply in played] == [frames * i for i in range(len(played))]



# -- resumable sessions ------------------------------------------------------------------------------

def play(client, count: int) -> list[np.ndarray]:
    return [client.control((math.sin(i / 3), math.cos(i / 3)), 0.7, "dribble", frames=4).root for i in range(count)]


@pytest.mark.parametrize("transport", CONNECTED)
def test_a_session_resumes_after_its_connection_drops_and_plays_on_as_if_it_had_not(server, transport):
    dropped, steady = server.session(transport, seed=21), server.session(transport, seed=21)
    session = dropped.welcome.session
    before = play(dropped, 3)
    dropped.transport.close()   # a network blip: no bye
    wait_for_log(server, f"session {session[:8]} resumable")
    with server.session(transport, resume=session, seed=99) as again:
        assert again.welcome.resumed and again.welcome.seed == 21 and again.welcome.resume_failed is None
        after = [again.control((math.sin(i / 3), math.cos(i / 3)), 0.7, "dribble", frames=4) for i in range(3, 6)]
        assert after[0].start_frame == 12, "the same player, from the same frame"
        for a, b in zip(before + [reply.root for reply in after], play(steady, 6)):
            np.testing.assert_allclose(a, b, atol=1e-5)
        again.bye()
    steady.close()


def test_resume_says_why_it_did_not(server, tiny_model_dir, tmp_path):
    with server.session("tcp") as holder:
        with server.session("ws", resume=holder.welcome.session) as other:
            assert not other.welcome.resumed and other.welcome.resume_failed == "in_use"
        holder.bye()
        with server.session("zmq", resume=holder.welcome.session) as late:
            assert not late.welcome.resumed and late.welcome.resume_failed == "ended"
        old = holder.welcome.session
    restarted = ServerProcess(tiny_model_dir, tmp_path / "serve.log")
    try:
        with restarted.session("tcp", resume=old) as client:
            assert not client.welcome.resumed and client.welcome.resume_failed == "server_restarted"
        restarted.stop(signal.SIGTERM)
    finally:
        kill(restarted)


def test_a_dropped_session_not_resumed_in_time_ends(quick_server):
    client = quick_server.session("tcp")
    session = client.welcome.session
    client.transport.close()
    wait_for_log(quick_server, f"session {session[:8]} ended (not resumed within 2 s")
    with quick_server.session("tcp", resume=session) as late:
        assert not late.welcome.resumed and late.welcome.resume_failed == "ended"


# -- smaller gaps -------------------------------------------------------------------------------------

@pytest.mark.parametrize("transport", CONNECTED)
def test_a_wrong_typed_token_is_unauthorized_and_closes_the_connection(server, transport):
    for token in (7, [TOKEN_GUESS], TOKEN_GUESS.encode()):
        with server.connect(transport) as client:
            client.transport.send(encode({"type": "hello", "version": "1.1", "client": "fuzz", "token": token}))
            reply = client.receive()
            assert isinstance(reply, Error) and (reply.code, reply.fatal) == ("unauthorized", True), reply
            assert closed_by_server(client)


def test_an_error_listing_what_it_refuses_is_cut_to_the_bound(server):
    with server.session("tcp") as client:
        client.send(Config(seq=5, feel={f"knob_{i}": 1.0 for i in range(5000)}))
        reply = client.receive()
        assert isinstance(reply, Error) and (reply.code, reply.seq) == ("bad_config", 5)
        assert len(reply.message.encode()) <= MAX_ERROR_MESSAGE_BYTES and reply.message.endswith("(cut to the limit)")
        assert client.ping().seq is not None, "the session goes on"


def test_bench_server_with_a_flood_prints_what_the_flooder_was_served(tiny_model_dir, capsys):
    assert main(["bench", "server", "--model", str(tiny_model_dir), "--clients", "1", "--seconds", "2",
                 "--flood", "controls"]) == 0
    served = re.search(r"flood beside it: (\d+) controls sent, (\d+) played .* (\d+) answered rate_limited",
                       capsys.readouterr().out)
    assert served and int(served[2]) > 0 and int(served[3]) > 0, "the flooder is served, and its excess refused"


def test_a_control_played_a_generation_a_round_gives_the_frames_it_gives_at_once(tiny_model_dir, one_thread):
    """The server plays a long control over several rounds, one generation each: the frames are
    exactly those of playing it at once."""
    engine = Engine.load(tiny_model_dir)
    whole, pieces = engine.new_controller(seed=5), engine.new_controller(seed=5)
    for frames, skill in ((45, "dribble"), (7, "dribble"), (45, "shoot")):
        control = Input((0.3, 1.0), 0.8, skill)
        at_once = whole.step(control, frames)
        chunks = []
        while sum(chunk.count for chunk in chunks) < frames:
            left = frames - sum(chunk.count for chunk in chunks)
            chunks.append(engine.step_many([(pieces, control, left)], generations_each=1)[0])
            assert len(chunks[-1].seams) <= 1, "one generation a round"
        assert frames < 15 or len(chunks) >= 3
        joined = FrameChunk.joined(chunks)
        assert (joined.start_frame, joined.seams, joined.skill) == (at_once.start_frame, at_once.seams, at_once.skill)
        for name in ("root", "rotations", "joints", "ball", "ball_control", "contacts"):
            np.testing.assert_array_equal(getattr(joined, name), getattr(at_once, name))
