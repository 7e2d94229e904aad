"""The `smgdiff` command. Each area registers its own subcommands; this file only wires them."""
import argparse
import sys

from .errors import UserError


def build_parser() -> argparse.ArgumentParser:
    from .bench.cli import register as register_bench
    from .data.cli import register as register_data
    from .eval.cli import register as register_eval
    from .eval.cli import register_train_evaluator
    from .models.sample_cli import register as register_sample
    from .models.ship import register as register_models
    from .models.train_cli import register as register_train
    from .render.cli import register as register_render
    from .server.cli import register as register_server

    parser = argparse.ArgumentParser(
        prog="smgdiff",
        description="SMGDiff-RT: real-time soccer motion generation. Data tools, rendering, "
                    "training, sampling, serving and evaluation.")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    register_data(commands)
    register_render(commands)
    register_train_evaluator(register_train(commands))
    register_sample(commands)
    register_bench(commands)
    register_models(commands)
    register_eval(commands)
    register_server(commands)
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
