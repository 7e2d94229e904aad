"""Serving many players (issue 23, goal 3) on real server processes and sockets with the tiny
model: late frames and the loop's tick time in `smgdiff bench server`, and `smgdiff serve
--workers N` (sessions played by worker processes: the same frames as in one process, and a
worker that dies is started again while its sessions end with `worker_failed`)."""
import math
import os
import re
import signal
import time

import numpy as np
import pytest

from server_process import ServerProcess, closed_by_server
from smgdiff.bench.server import ClientLog, run_server_bench
from smgdiff.control.controller import Control as Input
from smgdiff.control.controller import Engine
from smgdiff.motion.clip import FPS
from smgdiff.server.client import Client
from smgdiff.server.protocol import Error, Frames

DELAY_MS = 150       # each generation slowed this much (--test-generation-delay)
SLACK = 4 * FPS      # frames of lead: 4 s, more than the 3 s row


def test_a_slowed_engine_makes_a_client_without_lead_read_late_frames_and_one_with_a_generous_lead_none(
        tiny_model_dir):
    printed = []
    results = run_server_bench(tiny_model_dir, [1], seconds=3.0, transport="zmq", threads=1, out=printed.append,
                               lead=1, server_options=("--test-generation-delay", str(DELAY_MS), "--workers", "1"))
    figures = results["eager", 1]
    client = figures["clients"][0]
    generations = len(client.model_ms)
    assert generations >= 3 and min(client.model_ms) >= DELAY_MS     # the delay is the server's, in every one
    # One frame of lead does not cover a generation's reply: each reply that ran one arrived late.
    assert client.late_frames(1) >= generations
    assert client.late_frames(0) >= len(client.arrivals)            # no reply takes no time
    assert client.late_frames(0) >= client.late_frames(1) >= client.late_frames(15) >= client.late_frames(SLACK)
    # A lead longer than the whole row covers every reply, however slow this busy machine is.
    assert client.late_frames(SLACK) == 0
    assert figures["late_frames"] == client.late_frames(1) == figures["late_frames_per_client"][0]
    row = next(line.split() for line in printed if line.strip().startswith("1 "))
    assert int(row[-1]) == figures["late_frames"]
    # The loop's tick, from the server's statistics line: in one process a tick that played a
    # generation holds it.
    tick_p50, tick_p99 = figures["loop_tick_ms"]
    assert tick_p99 >= DELAY_MS > tick_p50
    assert figures["batch_step_ms"][1] >= DELAY_MS


def test_frames_that_never_arrived_before_the_client_stopped_are_late():
    log = ClientLog(arrivals=[0.01, 0.02, 0.5], stopped=1.0)
    # frame 0 plays at 2/30 s, 1 at 3/30, 2 at 4/30 (late), and frames 3..28 were due by 1 s: missing
    assert log.late_frames(2) == 1 + (int(1.0 * FPS) - 2 + 1 - 3)
    assert ClientLog(arrivals=[0.01], stopped=0.02).late_frames(2) == 0


@pytest.fixture(scope="module")
def one_process(tiny_model_dir, tmp_path_factory):
    process = ServerProcess(tiny_model_dir, tmp_path_factory.mktemp("one") / "serve.log", "--workers", "1",
                            "--spread-regenerations")
    yield process
    assert "Traceback" not in process.stop(signal.SIGTERM)


@pytest.fixture(scope="module")
def two_workers(tiny_model_dir, tmp_path_factory):
    process = ServerProcess(tiny_model_dir, tmp_path_factory.mktemp("two") / "serve.log", "--workers", "2",
                            "--spread-regenerations")
    yield process
    process.stop(signal.SIGTERM)


def play_script(client: Client) -> list[np.ndarray]:
    """Skills, turns, a config change, a new ball, a reset and a control longer than a generation."""
    client.hello(seed=23, feel={"apply_frames": 12})
    frames = []
    script = [("dribble", 5), ("dribble", 20), ("shoot", 7), ("move", 45), ("trick", 9), ("dribble", 30)]
    for step, (skill, count) in enumerate(script):
        if step == 2:
            client.config({"apply_frames": 6})
        if step == 4:
            client.reset(seed=5)
        reply = client.control((math.sin(step), math.cos(step)), 0.3 + 0.1 * step, skill, frames=count,
                               new_ball=step == 3)
        frames += [reply.root, reply.rotations, reply.ball, reply.contacts, np.array(reply.seams)]
    client.bye()
    client.close()
    return frames


def worker_of(server: ServerProcess, session: str) -> int:
    return int(re.search(rf"session {session[:8]}: opened for .*worker (\d+)\)", server.log())[1])


def test_frames_through_two_workers_are_the_frames_of_one_process(one_process, two_workers):
    # Each server has one other session open (so the scripted one gets the same regeneration phase
    # on both); on the workers' server it holds worker 0, and the scripted session goes to worker 1.
    with two_workers.session("zmq", seed=1) as first:
        scripted = two_workers.connect("tcp")
        through_workers = play_script(scripted)
        assert {worker_of(two_workers, first.welcome.session), worker_of(two_workers, scripted.welcome.session)} \
            == {0, 1}
        first.bye()
    with one_process.session("zmq", seed=1) as first:
        alone = play_script(one_process.connect("tcp"))
        first.bye()
    assert len(alone) == len(through_workers)
    for a, b in zip(alone, through_workers):
        np.testing.assert_array_equal(a, b)


def worker_pids(server: ServerProcess) -> dict[int, int]:
    """The newest pid of each worker, from the log."""
    return {int(index): int(pid) for index, pid in re.findall(r"worker (\d+) \(pid (\d+)\) ready", server.log())}


def test_a_killed_worker_is_started_again_and_its_session_ends_with_worker_failed(two_workers):
    a, b = two_workers.session("tcp", seed=2), two_workers.session("zmq", seed=3)
    assert a.control((0.0, 1.0), 0.5, "dribble", frames=3).count == 3
    assert b.control((1.0, 0.0), 0.5, "move", frames=3).count == 3
    victim = worker_of(two_workers, a.welcome.session)
    assert worker_of(two_workers, b.welcome.session) != victim
    old_pid = worker_pids(two_workers)[victim]
    os.kill(old_pid, signal.SIGKILL)
    # The session on the dead worker is told, fatally, and its TCP connection closes.
    a.send(a.control_message((0.0, 1.0), 0.5, "dribble"))
    reply = a.receive()
    assert isinstance(reply, Error) and reply.code == "worker_failed" and reply.fatal, reply
    assert "died" in reply.message and "start a new session" in reply.message
    assert closed_by_server(a)
    # The other worker's session plays on, frame after frame.
    for start in range(3, 9):
        frames = b.control((1.0, 0.0), 0.5, "move")
        assert isinstance(frames, Frames) and frames.start_frame == start
    # Goodbye before the wait below: a restart can take longer than the idle timeout (30 s) on a
    # loaded machine, and the server ends an idle session then.
    b.bye()
    b.close()
    # The worker is started again and takes new sessions.
    deadline = time.monotonic() + 120
    while worker_pids(two_workers)[victim] == old_pid:
        assert time.monotonic() < deadline, two_workers.log()[-3000:]
        time.sleep(0.2)
    others = [two_workers.session("ws", seed=4 + i) for i in range(2)]
    assert victim in {worker_of(two_workers, c.welcome.session) for c in others}
    for client in others:
        assert client.control((0.0, 1.0), 0.5, "dribble", frames=2).count == 2
        client.bye()
        client.close()
    log = two_workers.log()
    assert f"worker {victim} (pid {old_pid}) died" in log and "worker_failed (fatal)" in log
    assert "Traceback" not in log


def regenerations(client: Client, frames: int) -> list[int]:
    """Plays `frames` one-frame controls straight ahead; the frames at which a generation began."""
    seams = []
    for _ in range(frames):
        reply = client.control((0.0, 1.0), 0.6, "dribble")
        seams += [reply.start_frame + seam for seam in reply.seams]
    return seams


def test_sessions_started_together_regenerate_in_different_ticks(one_process):
    clients = [one_process.session(transport, seed=7) for transport in ("zmq", "tcp", "ws")]
    seams = [[] for _ in clients]
    for _ in range(40):   # in lockstep: each client's control is answered before the next one's goes
        for client, found in zip(clients, seams):
            found += regenerations(client, 1)
    # The first generation of each plays 15 frames (apply_frames) more its phase 0, 1, 2; from there
    # on every 15 frames, each in its own tick.
    assert seams == [[0, 15, 30], [0, 16, 31], [0, 17, 32]]
    for client in clients:
        client.bye()
        client.close()


def test_a_session_alone_plays_the_frames_it_played_before_phases(one_process, tiny_model_dir, one_thread):
    """Alone on the server a session gets phase 0: the frames of a controller that has none."""
    engine = Engine.load(tiny_model_dir)
    controller = engine.new_controller(seed=9)
    with one_process.session("tcp", seed=9) as client:
        for step, (skill, count) in enumerate([("dribble", 20), ("shoot", 12), ("move", 30)]):
            direction = (math.sin(step), math.cos(step))
            served = client.control(direction, 0.7, skill, frames=count)
            local = controller.step(Input(direction, 0.7, skill), count)
            assert served.seams == tuple(local.seams)
            for name in ("root", "rotations", "ball", "contacts"):
                np.testing.assert_array_equal(getattr(served, name), getattr(local, name))
        client.bye()


def test_a_phase_delays_only_the_first_regeneration_after_a_start_or_reset(tiny_model_dir, one_thread):
    engine = Engine.load(tiny_model_dir)
    control = Input((0.0, 1.0), 0.6, "dribble")
    plain, phased = engine.new_controller(seed=3), engine.new_controller(seed=3, phase=4)
    assert plain.step(control, 40).seams == [0, 15, 30]
    assert phased.step(control, 40).seams == [0, 19, 34]
    phased.reset()
    assert phased.step(control, 25).seams == [0, 19]


def test_a_worker_answers_every_step_when_one_sessions_open_failed_and_keeps_serving(tiny_model_dir, one_thread):
    """_serve, the worker's loop body, over a real PAIR socket: a session whose player could not be
    made (a bad seed in its "open") and a change to it are logged, not fatal; its control is answered
    with an error in its chunk's place, and the other session's control in the same batch plays."""
    import zmq
    from smgdiff.server.workers import _serve
    engine = Engine.load(tiny_model_dir)
    context = zmq.Context()
    front, worker = context.socket(zmq.PAIR), context.socket(zmq.PAIR)
    try:
        port = front.bind_to_random_port("tcp://127.0.0.1")
        worker.connect(f"tcp://127.0.0.1:{port}")
        controllers = {}
        control = Input((0.0, 1.0), 0.6, "dribble")
        assert _serve(engine, controllers, [("open", "good-session", 3, None, 0),
                                            ("open", "bad-session", "not a seed", None, 0),
                                            ("configure", "bad-session", {"turn_rate": 7.0}),
                                            ("step", [("bad-session", control, 6), ("good-session", control, 6)])],
                      worker)
        assert front.poll(5000)
        kind, played, step_ms = front.recv_pyobj()
        assert kind == "played" and [sid for sid, _, _ in played] == ["bad-session", "good-session"]
        assert isinstance(played[0][1], RuntimeError) and "no player" in str(played[0][1])
        local = engine.new_controller(seed=3).step(control, 6)
        np.testing.assert_array_equal(played[1][1].root, local.root)
        assert set(controllers) == {"good-session"} and step_ms >= 0.0
        assert not _serve(engine, controllers, [("stop",)], worker)
    finally:
        front.close(linger=0)
        worker.close(linger=0)
        context.term()


def test_serve_without_workers_starts_one_per_core_and_plays(tiny_model_dir, tmp_path):
    """--workers' default: one worker per CPU core this process may use (1 on a GPU), so a plain
    `smgdiff serve` uses the machine's cores."""
    from smgdiff.cli.serve import default_workers
    from smgdiff.server.process import ServerProcess as PlainServerProcess
    cores = len(os.sched_getaffinity(0))
    assert default_workers("cpu") == cores and default_workers("cuda") == 1
    server = PlainServerProcess(tiny_model_dir, tmp_path / "serve.log", startup_s=240)
    try:
        client = Client.connect(server.address("tcp"), timeout_s=60)
        client.hello(seed=2)
        assert client.control((0.0, 1.0), 0.6, "dribble", frames=6).count == 6
        client.bye()
        client.close()
        log = server.log()
        assert (f"starting {cores} worker processes" in log) == (cores >= 2), log[-2000:]
    finally:
        server.stop(signal.SIGTERM, timeout_s=90.0)


def test_a_worker_whose_model_no_longer_loads_is_not_started_again_and_the_others_play_on(
        tiny_model_dir, tmp_path):
    """The model's file is broken under a running server, then a worker dies: its restart cannot
    load the model, says why once, and is not tried again; new sessions go to the other worker."""
    import shutil
    model = tmp_path / "model"
    shutil.copytree(tiny_model_dir, model)
    server = ServerProcess(model, tmp_path / "serve.log", "--workers", "2")
    try:
        (model / "trajectory.pt").write_bytes(b"not a checkpoint")
        victim_pid = worker_pids(server)[0]
        os.kill(victim_pid, signal.SIGKILL)
        deadline = time.monotonic() + 120
        while "worker 0 did not start again" not in server.log():
            assert time.monotonic() < deadline, server.log()[-3000:]
            time.sleep(0.2)
        time.sleep(2.0)   # a loop of restarts would show more starts by now
        log = server.log()
        assert log.count("worker 0 did not start again") == 1 and "trajectory.pt" in log
        for seed in (5, 6):
            with server.session("tcp", seed=seed) as client:
                assert client.control((0.0, 1.0), 0.5, "dribble", frames=2).count == 2
                assert worker_of(server, client.welcome.session) == 1
                client.bye()
    finally:
        server.stop(signal.SIGTERM)
