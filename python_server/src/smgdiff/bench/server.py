"""`smgdiff bench server`: a real server process under N concurrent clients.

Each client is a thread with its own session that plays at 30 controls per second (one frame
each, as a client's playback clock asks), turning and switching skills, for the given seconds.
Per client count the table gives the control round trip the clients saw, the server's reply
time (arrival to reply, as each reply says), the server loop's tick time (one pass of the loop
that did something, its wait for input left out: from the server's statistics line, asked for
with SIGUSR1 after each row), the generation time of the ticks that ran one and the mean batch
those generations shared, how many round trips missed one frame (33.3 ms), and late frames.

Late frames. A client keeps `lead` frames of playback queued: it asks for frame k (counted from
its session's first frame) at began + k/30 s and plays it at began + (k + lead)/30 s, where
`began` is when it asked for its first frame. A frame that arrives after its play time is late
(the player ran out of frames and stalled), and so is one due to play before the client stopped
that never arrived. A client behind its schedule asks for its next frame at once (it catches
up, as a playback buffer does), one control in flight at a time; it stops after the row's
seconds. Lead 0 counts every frame late (no reply takes no time); the Unity client keeps 2 to 8
frames (`LeadFrames`, adaptive up to `MaxLeadFrames`).

With `flood`, every row runs beside one more client that floods the server (it is not counted
in the row): `controls` pipelines one-frame controls as fast as it can write them, `frames`
pipelines 45-frame controls; it keeps at most FLOOD_IN_FLIGHT unanswered, reading its replies
(so it is served, not dropped as a client that stops reading). Each row then prints what the
flooder was served, so the well-behaved clients' round trips can be read against the same
rows without a flood (issue 24's fairness).
"""
import math
import signal
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import UserError
from ..motion.clip import FPS
from ..server.client import Client
from ..server.protocol import Frames
from ..server.process import STARTUP_S, ServerProcess
from ..skills import SKILLS
from ..timing import load_average, machine, summarise

SKILL_SECONDS = 2.0          # each client holds a skill this long, then takes the next
FLOOD_KINDS = {"controls": 1, "frames": 45}   # flood kind -> frames per control
FLOOD_IN_FLIGHT = 200        # the flooder's unanswered controls: past the server's waiting limit
DEFAULT_LEAD = 8             # frames of playback a client keeps queued: the Unity client's most


@dataclass
class ClientLog:
    round_trip_ms: list = field(default_factory=list)
    tick_ms: list = field(default_factory=list)
    model_ms: list = field(default_factory=list)
    batches: list = field(default_factory=list)
    arrivals: list = field(default_factory=list)     # seconds after `began` each frame arrived, in order
    stopped: float = 0.0                             # seconds after `began` the client stopped
    failure: str | None = None

    def late_frames(self, lead: int) -> int:
        """Frames that arrived after their play time, (k + lead)/30 s for the k-th, plus those due
        to play before the client stopped that never arrived."""
        late = sum(arrived > (k + lead) / FPS for k, arrived in enumerate(self.arrivals))
        due = max(0, math.floor(self.stopped * FPS) - lead + 1)
        return late + max(0, due - len(self.arrivals))


def play_client(address: str, index: int, clients: int, seconds: float, start: threading.Barrier, log: ClientLog):
    """One client: hello, then a control for frame k at k/30 s (at once while behind) for
    `seconds`, then bye."""
    try:
        with Client.connect(address, timeout_s=30.0) as client:
            client.hello(seed=index)
            start.wait()
            began = time.perf_counter()
            asked = 0
            while time.perf_counter() - began < seconds:
                elapsed = asked / FPS
                time.sleep(max(0.0, began + elapsed - time.perf_counter()))
                angle = 2 * math.pi * (elapsed / 4.0 + index / clients)
                # Clients switch skill at different times, as players do (a switch regenerates at once).
                skill = SKILLS[(int(elapsed / SKILL_SECONDS + index / clients) + index) % len(SKILLS)]
                sent = time.perf_counter()
                frames = client.control((math.sin(angle), math.cos(angle)), 0.7, skill, time=elapsed)
                arrived = time.perf_counter()
                asked += frames.count
                log.round_trip_ms.append((arrived - sent) * 1000.0)
                log.arrivals += [arrived - began] * frames.count
                log.tick_ms.append(frames.timings.tick_ms)
                if frames.timings.model_ms > 0:
                    log.model_ms.append(frames.timings.model_ms)
                    log.batches.append(frames.timings.batch)
            log.stopped = time.perf_counter() - began
            client.bye()
    except Exception as error:   # reported in the table; the other clients go on
        log.failure = f"{type(error).__name__}: {error}"


@dataclass
class FloodLog:
    sent: int = 0
    played: int = 0
    frames: int = 0
    refused: int = 0
    failure: str | None = None


def flood(address: str, frames: int, stop: threading.Event, log: FloodLog):
    """Controls of `frames` frames, FLOOD_IN_FLIGHT ahead of their replies, until `stop`."""
    try:
        with Client.connect(address, timeout_s=30.0) as client:
            client.hello(seed=999)
            while not stop.is_set():
                while log.sent - log.played - log.refused < FLOOD_IN_FLIGHT:
                    client.send(client.control_message((1.0, 0.0), 0.9, "move", frames=frames))
                    log.sent += 1
                try:
                    reply = client.receive(timeout_s=0.05)
                except TimeoutError:
                    continue
                if isinstance(reply, Frames):
                    log.played, log.frames = log.played + 1, log.frames + reply.count
                else:
                    log.refused += 1
    except Exception as error:
        log.failure = f"{type(error).__name__}: {error}"


COMPILE_STARTUP_S = 900.0
ROW = "{:>7}  {:<8}  {:>8}  {:>15}  {:>15}  {:>15}  {:>15}  {:>10}  {:>12}  {:>11}"


def _pair(figures) -> str:
    if isinstance(figures, tuple):   # (p50, p99) from the server's statistics line
        figures = dict(zip(("p50", "p99"), figures))
    return "-" if figures is None or figures["p50"] is None else f"{figures['p50']:.1f} / {figures['p99']:.1f}"


def run_server_bench(model: Path, client_counts: list[int], seconds: float, transport: str, threads: int,
                     guidance: bool = True, out=print, executions=("eager",),
                     flood_kind: str | None = None, device: str = "cpu", cuda_graphs: bool = True,
                     lead: int = DEFAULT_LEAD, server_options: tuple = ()) -> dict:
    """Print one row per client count and execution path (each beside a flooding client with
    `flood_kind`): one server process per path, all started first, each client count played
    against each in turn; returns {(execution, clients): figures}."""
    out("smgdiff bench server: a real server process; each client plays 30 controls/s (one frame each), "
        f"turning and switching skill every {SKILL_SECONDS:g} s")
    out(f"machine  {machine()}")
    out(f"server   --model {model}, {threads} torch thread(s) each, contact guidance {'on' if guidance else 'off'}, "
        f"{' / '.join(executions)} execution on {device}"
        f"{', CUDA graphs' if device == 'cuda' and cuda_graphs else ''}, {transport} transport, {seconds:g} s per row"
        + (f", options {' '.join(server_options)}" if server_options else ""))
    log_dir = tempfile.TemporaryDirectory(prefix="smgdiff-bench-server-")
    if flood_kind:
        out(f"flood    one more client beside each row pipelines {FLOOD_KINDS[flood_kind]}-frame controls, "
            f"{FLOOD_IN_FLIGHT} unanswered at a time")
    # A flooder leaves without bye (its session waits out the resume window): one more each row.
    sessions = max(client_counts) + (len(client_counts) if flood_kind else 0)
    options = ["--max-sessions", str(sessions), "--stats-every", "3600", "--device", device,
               "--cuda-graphs", "on" if cuda_graphs else "off"]
    options += ([] if guidance else ["--no-guidance"]) + list(server_options)
    servers, results = {}, {}
    try:
        for execution in executions:
            began = time.perf_counter()
            # a compiling server takes minutes to start on a busy CPU
            servers[execution] = ServerProcess(model, Path(log_dir.name) / f"serve-{execution}.log", *options,
                                               "--execution", execution, threads=threads,
                                               startup_s=STARTUP_S if execution == "eager" else COMPILE_STARTUP_S)
            out(f"server   {execution}: ready in {time.perf_counter() - began:.1f} s")
        out(f"late     a frame that arrived after its play time, for a client {lead} frames ahead of its playback")
        out("\n" + ROW.format("clients", "path", "controls", "round trip ms", "server reply ms", "loop tick ms",
                              "generation ms", "mean batch", "over 33.3 ms", "late frames"))
        out(ROW.format("", "", "", "p50 / p99", "p50 / p99", "p50 / p99", "p50 / p99", "", "", f"lead {lead}"))
        for clients, execution in [(clients, execution) for clients in client_counts for execution in executions]:
            address = servers[execution].address(transport)
            logs = [ClientLog() for _ in range(clients)]
            start = threading.Barrier(clients)
            workers = [threading.Thread(target=play_client, args=(address, i, clients, seconds, start, logs[i]))
                       for i in range(clients)]
            stop, flooded = threading.Event(), FloodLog()
            flooder = threading.Thread(target=flood, args=(address, FLOOD_KINDS[flood_kind], stop, flooded)) \
                if flood_kind else None
            servers[execution].statistics()   # a new period: the row's own ticks
            for worker in workers + ([flooder] if flooder else []):
                worker.start()
            for worker in workers:
                worker.join()
            if flooder:
                stop.set()
                flooder.join()
                if flooded.failure:
                    raise UserError(f"the flooding client failed: {flooded.failure}")
            failures = [log.failure for log in logs if log.failure]
            if failures:
                raise UserError(f"{len(failures)} of {clients} clients failed, e.g. {failures[0]}")
            server_figures = servers[execution].statistics()
            gather = lambda name: [value for log in logs for value in getattr(log, name)]  # noqa: E731
            round_trips, batches = gather("round_trip_ms"), gather("batches")
            late = [log.late_frames(lead) for log in logs]
            figures = {"controls": len(round_trips), "round_trip_ms": summarise(round_trips),
                       "server_reply_ms": summarise(gather("tick_ms")), "loop_tick_ms": server_figures["tick"],
                       "batch_step_ms": server_figures["step"], "generation_ms": summarise(gather("model_ms")),
                       "mean_batch": sum(batches) / len(batches) if batches else 0.0,
                       "over_budget": sum(ms > 1000.0 / FPS for ms in round_trips) / max(1, len(round_trips)),
                       "lead": lead, "late_frames": sum(late), "late_frames_per_client": late, "clients": logs}
            results[execution, clients] = figures
            out(ROW.format(clients, execution, figures["controls"], _pair(figures["round_trip_ms"]),
                           _pair(figures["server_reply_ms"]), _pair(figures["loop_tick_ms"]),
                           _pair(figures["generation_ms"]), f"{figures['mean_batch']:.1f}",
                           f"{100 * figures['over_budget']:.1f}%", sum(late)))
            if any(late):
                out(f"         late frames per client: {' '.join(map(str, late))}")
            if flooder:
                figures["flood"] = {"sent": flooded.sent, "played": flooded.played, "frames": flooded.frames,
                                    "rate_limited": flooded.refused}
                out(f"         flood beside it: {flooded.sent} controls sent, {flooded.played} played "
                    f"({flooded.frames / seconds:.0f} frames/s), {flooded.refused} answered rate_limited")
    finally:
        for server in servers.values():
            server.stop(signal.SIGTERM)
        log_dir.cleanup()
    out(f"\n({load_average()} at end; a control's round trip includes the generations of every session "
        "batched into its tick)")
    return results
