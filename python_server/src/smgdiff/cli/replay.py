"""`smgdiff replay`: play recorded input streams against a running server and report."""
import json
import time
from pathlib import Path

from ..atomic import atomic_path
from ..errors import UserError
from ..progress import Progress
from ..render.figure import Track
from ..render.output import render_frames
from ..server.client import Client, ClientError
from ..server.recording import read_recording
from ..server.replay import Played, replay_recording, summary_lines


def register(commands):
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


def write_gif(played: Played, out_path, title: str):
    """Draw the replayed frames (ball, contacts and skill per frame) as a GIF."""
    contacts = played.array("contacts")
    track = Track(played.array("joints"), played.array("ball"), "server", played.skills,
                  foot_ground=contacts[:, :4], foot_ball=contacts[:, 4:])
    return render_frames(track, out_path, title=title, stride=2)
