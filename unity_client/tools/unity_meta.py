#!/usr/bin/env python3
"""Writes the Unity .meta file of every asset and folder under unity_client/Assets and the embedded
package (unity_client/Packages/com.smgdiff.client) that lacks one.

Unity identifies assets by the GUID in their .meta file, and scenes and presets refer to scripts
and assets by it, so the GUIDs must be stable and committed. Here a GUID is the MD5 of a salt and
the asset's path relative to unity_client/ (for example "Packages/com.smgdiff.client/Runtime/Unity/SessionClient.cs"):
the same path always gets the same GUID, on any machine, without the editor. The salt keeps these
GUIDs apart from any other tool that hashes the same relative paths. Existing .meta files are never
rewritten: a GUID, once committed, stays (rename a file with its .meta to keep its references).

    python3 unity_client/tools/unity_meta.py            # write the missing .meta files
    python3 unity_client/tools/unity_meta.py --check    # list problems, exit 1 if any (for CI)
    python3 unity_client/tools/unity_meta.py --guid Packages/com.smgdiff.client/Runtime/Presets/Default.asset
"""
import argparse
import hashlib
import re
import sys
from pathlib import Path

PROJECT = Path(__file__).resolve().parent.parent
SALT = "smgdiff-rt/unity_client:"

# The GUID of the Input System's InputActionImporter script, which imports .inputactions files.
INPUT_ACTION_IMPORTER = "8404be70184654265930450def6a9037"

TRAILER = "  userData: \n  assetBundleName: \n  assetBundleVariant: \n"


def guid_of(relative_path: str) -> str:
    return hashlib.md5((SALT + relative_path).encode("utf-8")).hexdigest()


def meta_text(path: Path, guid: str, folder: bool = None) -> str:
    """The .meta Unity writes for `path` (a folder when `folder`, by default when it is one on disk)."""
    head = f"fileFormatVersion: 2\nguid: {guid}\n"
    if path.is_dir() if folder is None else folder:
        return head + "folderAsset: yes\nDefaultImporter:\n  externalObjects: {}\n" + TRAILER
    suffix = path.suffix.lower()
    if suffix == ".cs":
        return head  # what Unity 6.3 writes for scripts
    if suffix == ".asmdef":
        return head + "AssemblyDefinitionImporter:\n  externalObjects: {}\n" + TRAILER
    if suffix == ".asset":
        return head + "NativeFormatImporter:\n  externalObjects: {}\n  mainObjectFileID: 11400000\n" + TRAILER
    if suffix == ".inputactions":
        return (head + "ScriptedImporter:\n  internalIDToNameTable: []\n  externalObjects: {}\n  serializedVersion: 2\n"
                + TRAILER + f"  script: {{fileID: 11500000, guid: {INPUT_ACTION_IMPORTER}, type: 3}}\n"
                + "  generateWrapperCode: 0\n  wrapperCodePath: \n  wrapperClassName: \n  wrapperCodeNamespace: \n")
    if path.name == "package.json":
        return head + "PackageManifestImporter:\n  externalObjects: {}\n" + TRAILER
    if suffix in (".md", ".txt", ".json"):
        return head + "TextScriptImporter:\n  externalObjects: {}\n" + TRAILER
    return head + "DefaultImporter:\n  externalObjects: {}\n" + TRAILER


def roots():
    """Assets/ and every embedded package (a folder of Packages/ with a package.json)."""
    return [PROJECT / "Assets", *sorted(folder for folder in (PROJECT / "Packages").iterdir()
                                        if (folder / "package.json").is_file())]


def assets():
    """Every file and folder Unity imports under the roots (it skips hidden names and names ending in ~)."""
    for root in roots():
        for path in sorted(root.rglob("*")):
            parts = path.relative_to(root).parts
            if any(part.startswith(".") or part.endswith("~") for part in parts) or path.suffix == ".meta":
                continue
            yield path


def relative(path: Path) -> str:
    return path.relative_to(PROJECT).as_posix()


def write_missing() -> int:
    written = 0
    for path in assets():
        meta = path.with_name(path.name + ".meta")
        if meta.exists():
            continue
        meta.write_text(meta_text(path, guid_of(relative(path))), encoding="utf-8", newline="\n")
        print(f"wrote {relative(meta)}")
        written += 1
    print(f"{written} .meta files written")
    return 0


def check() -> int:
    problems = []
    seen = {}
    for path in assets():
        meta = path.with_name(path.name + ".meta")
        if not meta.exists():
            problems.append(f"{relative(path)} has no .meta (run unity_client/tools/unity_meta.py)")
            continue
        match = re.search(r"^guid: ([0-9a-f]{32})$", meta.read_text(encoding="utf-8"), re.MULTILINE)
        if not match:
            problems.append(f"{relative(meta)} has no guid line")
        elif match.group(1) in seen:
            problems.append(f"{relative(meta)} repeats the GUID of {seen[match.group(1)]}")
        else:
            seen[match.group(1)] = relative(meta)
    for meta in sorted(meta for root in roots() for meta in root.rglob("*.meta")):
        if not meta.with_name(meta.name[: -len(".meta")]).exists():
            problems.append(f"{relative(meta)} belongs to no asset (Unity would drop it)")
    for problem in problems:
        print(problem)
    print(f"{len(seen)} assets checked, {len(problems)} problems")
    return 1 if problems else 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="report missing, orphaned or duplicate .meta files; write nothing")
    parser.add_argument("--guid", metavar="PATH", help="print the GUID the scheme gives PATH (relative to unity_client/)")
    args = parser.parse_args()
    if args.guid:
        print(guid_of(args.guid))
        return 0
    return check() if args.check else write_missing()


if __name__ == "__main__":
    sys.exit(main())
