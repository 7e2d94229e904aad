#!/usr/bin/env python3
"""Writes the package's "Demo" sample (Packages/com.smgdiff.client/Samples~/Demo, package.json's
`samples`) from the demo project: the demo scene and editable copies of the three ControlFeel presets.

The demo project's Assets/SMGDiff/Scenes/Demo.unity and the package's Runtime/Presets stay the one
hand-maintained source: they are what a developer opens and edits in this project, where Unity shows
nothing under a folder ending in ~. The sample is generated from them, and CI fails while it is out
of date (tests/test_unity_project.py), so there are never two copies to keep in step by hand.

What Package Manager's Import does with it: it copies Samples~/Demo, .meta files included, to
Assets/Samples/<package displayName>/<version>/Demo/ of the project that installed the package, so the
GUIDs written here are the ones the imported assets keep. They come from unity_meta.py's scheme on the
sample's own paths, so they differ from the demo project's scene and the package's presets (importing
the sample into this project as well clashes with nothing). The copied scene refers to the package's
scripts and input actions by their GUIDs (the same in every project) and to the sample's own Default
preset, which lives in the importing project's Assets/ and so can be tuned there (a package installed
by git URL is read-only).

    python3 unity_client/tools/demo_sample.py           # write the sample
    python3 unity_client/tools/demo_sample.py --check   # exit 1 if the sample differs from what it would write
"""
import re
import sys
from pathlib import Path

from generated import check_wanted, sync
from unity_meta import guid_of, meta_text

PROJECT = Path(__file__).resolve().parent.parent
PACKAGE = PROJECT / "Packages" / "com.smgdiff.client"
SCENE = PROJECT / "Assets" / "SMGDiff" / "Scenes" / "Demo.unity"
PRESETS = PACKAGE / "Runtime" / "Presets"
SAMPLE = PACKAGE / "Samples~" / "Demo"


def relative(path: Path) -> str:
    return path.relative_to(PROJECT).as_posix()


def guid_in_meta(asset: Path) -> str:
    meta = asset.with_name(asset.name + ".meta").read_text(encoding="utf-8")
    return re.search(r"^guid: ([0-9a-f]{32})$", meta, re.MULTILINE).group(1)


def generated() -> dict:
    """{path under Samples~/Demo: the text it should hold}, .meta files included."""
    files = {}
    copies = {}   # the package preset's GUID -> its copy's
    folder = SAMPLE / "Presets"
    files[folder.with_name("Presets.meta")] = meta_text(folder, guid_of(relative(folder)), folder=True)
    for preset in sorted(PRESETS.glob("*.asset")):
        copy = folder / preset.name
        copies[guid_in_meta(preset)] = guid_of(relative(copy))
        files[copy] = preset.read_text(encoding="utf-8")
        files[copy.with_name(copy.name + ".meta")] = meta_text(copy, copies[guid_in_meta(preset)], folder=False)
    scene = SAMPLE / SCENE.name
    text = SCENE.read_text(encoding="utf-8")
    for package_guid, copy_guid in copies.items():
        text = text.replace(f"guid: {package_guid},", f"guid: {copy_guid},")
    files[scene] = text
    files[scene.with_name(scene.name + ".meta")] = meta_text(scene, guid_of(relative(scene)), folder=False)
    return files


def main() -> int:
    check = check_wanted(__doc__)
    files = generated()
    present = {path for path in SAMPLE.rglob("*") if path.is_file()} if SAMPLE.exists() else set()
    return sync(files, check, PROJECT, "demo_sample.py", "the demo project", extra=sorted(present - set(files)))


if __name__ == "__main__":
    sys.exit(main())
