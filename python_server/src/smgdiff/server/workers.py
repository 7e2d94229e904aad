"""Worker processes for `smgdiff serve --workers N` (N >= 2): each holds its own Engine and the
controllers of the sessions given to it, so generations of different sessions run on several
cores at once.

The front process (server.Server) keeps every transport, the protocol checks, the limits and the
session table; a session is given to one worker when it opens (the ready worker with the fewest
sessions) and all its model work goes there, in the order the front sends it, over one pyzmq
PAIR socket per worker (pickled tuples on loopback). A worker takes everything that has arrived,
and plays the controls among it as one `Engine.step_many` batch. The front does not wait for a
worker: a session's control is in flight until its worker's answer comes, while the front goes
on reading and answering everything else.

The front mirrors what it needs to answer at once (`RemoteController`: the seed, the feel, the
frame), so `config`, `reset` and `hello` are answered without a round trip to the worker: the
feel is checked in the front with the same `ControlFeel.updated` the worker then applies.

A worker that dies is started again; its sessions' state is gone, so the front ends each with the
fatal error `worker_failed` (protocol/PROTOCOL.md section 6).
"""
import logging
import multiprocessing
import os
import signal
import sys
import time
from collections import deque
from dataclasses import dataclass, field

import zmq

from ..control.controller import Engine, FrameChunk
from ..control.feel import ControlFeel
from ..errors import UserError

log = logging.getLogger("smgdiff.server")

READY_S = 600.0            # a worker's start (the model's load and warm-up) may take this long
GENERATIONS_PER_ROUND = 1  # a session's share of a round: a longer control goes on next round
_PARENT_CHECK_S = 1.0      # a worker whose front is gone stops within about this long


def step_each(engine: Engine, requests: list) -> list:
    """step_many for all; if that fails, each session alone, so a bad session fails alone (its
    exception takes the place of its chunk)."""
    try:
        return engine.step_many(requests, GENERATIONS_PER_ROUND)
    except Exception as error:
        if len(requests) == 1:
            return [error]
        log.exception("a batch of %d sessions failed; stepping each alone", len(requests))
    results = []
    for request in requests:
        try:
            results.append(engine.step_many([request], GENERATIONS_PER_ROUND)[0])
        except Exception as error:
            results.append(error)
    return results


# -- the worker process ---------------------------------------------------------------------------

def worker_main(address: str, load_engine, index: int, log_level: str) -> None:
    """A worker: loads its engine with `load_engine()`, says ready, then serves the front's
    messages until "stop" or until the front is gone."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # Ctrl-C reaches the whole group: the front stops us
    logging.basicConfig(level=log_level, stream=sys.stderr,
                        format=f"%(asctime)s %(levelname)-7s [worker {index}] %(message)s")
    parent = os.getppid()
    context = zmq.Context()
    socket = context.socket(zmq.PAIR)
    socket.setsockopt(zmq.LINGER, 1000)   # a "failed" message must reach the front before we exit
    socket.connect(address)
    try:
        engine = load_engine()
    except Exception as error:
        # The front says why, as the one-process server would (a UserError: exit code 2, no traceback)
        log.debug("the model did not load", exc_info=True)
        socket.send_pyobj(("failed", isinstance(error, UserError), str(error) or type(error).__name__))
        socket.close()
        context.term()
        sys.exit(1)
    socket.setsockopt(zmq.LINGER, 0)
    socket.send_pyobj(("ready", os.getpid(), engine.model_ids))
    controllers = {}
    try:
        while True:
            if not socket.poll(_PARENT_CHECK_S * 1000):
                if os.getppid() != parent:
                    return
                continue
            messages = [socket.recv_pyobj()]
            while socket.poll(0):
                messages.append(socket.recv_pyobj())
            if not _serve(engine, controllers, messages, socket):
                return
    finally:
        socket.close()
        context.term()


def _serve(engine: Engine, controllers: dict, messages: list, socket) -> bool:
    """Acts on the messages in order; the controls among them are played as one batch (before any
    later message about one of their sessions). False on "stop"."""
    steps = []

    def play():
        if steps:
            began = time.perf_counter()
            known = [step for step in steps if step[0] in controllers]
            chunks = iter(step_each(engine, [(controllers[sid], control, frames) for sid, control, frames in known]))
            step_ms = (time.perf_counter() - began) * 1000.0
            # every step is answered, in order: one whose session has no player here (its "open"
            # failed) gets an error in its chunk's place, which ends only that control
            socket.send_pyobj(("played", [(sid, _portable(next(chunks)), controllers[sid].unplayable_generations)
                                          if sid in controllers else
                                          (sid, RuntimeError(f"session {sid[:8]} has no player on this worker"), 0)
                                          for sid, _, _ in steps], step_ms))
            steps.clear()

    for kind, *rest in messages:
        if kind == "step":
            steps.extend(rest[0])
            continue
        if kind == "stop":
            play()
            return False
        sid = rest[0]
        if any(sid == step[0] for step in steps):
            play()
        try:
            if kind == "open":
                controllers[sid] = engine.new_controller(*rest[1:])
            elif kind == "close":
                controllers.pop(sid, None)
            elif kind == "configure":
                controllers[sid].configure(rest[1])
            elif kind == "reset":
                controllers[sid].reset(rest[1])
            elif kind == "new_ball":
                controllers[sid].new_ball()
        except Exception:
            # one session's failure must not take the worker, and every session on it, down
            log.exception("session %s: %r failed in the worker", sid[:8], kind)
    play()
    return True


def _portable(chunk):
    """A chunk, or the failure in its place as a RuntimeError naming it (the traceback is logged
    here, in the worker)."""
    if isinstance(chunk, Exception):
        log.error("a step failed: %s: %s", type(chunk).__name__, chunk, exc_info=chunk)
        return RuntimeError(f"{type(chunk).__name__}: {chunk}")
    return chunk


# -- the front's side -----------------------------------------------------------------------------

class RemoteController:
    """What the front knows of a session's player on a worker; its changes go to the worker."""

    def __init__(self, pool: "WorkerPool", worker: "Worker", sid: str, seed: int, feel: ControlFeel | None,
                 phase: int):
        self.pool, self.worker, self.sid = pool, worker, sid
        self.seed, self.feel, self.phase = int(seed), feel or ControlFeel(), phase
        self.frame = 0
        self.unplayable_generations = 0
        worker.send(("open", sid, self.seed, feel, phase))
        worker.sessions.add(sid)

    def configure(self, changes: dict) -> ControlFeel:
        self.feel = self.feel.updated(changes)   # raises UserError as the worker's would, changing nothing
        self.worker.send(("configure", self.sid, changes))
        return self.feel

    def reset(self, seed: int | None = None) -> None:
        if seed is not None:
            self.seed = int(seed)
        self.frame = 0
        self.worker.send(("reset", self.sid, seed))

    def new_ball(self) -> None:
        self.worker.send(("new_ball", self.sid))

    def close(self) -> None:
        self.worker.sessions.discard(self.sid)
        if self.worker.alive:
            self.worker.send(("close", self.sid))


@dataclass
class Worker:
    index: int
    process: multiprocessing.Process
    socket: zmq.Socket
    pid: int | None = None          # once ready: until then it is given no session
    sessions: set = field(default_factory=set)
    # (controller, handle) of each control sent and not yet answered, in the order sent: the
    # worker answers them in that order, several "step" messages' controls in one batch at times.
    in_flight: deque = field(default_factory=deque)
    alive: bool = True
    gave_up: bool = False           # started again, its model did not load: not started once more

    def send(self, message) -> None:
        """Never blocks the front: a live worker's queue has no bound (SNDHWM 0), and a message to
        a worker that has died is dropped (`WorkerPool.failed` ends its sessions)."""
        try:
            self.socket.send_pyobj(message, flags=zmq.NOBLOCK)
        except zmq.Again:
            pass


class WorkerPool:
    """N worker processes and the routing of sessions to them (see the module's docstring)."""

    def __init__(self, count: int, load_engine, log_level: str = "INFO"):
        self.load_engine, self.log_level = load_engine, log_level
        self.spawn = multiprocessing.get_context("spawn")   # no fork of a process holding torch's threads
        self.context = zmq.Context()
        self.poller: zmq.Poller | None = None   # the front's loop: it waits on the workers' sockets too
        self.workers = [self._start(index) for index in range(count)]
        self.model_ids = None
        for worker in self.workers:
            self._wait_ready(worker)

    def _start(self, index: int) -> Worker:
        socket = self.context.socket(zmq.PAIR)
        socket.setsockopt(zmq.LINGER, 0)
        socket.setsockopt(zmq.SNDHWM, 0)
        port = socket.bind_to_random_port("tcp://127.0.0.1")
        process = self.spawn.Process(target=worker_main, name=f"smgdiff-worker-{index}", daemon=True,
                                     args=(f"tcp://127.0.0.1:{port}", self.load_engine, index, self.log_level))
        process.start()
        if self.poller is not None:
            self.poller.register(socket, zmq.POLLIN)
        return Worker(index, process, socket)

    def watch(self, poller: zmq.Poller) -> None:
        """The front's loop wakes when a worker answers."""
        self.poller = poller
        for worker in self.workers:
            poller.register(worker.socket, zmq.POLLIN)

    def _wait_ready(self, worker: Worker) -> None:
        deadline = time.monotonic() + READY_S
        while not worker.socket.poll(250):
            if not worker.process.is_alive() or time.monotonic() > deadline:
                worker.process.kill()
                raise RuntimeError(f"worker {worker.index} did not start (exit code {worker.process.exitcode}); "
                                   "its log lines above say why")
        failure = self._ready(worker)
        if failure is not None:
            self.close()
            user_error, text = failure
            raise UserError(text) if user_error else RuntimeError(f"worker {worker.index} did not start: {text}")

    def _ready(self, worker: Worker):
        """Reads a starting worker's first message: None once it is ready, else (whether its model
        failed with a UserError, why)."""
        message = worker.socket.recv_pyobj()
        if message[0] == "failed":
            worker.alive = False
            worker.process.join(timeout=10.0)
            return message[1], message[2]
        _, worker.pid, model_ids = message
        self.model_ids = self.model_ids or model_ids
        log.info("worker %d (pid %d) ready", worker.index, worker.pid)
        return None

    def new_controller(self, sid: str, seed: int, feel: ControlFeel | None, phase: int) -> RemoteController:
        ready = [w for w in self.workers if w.alive and w.pid is not None]
        if not ready:
            raise RuntimeError("no worker is ready (one is starting again after it died)")
        worker = min(ready, key=lambda w: (len(w.sessions), w.index))
        return RemoteController(self, worker, sid, seed, feel, phase)

    def submit(self, requests: list) -> None:
        """[(RemoteController, Control, frames, handle)]: each to its worker, as one message per
        worker; their answers come back from `collect` with their handles."""
        by_worker = {}
        for controller, control, frames, handle in requests:
            by_worker.setdefault(controller.worker.index, []).append((controller, control, frames, handle))
        for index, items in by_worker.items():
            worker = self.workers[index]
            worker.send(("step", [(c.sid, control, frames) for c, control, frames, _ in items]))
            worker.in_flight.extend((c, handle) for c, _, _, handle in items)

    def collect(self) -> list:
        """[(handles and their chunks or exceptions, step ms)] of every answer that has arrived."""
        answers = []
        for worker in self.workers:
            if worker.pid is None and worker.alive and worker.socket.poll(0):
                failure = self._ready(worker)   # one started again
                if failure is not None:
                    self._give_up(worker, failure[1])
            while worker.pid is not None and worker.alive and worker.socket.poll(0):
                _, played, step_ms = worker.socket.recv_pyobj()
                sent = [worker.in_flight.popleft() for _ in played]
                for (controller, _), (_, chunk, unplayable) in zip(sent, played):
                    controller.unplayable_generations = unplayable
                    if isinstance(chunk, FrameChunk):
                        controller.frame = chunk.start_frame + chunk.count
                answers.append(([(handle, chunk) for (_, handle), (_, chunk, _) in zip(sent, played)], step_ms))
        return answers

    def _give_up(self, worker: Worker, why: str) -> None:
        """A worker started again whose model no longer loads (a file changed under a running
        server): not started once more, so as not to start one after another; new sessions go to
        the others."""
        worker.gave_up, worker.alive = True, False
        log.error("worker %d did not start again (%s); the server goes on with the others", worker.index, why)

    def failed(self) -> list:
        """[(worker, its session ids, the handles it had in flight)] for each worker that died since
        the last call; each is started again (its sessions are not: their state died with it)."""
        dead = []
        for position, worker in enumerate(self.workers):
            if worker.process.is_alive() or worker.gave_up:
                continue
            if worker.pid is None:   # it died while starting again
                failure = self._ready(worker) if worker.socket.poll(0) else None
                if failure is not None or worker.pid is None:
                    self._give_up(worker, failure[1] if failure else f"exit code {worker.process.exitcode}")
                    continue
            worker.alive = False
            handles = [handle for _, handle in worker.in_flight]
            log.error("worker %d (pid %s) died (exit code %s) with %d sessions; starting it again", worker.index,
                      worker.pid, worker.process.exitcode, len(worker.sessions))
            dead.append((worker, set(worker.sessions), handles))
            if self.poller is not None:
                self.poller.unregister(worker.socket)
            worker.socket.close()
            self.workers[position] = self._start(worker.index)   # ready when its "ready" arrives (collect)
        return dead

    def close(self) -> None:
        for worker in self.workers:
            if worker.alive:
                try:
                    worker.send(("stop",))
                except zmq.ZMQError:
                    pass
        for worker in self.workers:
            worker.process.join(timeout=10.0)
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join()
            worker.socket.close()
        self.context.term()
