"""`smgdiff bench ...`: benchmarks that print figures. Each benchmark is a subcommand."""
from pathlib import Path

from ..bench.model import DEFAULT_PATHS, run_model_bench
from ..bench.server import DEFAULT_LEAD, FLOOD_KINDS, run_server_bench
from ..bench.soak import BAD_EVERY_S, RECONNECT_S, run_soak_bench, write_report
from ..bench.train import STAGES, run_train_bench
from ..bench.transports import run_transport_bench
from ..errors import UserError
from ..models.fastpath import EXECUTION_PATHS
from ..bench.compare import run_compare
from ..models.pipeline import MOTION_FILE
from ..training.tasks import TASKS
from .options import (DEFAULT_MODEL, add_data, add_device, add_execution, add_group, add_model, add_no_guidance,
                      add_skill_guidance, add_threads, apply_threads, check_device, executions, skill_guidance)


def register(commands):
    bench_commands = add_group(commands, "bench", "benchmarks that print latency figures",
                               "Benchmarks that print figures. They time this machine as it is: other work "
                               "running beside them shows in the p99.")
    register_model(bench_commands)
    register_server(bench_commands)
    register_soak(bench_commands)
    register_transports(bench_commands)
    register_train(bench_commands)
    register_compare(bench_commands)


def register_model(bench_commands):
    model = bench_commands.add_parser(
        "model", help="latency of one generation: shipped fast model vs the paper architecture",
        description="Time one generation (TGM + condition encoding + denoising steps, as the server "
                    "runs it per player) and print p50 and p99 in ms: the shipped fast model and a "
                    "paper-architecture model of the authors' size (random weights) at 8 steps, batch "
                    "1, and their ratio; then the fast model at 2/4/8/16/32 steps and at batch 1/8/32. "
                    "Each row is timed on each --path, side by side; the served rows (the whole "
                    "Engine.step_many, per skill at batch 1 and for 32 players) time every path in turn on "
                    "each row. "
                    f"Without --model and without {DEFAULT_MODEL}, the fast model is a randomly "
                    "initialised default-size one.")
    add_model(model)
    add_device(model, graphs_choices=("on", "off", "both"))
    model.add_argument("--repeats", metavar="N", type=int, default=200,
                       help="timed runs per row (default 200)")
    model.add_argument("--warmup", metavar="N", type=int, default=20,
                       help="untimed runs before each row (default 20)")
    add_threads(model)
    model.add_argument("--path", choices=EXECUTION_PATHS, nargs="+", default=list(DEFAULT_PATHS), metavar="PATH",
                       help="execution paths, side by side: eager, padded (the network passes padded to the fixed "
                            "batch sizes; on a GPU, CUDA graphs) or compile (padded and torch.compile, every size "
                            f"compiled before timing); default {' '.join(DEFAULT_PATHS)}")
    model.add_argument("--served-only", action="store_true",
                       help="only the served rows: the whole served generation (Engine.step_many, as the "
                            "server runs it) per skill at batch 1 and for 32 players, by stage, against the floor")
    add_skill_guidance(model)
    model.set_defaults(run=run_model)


def run_model(args) -> int:
    if args.repeats < 1:
        raise UserError(f"--repeats must be at least 1, got {args.repeats}")
    if args.warmup < 0:
        raise UserError(f"--warmup must be at least 0, got {args.warmup}")
    device = check_device(args)
    apply_threads(args)
    paths = tuple(dict.fromkeys(args.path))
    graphs = {"on": (True,), "off": (False,), "both": (True, False)}[args.cuda_graphs]
    # No shipped model here (a bare checkout): time a randomly initialised one of the default size.
    model = None if args.model == DEFAULT_MODEL and not (DEFAULT_MODEL / MOTION_FILE).is_file() else args.model
    run_model_bench(model, device, args.repeats, args.warmup, paths, skill_guidance=skill_guidance(args),
                    served_only=args.served_only, cuda_graphs=graphs)
    return 0


def register_server(bench_commands):
    server = bench_commands.add_parser(
        "server", help="a real server under N concurrent clients: tick and generation latency",
        description="Start `smgdiff serve` on free ports and drive it with N concurrent clients (threads, "
                    "one session each) playing 30 controls per second for S seconds, turning and switching "
                    "skills; print the round trip the clients saw, the server's tick time, the generation "
                    "time and batch size, p50 and p99, for each N.")
    add_model(server)
    server.add_argument("--clients", metavar="N", type=int, nargs="+", default=[1, 8, 32],
                        help="client counts, one row each (default 1 8 32)")
    server.add_argument("--seconds", metavar="S", type=float, default=10.0, help="seconds per row (default 10)")
    server.add_argument("--transport", choices=("zmq", "tcp", "ws"), default="zmq",
                        help="how the clients connect: ZeroMQ, plain TCP or WebSocket (default zmq)")
    add_threads(server)   # the server's
    add_no_guidance(server)
    add_execution(server, several=True)
    add_device(server)
    server.add_argument("--flood", choices=sorted(FLOOD_KINDS), metavar="KIND",
                        help="run every row beside one more client that floods: 'controls' pipelines one-frame "
                             "controls, 'frames' 45-frame ones, as fast as the server takes them; compare the "
                             "rows' round trips with a run without it (the server's fairness)")
    server.add_argument("--lead", metavar="FRAMES", type=int, default=DEFAULT_LEAD,
                        help="frames of playback each client keeps queued, for its late frames: frame k plays "
                             f"(k + FRAMES)/30 s after the client asked for its first (default {DEFAULT_LEAD}, "
                             "the Unity client's most)")
    server.add_argument("--workers", metavar="N", type=int, default=None,
                        help="passed on to the server: its worker processes (default: the server's default)")
    server.add_argument("--spread-regenerations", action="store_true",
                        help="passed on to the server: sessions started together regenerate in different ticks")
    server.add_argument("--test-generation-delay", type=float, default=0.0, metavar="MS",
                        help="passed on to the server: every generation takes this many ms longer, as on a "
                             "slower machine (default 0; to see late frames appear)")
    server.set_defaults(run=run_server)


def run_server(args) -> int:
    if min(args.clients) < 1 or args.seconds <= 0:
        raise UserError("--clients must be at least 1 and --seconds positive")
    if args.lead < 0:
        raise UserError(f"--lead must be 0 or more frames, got {args.lead}")
    device = check_device(args)
    threads = apply_threads(args)
    if not (args.model / "motion.pt").is_file():
        raise UserError(f"no motion.pt in {args.model}; give --model a folder like models/demo")
    run_server_bench(args.model, args.clients, args.seconds, args.transport, threads, not args.no_guidance,
                     executions=executions(args, device),
                     flood_kind=args.flood, device=device,
                     cuda_graphs=args.cuda_graphs == "on", lead=args.lead,
                     server_options=(("--test-generation-delay", f"{args.test_generation_delay:g}")
                                     if args.test_generation_delay else ())
                     + (("--workers", str(args.workers)) if args.workers is not None else ())
                     + (("--spread-regenerations",) if args.spread_regenerations else ()))
    return 0


def register_soak(bench_commands):
    soak = bench_commands.add_parser(
        "soak", help="a real server under many clients for minutes: round trips, errors, memory, descriptors",
        description="Start `smgdiff serve` on free ports and drive it with N clients (threads, one session "
                    "each, on ZeroMQ, TCP and WebSocket in turn) for M minutes: 30 one-frame controls a second, "
                    "skill switches, a dropped connection resumed and a bad message now and then. Prints progress, then the round trip p50/p99/max, "
                    "errors by code (those the bad messages asked for and any other), resumes, and the server "
                    "process's resident memory and open descriptors at the start and the end. A benchmark, "
                    "not a test: on a busy machine the round trips show the load.",
        epilog="Example: smgdiff bench soak --clients 8 --minutes 2 --threads 1")
    add_model(soak)
    soak.add_argument("--clients", metavar="N", type=int, default=32, help="concurrent clients (default 32)")
    soak.add_argument("--minutes", metavar="M", type=float, default=10.0, help="how long they play (default 10)")
    soak.add_argument("--report-every", metavar="S", type=float, default=30.0,
                      help="seconds between progress lines (default 30)")
    soak.add_argument("--reconnect-every", metavar="S", type=float, default=RECONNECT_S,
                      help=f"mean seconds between a client's dropped and resumed connections (default {RECONNECT_S:g})")
    soak.add_argument("--bad-every", metavar="S", type=float, default=BAD_EVERY_S,
                      help=f"mean seconds between a client's bad messages (default {BAD_EVERY_S:g})")
    soak.add_argument("--seed", type=int, default=0, help="seed of the clients' choices (default 0)")
    soak.add_argument("--json", metavar="OUT", type=Path, help="also write the report to this JSON file")
    add_threads(soak)   # the server's
    soak.set_defaults(run=run_soak)


def run_soak(args) -> int:
    if args.clients < 1 or min(args.minutes, args.report_every, args.reconnect_every, args.bad_every) <= 0:
        raise UserError("--clients must be at least 1, and --minutes, --report-every, --reconnect-every and "
                        "--bad-every positive")
    threads = apply_threads(args)
    if not (args.model / "motion.pt").is_file():
        raise UserError(f"no motion.pt in {args.model}; give --model a folder like models/demo")
    report = run_soak_bench(args.model, args.clients, args.minutes, threads, args.report_every, args.seed,
                            args.reconnect_every, args.bad_every)
    if args.json:
        write_report(report, args.json)
    return 0


def register_transports(bench_commands):
    transports = bench_commands.add_parser(
        "transports", help="ping round trips over ZeroMQ, plain TCP and WebSocket (no model in the path)",
        description="Start `smgdiff serve` on free ports and ping it N times over each transport, one "
                    "client at a time; print p50, p99 and max round trip in ms. A ping never reaches the "
                    "model, so this is what each transport and the server's loop add to a round trip.")
    add_model(transports)
    transports.add_argument("--pings", metavar="N", type=int, default=2000, help="pings per transport (default 2000)")
    transports.set_defaults(run=run_transports)


def run_transports(args) -> int:
    if args.pings < 1:
        raise UserError(f"--pings must be at least 1, got {args.pings}")
    if not (args.model / "motion.pt").is_file():
        raise UserError(f"no motion.pt in {args.model}; give --model a folder like models/demo")
    run_transport_bench(args.model, args.pings)
    return 0


def register_train(bench_commands):
    train = bench_commands.add_parser(
        "train", help="cost of a training step of each stage (or the CM baseline), and so of a recipe",
        description="Time training steps of the trajectory model and the motion denoiser (or, with --kind "
                    "cm, the CM baseline) on the real training windows of DIR (random weights, each "
                    "one's default config unless "
                    "--config): cutting a batch and one optimiser step, p50 and p99 in ms, and minutes "
                    "per 1000 steps. `make train` runs 2500 TGM steps and 10000 motion steps.")
    add_data(train)
    train.add_argument("--kind", choices=(*TASKS, "both"), default="both",
                       help="which stage, or cm (default both stages)")
    train.add_argument("--config", metavar="NAME", help="a named config of the stage (default: its default)")
    train.add_argument("--batch-size", metavar="B", type=int, default=128, help="windows per step (default 128)")
    train.add_argument("--steps", metavar="N", type=int, default=10, help="timed steps per stage (default 10)")
    train.add_argument("--warmup", metavar="N", type=int, default=2, help="untimed steps first (default 2)")
    add_threads(train)
    train.set_defaults(run=run_train)


def run_train(args) -> int:
    for option in ("batch_size", "steps"):
        value = getattr(args, option)
        if value < 1:
            raise UserError(f"--{option.replace('_', '-')} must be at least 1, got {value}")
    if args.warmup < 0:
        raise UserError(f"--warmup must be at least 0, got {args.warmup}")
    kinds = STAGES if args.kind == "both" else (args.kind,)
    if args.config is not None:
        unknown = [kind for kind in kinds if args.config not in TASKS[kind].configs]
        if unknown:
            raise UserError(f"no {unknown[0]} config {args.config!r}; choose from {', '.join(TASKS[unknown[0]].configs)}"
                            + (" (or pick one stage with --kind)" if len(kinds) > 1 else ""))
    apply_threads(args)
    run_train_bench(args.data, kinds, args.batch_size, args.steps, args.warmup, args.config)
    return 0


def register_compare(bench_commands):
    compare = bench_commands.add_parser(
        "compare", help="the served generation of this checkout against another source tree, interleaved",
        description="Time the served generation (Engine.step_many as the server runs it: one generation a "
                    "player with guidance, cleanup and the played ball) of this checkout and of a baseline "
                    "source tree (another checkout's python_server/src, e.g. main's before a change) in two "
                    "worker processes, a few calls from each in turn, so that other work on the machine "
                    "slows both alike; print p50 and p99 of both and their ratio, per skill at batch 1 and "
                    "for 32 players.")
    compare.add_argument("--baseline", metavar="SRC", type=Path, required=True,
                         help="the other source tree: a folder holding smgdiff/ (a checkout's python_server/src)")
    add_model(compare)   # for both sides
    compare.add_argument("--rounds", metavar="N", type=int, default=10,
                         help="turns each side gets per row (default 10)")
    compare.add_argument("--calls", metavar="N", type=int, default=5, help="timed calls per turn (default 5)")
    add_threads(compare)   # each side's; the sides run one after the other
    compare.set_defaults(run=run_compare_command)


def run_compare_command(args) -> int:
    for option in ("rounds", "calls"):
        if getattr(args, option) < 1:
            raise UserError(f"--{option} must be at least 1, got {getattr(args, option)}")
    threads = apply_threads(args)
    if not (args.model / "motion.pt").is_file():
        raise UserError(f"no motion.pt in {args.model}; give --model a folder like models/demo")
    run_compare(args.baseline.resolve(), args.model.resolve(), args.rounds, args.calls, threads)
    return 0
