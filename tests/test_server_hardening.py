"""Issue 24 against a real `smgdiff serve` on real sockets: no session is ever sent a non-finite
value or keeps a non-finite past, and a session the server ends is told why, its connection
closed."""
import math
import re
import signal
import socket
import time

import numpy as np
import pytest

from server_process import WAIT_S, ServerProcess
from smgdiff.models.checkpoint import load_checkpoint, save_checkpoint
from smgdiff.models.pipeline import MOTION_FILE, TRAJECTORY_FILE
from smgdiff.server.client import ServerClosed
from smgdiff.server.protocol import PER_FRAME_ARRAYS, Error, Frames, encode_message
from smgdiff.skills import SKILLS

TRANSPORTS = ("zmq", "tcp", "ws")
CONNECTED = ("tcp", "ws")   # transports whose peers are connections, closed with their session
POISONED_SKILL = "shoot"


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
        wait_for_log(server, f"session {session[:8]} ended (its replies went unread")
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
        assert all(isinstance(reply, Frames) for reply in replies[:-1]) and len(replies) > 100
        last = replies[-1]
        assert isinstance(last, Error) and (last.code, last.fatal) == ("not_reading", True), last
        assert "read" in last.message
        if transport in CONNECTED:
            assert client_closed(client), "the connection is closed after the fatal error"
        else:
            assert no_session_after_replies(client)


def client_closed(client) -> bool:
    try:
        client.receive(timeout_s=WAIT_S)
    except ServerClosed:
        return True
    return False


def no_session_after_replies(client) -> bool:
    """A ZeroMQ peer whose session ended: what it still gets are answers to controls it sent
    after, all `no_session`, then its ping's pong."""
    client.send(client.control_message((0.0, 1.0), 0.5, "dribble"))
    while True:
        reply = client.receive(timeout_s=WAIT_S)
        if isinstance(reply, Error) and reply.code == "no_session":
            return True
        assert isinstance(reply, Error) and reply.code in ("no_session", "rate_limited"), reply


def test_a_tcp_client_that_never_reads_again_is_closed_after_the_grace(tiny_model_dir, tmp_path):
    process = ServerProcess(tiny_model_dir, tmp_path / "serve.log", "--idle-timeout", "2")
    try:
        client = process.session("tcp")
        client.transport.socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        flood_without_reading(client, 30000)
        wait_for_log(process, "ended (its replies went unread")
        wait_for_log(process, "closed before its last replies were read")
        client.transport.socket.settimeout(WAIT_S)
        with pytest.raises((ConnectionResetError, ServerClosed)):
            while True:
                if not client.transport.socket.recv(1 << 20):
                    raise ServerClosed("closed")
        client.close()
        log = process.stop(signal.SIGTERM)
    finally:
        kill(process)
    assert "Traceback" not in log

