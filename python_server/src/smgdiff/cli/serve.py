"""`smgdiff serve` and `smgdiff protocol vectors`."""
import json
import logging
import os
import sys
import time
from pathlib import Path

import torch

from ..atomic import atomic_path
from ..errors import UserError
from ..models.fastpath import EXECUTION_PATHS
from ..models.guidance import add_contact_guidance_option, contact_guidance_option
from ..models.pipeline import add_skill_guidance_option, skill_guidance_options
from ..motion.cleanup import CleanupConfig
from ..progress import Progress
from ..skills import SKILLS
from .client import Client, ClientError
from .protocol import IDLE_TIMEOUT_S, MAX_MESSAGE_BYTES, MAX_SESSIONS
from .recording import read_recording
from .replay import replay_recording, summary_lines, write_gif
from .vectors import DEFAULT_OUT, drifted, write_vectors


def register(commands):
    register_serve(commands)
    register_replay(commands)
    register_protocol(commands)


def register_serve(commands):
    serve = commands.add_parser(
        "serve", help="run the inference server (ZeroMQ, plain TCP and WebSocket)",
        description="Serve a model to clients over ZeroMQ (DEALER -> ROUTER), plain TCP (4-byte "
                    "little-endian length + msgpack) and WebSocket (one binary message each, beside the "
                    "web page on the same port), all speaking protocol/PROTOCOL.md. Each client gets a "
                    "session with its own player; all controls due in a tick go through the model as one "
                    "batch. Logs go to stderr; SIGINT or SIGTERM stops it cleanly.")
    serve.add_argument("--model", metavar="DIR", type=Path, default=Path("models/demo"),
                       help="folder with trajectory.pt and motion.pt (default models/demo)")
    serve.add_argument("--host", default="127.0.0.1",
                       help="address to listen on (default 127.0.0.1, this machine only; anything else "
                            "needs --token)")
    serve.add_argument("--port", type=int, default=5555, help="ZeroMQ port (default 5555; 0 picks a free one)")
    serve.add_argument("--tcp-port", type=int, default=5556,
                       help="plain TCP port (default 5556; 0 picks a free one)")
    add_web_options(serve, 5557)
    serve.add_argument("--token", default=os.environ.get("SMGDIFF_TOKEN"),
                       help="shared secret clients must send in hello (default: $SMGDIFF_TOKEN); required "
                            "off loopback")
    serve.add_argument("--max-sessions", type=int, default=MAX_SESSIONS,
                       help=f"sessions at once; the next hello gets server_full (default {MAX_SESSIONS})")
    serve.add_argument("--idle-timeout", type=float, default=IDLE_TIMEOUT_S, metavar="SECONDS",
                       help=f"drop a session after this long without a message (default {IDLE_TIMEOUT_S:g})")
    serve.add_argument("--max-message-bytes", type=int, default=MAX_MESSAGE_BYTES,
                       help=f"largest client message (default {MAX_MESSAGE_BYTES})")
    serve.add_argument("--execution", choices=EXECUTION_PATHS, default="eager",
                       help="model execution path (default eager; compile uses torch.compile)")
    add_contact_guidance_option(serve, "turn contact guidance (CGM) off")
    add_skill_guidance_option(serve)
    serve.add_argument("--no-cleanup", action="store_true",
                       help="send the model's raw frames, without the motion cleanup (seam inertialization, "
                            "pose and ball smoothing, foot lock)")
    serve.add_argument("--threads", type=int, metavar="T",
                       help="torch intra-op threads (default: torch's choice, one per core)")
    serve.add_argument("--stats-every", type=float, default=10.0, metavar="SECONDS",
                       help="seconds between tick statistics log lines (default 10)")
    serve.add_argument("--log-level", choices=("debug", "info", "warning", "error"), default="info",
                       help="logging detail (default info)")
    serve.set_defaults(run=run_serve)


def add_web_options(parser, port: int) -> None:
    parser.add_argument("--ws-port", type=int, default=port,
                        help=f"WebSocket port, which also serves the web page (default {port}; 0 picks a free one)")
    parser.add_argument("--origin", action="append", default=[], metavar="ORIGIN",
                        help="a web page origin allowed to open a WebSocket besides the server's own page, "
                             "e.g. http://localhost:8000 (repeatable); any other Origin gets HTTP 403")


def run_serve(args) -> int:
    from ..control.controller import Control, Engine
    from .server import Server, ServerSettings

    if args.threads is not None:
        if args.threads < 1:
            raise UserError(f"--threads must be at least 1, got {args.threads}")
        torch.set_num_threads(args.threads)
    from ..web import PAGE

    settings = ServerSettings(host=args.host, port=args.port, tcp_port=args.tcp_port, ws_port=args.ws_port,
                              origins=tuple(args.origin), page=PAGE, token=args.token,
                              max_sessions=args.max_sessions, idle_timeout_s=args.idle_timeout,
                              max_message_bytes=args.max_message_bytes, stats_every_s=args.stats_every)
    settings.validate()   # before the model loads: a mistake in the options shows at once
    logging.basicConfig(level=args.log_level.upper(), stream=sys.stderr,
                        format="%(asctime)s %(levelname)-7s %(message)s")
    log = logging.getLogger("smgdiff.server")
    began = time.perf_counter()
    engine = Engine.load(args.model, execution=args.execution, guidance=contact_guidance_option(args),
                         cleanup=None if args.no_cleanup else CleanupConfig(), **skill_guidance_options(args))
    # The first generation pays for lazy initialisation (on the compiled path, each graph's
    # compilation: with and without contact guidance, with the skill guidance's stacked batch, off
    # the ball); pay it for every skill at batch 1 before the first client does.
    for skill in SKILLS:
        engine.new_controller().step(Control((0.0, 1.0), 0.5, skill))
    log.info("model %s loaded and warmed up (one generation of each skill, %s) in %.1f s", args.model,
             args.execution, time.perf_counter() - began)
    Server(engine, settings).run()
    return 0


def register_protocol(commands):
    protocol = commands.add_parser("protocol", help="protocol tools: the shared test vectors",
                                   description="Tools for the wire protocol (protocol/PROTOCOL.md).")
    protocol_commands = protocol.add_subparsers(dest="protocol_command", metavar="SUBCOMMAND", required=True)
    vectors = protocol_commands.add_parser(
        "vectors", help="write (or check) protocol/vectors/",
        description="Write the test vectors of PROTOCOL.md section 9 (one JSON file per message, plus "
                    "framing.json) from the message definitions, or with --check only report files "
                    "that differ from what would be written (exit code 1).")
    vectors.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"folder (default {DEFAULT_OUT})")
    vectors.add_argument("--check", action="store_true", help="write nothing; exit 1 if any file differs")
    vectors.set_defaults(run=run_vectors)


def run_vectors(args) -> int:
    if args.check:
        stale = drifted(args.out)
        for name in stale:
            print(f"{args.out / name} differs from the message definitions", file=sys.stderr)
        if stale:
            print("regenerate with `smgdiff protocol vectors`", file=sys.stderr)
        return 1 if stale else 0
    changed = write_vectors(args.out)
    print(f"{len(changed)} vector files written to {args.out}" + (f": {', '.join(changed)}" if changed else ""))
    return 0


def register_replay(commands):
    replay = commands.add_parser(
        "replay", help="play recorded input streams against a server and check what comes back",
        description="Play each recording (PROTOCOL.md section 8: a header with seed, expectations and "
                    "assertions, then timed controls) against a running server, one session each, and "
                    "report control round trips (p50, p99, max), the server's tick and model times, "
                    "budget misses, non-finite values, lowest joint and ball, foot slide, foot-ball "
                    "distance at contact events, skills played and distance travelled. Exit code 1 when "
                    "an assertion of a recording fails, 2 on an error (no server, a bad file).")
    replay.add_argument("files", nargs="+", type=Path, metavar="FILE", help="recordings (.jsonl)")
    replay.add_argument("--server", default="zmq://127.0.0.1:5555", metavar="ADDR",
                        help="zmq://HOST:PORT (ZeroMQ), tcp://HOST:PORT (plain TCP) or ws://HOST:PORT "
                             "(WebSocket); default zmq://127.0.0.1:5555")
    replay.add_argument("--realtime", action="store_true",
                        help="send each event at its recorded time (default: back to back, as fast as replies come)")
    replay.add_argument("--report", type=Path, metavar="OUT.json",
                        help="write the report as JSON (a list when several files are replayed)")
    replay.add_argument("--gif", type=Path, metavar="OUT.gif", help="draw the replayed motion (one file only)")
    replay.add_argument("--budget-ms", type=float, default=1000.0 / 30, metavar="MS",
                        help="a control round trip over this is a budget miss (default one frame, 33.3 ms)")
    replay.add_argument("--wait", type=float, default=0.0, metavar="SECONDS",
                        help="keep trying to reach the server this long (while it starts); default 0")
    replay.add_argument("--timeout", type=float, default=10.0, metavar="SECONDS",
                        help="longest wait for one reply (default 10)")
    replay.set_defaults(run=run_replay)


def run_replay(args) -> int:
    if args.gif is not None and len(args.files) != 1:
        raise UserError("--gif draws one replay: give one recording with it")
    if args.timeout <= 0 or args.wait < 0:
        raise UserError("--timeout must be positive and --wait at least 0")
    recordings = [read_recording(path) for path in args.files]   # every file is checked before playing
    reports = []
    for path, recording in zip(args.files, recordings):
        client = reach_server(args.server, args.wait, args.timeout)
        bar = Progress(len(recording.events), f"replaying {path.name}")
        try:
            report, played = replay_recording(recording, client, args.realtime, args.budget_ms, bar)
        except ClientError as error:
            raise UserError(f"{path}: the server refused the replay ({error})") from None
        except (TimeoutError, ConnectionError) as error:
            raise UserError(f"{path}: lost the server at {args.server} ({error})") from None
        finally:
            bar.close()
            client.close()
        report["file"] = str(path)
        reports.append(report)
        for line in summary_lines(report):
            print(line)
        if args.gif is not None:
            print(f"wrote {write_gif(played, args.gif, title=f'replay of {path.name}')}")
    if args.report is not None:
        with atomic_path(args.report) as temporary:
            temporary.write_text(json.dumps(reports[0] if len(reports) == 1 else reports, indent=2) + "\n")
        print(f"wrote {args.report}")
    return 0 if all(report["passed"] for report in reports) else 1


def reach_server(address: str, wait_s: float, timeout_s: float):
    """A client whose server has answered a ping, trying again for up to `wait_s` seconds."""
    deadline = time.monotonic() + wait_s
    while True:
        try:
            # A fresh socket each try: a ZeroMQ socket would deliver its queued pings later.
            client = Client.connect(address, timeout_s=max(0.5, min(timeout_s, wait_s)))
        except ValueError as error:
            raise UserError(str(error)) from None
        except OSError as error:
            client, failure = None, error
        else:
            try:
                client.ping()
                client.timeout_s = timeout_s
                return client
            except (TimeoutError, ConnectionError) as error:
                client.close()
                failure = error
        if time.monotonic() >= deadline:
            raise UserError(f"no server answers at {address} ({failure}); start one with `make serve` "
                            "or `smgdiff serve --model models/demo`") from None
        time.sleep(0.2)
