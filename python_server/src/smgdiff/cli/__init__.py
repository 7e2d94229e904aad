"""The `smgdiff` command: every subcommand's argument parsing lives in this package, one module per
area; this file only wires them. Options several commands share are declared once, in
smgdiff.cli.options."""
import argparse
import sys

from ..errors import UserError


def build_parser() -> argparse.ArgumentParser:
    from .bench import register as register_bench
    from .data import register as register_data
    from .eval import register as register_eval
    from .models import register as register_models
    from .protocol import register as register_protocol
    from .replay import register as register_replay
    from .render import register as register_render
    from .sample import register as register_sample
    from .serve import register as register_serve
    from .skills import register as register_skills
    from .train import register as register_train

    parser = argparse.ArgumentParser(
        prog="smgdiff",
        description="SMGDiff-RT: real-time soccer motion generation. Data tools, rendering, "
                    "training, sampling, serving and evaluation.")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    register_data(commands)
    register_render(commands)
    register_train(commands)
    register_sample(commands)
    register_bench(commands)
    register_models(commands)
    register_eval(commands)
    register_serve(commands)
    register_replay(commands)
    register_protocol(commands)
    register_skills(commands)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except UserError as error:
        print(f"smgdiff: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("smgdiff: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
