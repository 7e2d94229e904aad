"""What the tools that write generated files share (builtins.py, demo_sample.py): write the files
that differ from what they should hold, or with --check only name them, for CI."""
import argparse
import sys
from pathlib import Path


def check_wanted(doc: str) -> bool:
    """Parses the tools' one option, --check; the first paragraph of `doc` (the tool's docstring) is its --help."""
    parser = argparse.ArgumentParser(description=doc.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 if a file is out of date")
    return parser.parse_args().check


def sync(files: dict, check: bool, project: Path, tool: str, source: str, extra=()) -> int:
    """Writes each of `files` ({path: text}) whose file differs and removes the paths in `extra`;
    with `check` writes nothing, names each such file on stderr (`source`: what it is made from)
    and returns 1 when there is one."""
    stale = [path for path, text in files.items() if not path.is_file() or path.read_text(encoding="utf-8") != text]
    run = f"run python3 unity_client/tools/{tool}"
    if check:
        for path in stale:
            print(f"{path.relative_to(project).as_posix()} is out of date with {source}; {run}", file=sys.stderr)
        for path in extra:
            print(f"{path.relative_to(project).as_posix()} is not one of the files {tool} writes; {run}", file=sys.stderr)
        return 1 if stale or extra else 0
    for path in stale:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(files[path], encoding="utf-8", newline="\n")
        print(f"wrote {path.relative_to(project).as_posix()}")
    for path in extra:
        path.unlink()
        print(f"removed {path.relative_to(project).as_posix()}")
    return 0
