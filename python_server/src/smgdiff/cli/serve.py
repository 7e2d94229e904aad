"""`smgdiff serve`: the inference server on a model folder; `smgdiff play`: the same, for a browser."""
import logging
import os
import sys
import time
import webbrowser
from functools import partial

from ..errors import UserError
from ..motion.cleanup import CleanupConfig
from ..server.protocol import IDLE_TIMEOUT_S, MAX_MESSAGE_BYTES, MAX_PENDING, MAX_SESSIONS, TOKEN_BURST, TOKEN_RETRY_S
from ..skills import SKILLS
from .options import add_ball_rule, add_contact_guidance, add_device, add_execution, add_model, add_no_cleanup, add_skill_guidance, \
    add_threads, apply_threads, check_device, contact_guidance, executions, skill_guidance

def default_workers(device: str) -> int:
    """--workers' default: one worker process per CPU core this process may use (each gets one
    torch thread), one process on a GPU. Measured on 2 cores (python_server/docs/performance.md,
    "Measured (2026-12-20, quiet)"): 8 clients at 30 Hz hold their playback with two workers and
    fall behind with one."""
    if device != "cpu":
        return 1
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:   # no sched_getaffinity (macOS, Windows)
        return os.cpu_count() or 1


def register(commands):
    serve = commands.add_parser(
        "serve", help="run the inference server (ZeroMQ, plain TCP and WebSocket)",
        description="Serve a model to clients over ZeroMQ (DEALER -> ROUTER), plain TCP (4-byte "
                    "little-endian length + msgpack) and WebSocket (one binary message each, beside the "
                    "web page on the same port), all speaking protocol/PROTOCOL.md. Each client gets a "
                    "session with its own player; all controls due in a tick go through the model as one "
                    "batch. Logs go to stderr; SIGINT or SIGTERM stops it cleanly.")
    add_server_options(serve, zmq_port=5555, tcp_port=5556, ws_port=5557)
    serve.set_defaults(run=run_serve)
    play = commands.add_parser(
        "play", help="play in a browser: the server on the shipped model, and its web page",
        description="Start the server (as `smgdiff serve`) and print the address of its web page: open it "
                    "in a browser and drive the footballer with the keyboard or a gamepad, tune the control "
                    "feel live, record a session for `smgdiff replay`. The page and its WebSocket share "
                    "--ws-port; ZeroMQ and plain TCP listen on free ports unless given. Ctrl-C stops it.")
    add_server_options(play, zmq_port=0, tcp_port=0, ws_port=5557)
    play.add_argument("--open", action="store_true", help="also open the page in the default browser")
    play.set_defaults(run=run_play)


def add_server_options(parser, zmq_port: int, tcp_port: int, ws_port: int) -> None:
    """The options of `serve` and `play`, which differ only in their default ports."""
    add_model(parser)
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to listen on (default 127.0.0.1, this machine only; anything else "
                             "needs --token)")
    parser.add_argument("--port", type=int, default=zmq_port,
                        help=f"ZeroMQ port (default {zmq_port or 'a free one'}; 0 picks a free one)")
    parser.add_argument("--tcp-port", type=int, default=tcp_port,
                        help=f"plain TCP port (default {tcp_port or 'a free one'}; 0 picks a free one)")
    parser.add_argument("--ws-port", type=int, default=ws_port,
                        help=f"WebSocket port, which also serves the web page (default {ws_port}; 0 picks a "
                             "free one)")
    parser.add_argument("--origin", action="append", default=[], metavar="ORIGIN",
                        help="a web page origin allowed to open a WebSocket besides the server's own page, "
                             "e.g. http://localhost:8000 (repeatable); any other Origin gets HTTP 403")
    parser.add_argument("--token", default=os.environ.get("SMGDIFF_TOKEN"),
                        help="shared secret clients must send in hello (default: $SMGDIFF_TOKEN); required "
                             "off loopback")
    parser.add_argument("--token-retry", type=float, default=TOKEN_RETRY_S, metavar="SECONDS",
                        help=f"after {TOKEN_BURST} wrong tokens from one address, one more per this many seconds; "
                             f"a hello from it meanwhile gets rate_limited (default {TOKEN_RETRY_S:g})")
    parser.add_argument("--max-sessions", type=int, default=MAX_SESSIONS,
                        help=f"sessions at once; the next hello gets server_full (default {MAX_SESSIONS})")
    parser.add_argument("--max-pending", type=int, default=MAX_PENDING, metavar="N",
                        help=f"TCP and WebSocket connections open without a session (before hello); one more "
                             f"closes the one that has waited longest (default {MAX_PENDING})")
    parser.add_argument("--idle-timeout", type=float, default=IDLE_TIMEOUT_S, metavar="SECONDS",
                        help=f"drop a session after this long without a message (default {IDLE_TIMEOUT_S:g})")
    parser.add_argument("--max-message-bytes", type=int, default=MAX_MESSAGE_BYTES,
                        help=f"largest client message (default {MAX_MESSAGE_BYTES})")
    add_execution(parser)
    add_device(parser)
    add_contact_guidance(parser)
    add_skill_guidance(parser)
    add_no_cleanup(parser, "send")
    add_ball_rule(parser)
    add_threads(parser)
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="worker processes that play the sessions, each with its own model and sessions "
                             "(sticky: a session stays on its worker), so generations run on N cores at once; "
                             "0 or 1: all in this process (default: one per CPU core this process may use, "
                             f"{default_workers('cpu')} here, each with one torch thread unless --threads says "
                             "otherwise; 1 with --device cuda; python_server/docs/performance.md has the "
                             "measurements)")
    parser.add_argument("--spread-regenerations", action="store_true",
                        help="give each new session the regeneration phase least used among the open ones, so "
                             "sessions that start together regenerate in different ticks (its frames then depend "
                             "on the sessions open beside it; a session alone plays as without it)")
    parser.add_argument("--stats-every", type=float, default=10.0, metavar="SECONDS",
                        help="seconds between tick statistics log lines (default 10)")
    parser.add_argument("--test-generation-delay", type=float, default=0.0, metavar="MS",
                        help="for tests and benchmarks only: every generation call takes this many milliseconds "
                             "longer, as on a slower machine (default 0)")
    parser.add_argument("--log-level", choices=("debug", "info", "warning", "error"), default="info",
                        help="logging detail (default info)")


def run_play(args) -> int:
    def announce(server) -> None:
        host = server.settings.host
        url = f"http://{f'[{host}]' if ':' in host else host}:{server.ports['ws']}/"
        if server.settings.token:
            url += f"#token={server.settings.token}"
        print(f"smgdiff play: open {url} in a browser (Ctrl-C stops the server)", flush=True)
        if args.open:
            webbrowser.open(url)
    return run_serve(args, announce)


def run_serve(args, announce=None) -> int:
    from ..server.server import Server, ServerSettings
    from ..web import PAGE

    device = check_device(args)
    apply_threads(args)   # here too: a bad --threads shows before any worker starts
    settings = ServerSettings(host=args.host, port=args.port, tcp_port=args.tcp_port, ws_port=args.ws_port,
                              origins=tuple(args.origin), page=PAGE, token=args.token,
                              max_sessions=args.max_sessions, max_pending=args.max_pending, idle_timeout_s=args.idle_timeout,
                              token_retry_s=args.token_retry,
                              max_message_bytes=args.max_message_bytes, stats_every_s=args.stats_every,
                              spread_regenerations=args.spread_regenerations)
    settings.validate()   # before the model loads: a mistake in the options shows at once
    if args.test_generation_delay < 0:
        raise UserError(f"--test-generation-delay must be 0 or more milliseconds, got {args.test_generation_delay:g}")
    if args.workers is None:
        args.workers = default_workers(device)
        if args.workers >= 2 and args.threads is None:
            args.threads = 1   # N workers of torch's default (a thread per core) would fight for the cores
    if args.workers < 0:
        raise UserError(f"--workers must be 0 or more, got {args.workers}")
    logging.basicConfig(level=args.log_level.upper(), stream=sys.stderr,
                        format="%(asctime)s %(levelname)-7s %(message)s")
    log = logging.getLogger("smgdiff.server")
    if args.workers >= 2:
        from ..server.workers import WorkerPool
        began = time.perf_counter()
        log.info("starting %d worker processes, each with its own model", args.workers)
        engine = WorkerPool(args.workers, partial(load_engine, args, device), args.log_level.upper())
        log.info("%d workers ready in %.1f s", args.workers, time.perf_counter() - began)
    else:
        engine = load_engine(args, device)
    server = Server(engine, settings)
    server.run(on_ready=announce)   # `play` prints the page's address once the server can be stopped
    return 0


def load_engine(args, device: str):
    """The engine `args` ask for, warmed up (in this process, or in each worker process)."""
    from ..control.controller import Control, Engine

    apply_threads(args)
    log = logging.getLogger("smgdiff.server")
    began = time.perf_counter()
    engine = Engine.load(args.model, execution=executions(args, device)[0], guidance=contact_guidance(args),
                         cleanup=None if args.no_cleanup else CleanupConfig(), ball_rule=args.ball_rule,
                         skill_guidance=skill_guidance(args), device=device, cuda_graphs=None if args.cuda_graphs == "on" else False)
    pipeline = engine.pipeline
    if pipeline.execution != "eager":
        # Every fixed batch size compiled (captured) now, so that no tick ever waits for it.
        log.info("%s path: preparing the network passes at batch sizes %s%s", pipeline.execution,
                 " ".join(map(str, pipeline.batch_sizes)), ", CUDA graphs" if pipeline.cuda_graphs else "")
        pipeline.warm_up(lambda done, total, size, seconds: log.info(
            "batch size %d ready (%d/%d) in %.1f s", size, done, total, seconds))
    # The first generation pays for lazy initialisation (the cleanup's, the played ball's); pay it
    # for every skill at batch 1 before the first client does.
    for skill in SKILLS:
        engine.new_controller().step(Control((0.0, 1.0), 0.5, skill))
    engine.generation_delay_s = args.test_generation_delay / 1000.0
    if engine.generation_delay_s:
        log.warning("every generation is slowed by %g ms (--test-generation-delay: for tests and benchmarks)",
                    args.test_generation_delay)
    log.info("model %s loaded and warmed up (one generation of each skill, %s on %s) in %.1f s", args.model,
             pipeline.execution, device, time.perf_counter() - began)
    return engine
