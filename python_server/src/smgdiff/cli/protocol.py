"""`smgdiff protocol vectors`: the wire format's shared test vectors."""
import sys
from pathlib import Path

from ..server.vectors import DEFAULT_OUT, drifted, write_vectors
from .options import add_group


def register(commands):
    protocol_commands = add_group(commands, "protocol", "protocol tools: the shared test vectors",
                                  "Tools for the wire protocol (protocol/PROTOCOL.md).")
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
