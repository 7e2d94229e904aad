"""The hand-written Unity project files: the C# ControlFeel mirror matches the server's dataclass,
the built-in feel schema and skill table are the server's,
every asset has a .meta with a unique GUID, and every GUID the scene and presets refer to exists."""
import dataclasses
import json
import re
import subprocess
import sys
from pathlib import Path

from smgdiff.control.feel import ControlFeel, feel_schema
from smgdiff.skills import SKILLS, skill_table

ROOT = Path(__file__).resolve().parents[1]
UNITY = ROOT / "unity_client"
DEMO = UNITY / "Assets" / "SMGDiff"                       # the demo project's own assets: the scene
PACKAGE = UNITY / "Packages" / "com.smgdiff.client"        # the UPM package: code, input actions, presets
CONTROL = PACKAGE / "Runtime" / "Core" / "Control"
FEEL_CS = CONTROL / "ControlFeel.cs"
PRESETS = PACKAGE / "Runtime" / "Presets"

# GUIDs that live in the editor or in packages, not in Assets/: built-in resources and the Input
# System's importer script.
EXTERNAL_GUIDS = {"0000000000000000e000000000000000", "0000000000000000f000000000000000",
                  "8404be70184654265930450def6a9037"}


def csharp_feel():
    """ControlFeel.cs's fields as {wire name: default}."""
    text = FEEL_CS.read_text(encoding="utf-8")
    fields = {}
    for wire, value in re.findall(r'\[FeelField\("(\w+)".*?\]\s*public \w+ \w+ = ([^;]+);', text, re.DOTALL):
        fields[wire] = value.strip('"')
    return fields


def test_the_csharp_control_feel_mirrors_the_servers():
    fields = csharp_feel()
    server = ControlFeel()
    names = [field.name for field in dataclasses.fields(ControlFeel) if field.name != "speeds"]
    assert list(fields) == names, "same fields in the same order as feel.py"
    for name in names:
        value = getattr(server, name)
        assert (fields[name] == value) if isinstance(value, str) else float(fields[name]) == value, name
    # The default speeds are the built-in schema's (below), which names every skill of the table.
    assert "FeelSchema.Builtin.Find(SpeedsWireName).Default" in FEEL_CS.read_text(encoding="utf-8")


def embedded(name: str):
    """The JSON a generated Builtin*.cs holds."""
    text = (CONTROL / f"{name}.cs").read_text(encoding="utf-8")
    return json.loads(re.search(r'@"(.*)";', text, re.DOTALL).group(1).replace('""', '"'))


def test_the_clients_builtin_tables_are_generated_from_the_servers():
    """The C# client keeps no ranges or skills of its own: BuiltinFeelSchema.cs is feel_schema()
    and BuiltinSkillTable.cs is skill_table() as JSON, and both are current (the tool's --check
    fails when feel.py or skills.py changed and the file did not)."""
    result = subprocess.run([sys.executable, str(UNITY / "tools" / "builtins.py"), "--check"],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    assert embedded("BuiltinFeelSchema") == feel_schema()
    assert embedded("BuiltinSkillTable") == skill_table()
    assert "Min =" not in FEEL_CS.read_text(encoding="utf-8"), "ranges live in the server's schema only"


def test_no_csharp_source_names_a_skill_but_the_legacy_input_keys():
    """The skills come from the server's table: the only skill names in the package's code are
    the old Input Manager's key bindings (it has no named actions to find a skill's button by)."""
    for path in PACKAGE.rglob("*.cs"):
        if path.name.startswith("Builtin") or "Tests" in path.parts:
            continue
        text = re.sub(r"//.*", "", path.read_text(encoding="utf-8"))   # comments may give examples
        if path.name == "ControlInputReader.cs":
            text = re.sub(r"LegacySkillKeys =.*?};", "", text, flags=re.DOTALL)
        named = [skill for skill in SKILLS if f'"{skill}"' in text]
        assert not named, f"{path.relative_to(UNITY)} names the skills {named}"


def test_the_input_actions_have_a_button_for_every_tapped_skill():
    """ControlInputReader finds a skill's button by the skill's name (the Input System ignores case)."""
    actions = json.loads((PACKAGE / "Runtime" / "Input" / "SMGDiffControls.inputactions").read_text(encoding="utf-8"))
    (player,) = actions["maps"]
    names = {action["name"].lower() for action in player["actions"]}
    assert {entry["name"] for entry in skill_table() if entry["input"] == "tap"} <= names


def test_every_preset_sets_every_feel_field():
    text = FEEL_CS.read_text(encoding="utf-8")
    members = re.findall(r'\[FeelField\(".*?\]\s*public \w+ (\w+) =', text, re.DOTALL)
    assert "ShotBrake" in members
    for preset in PRESETS.glob("*.asset"):
        keys = set(re.findall(r"^    (\w+):", preset.read_text(encoding="utf-8"), re.MULTILINE))
        assert set(members) <= keys, f"{preset.name} lacks {sorted(set(members) - keys)}"


def test_every_asset_has_a_meta_with_a_unique_guid():
    result = subprocess.run([sys.executable, str(UNITY / "tools" / "unity_meta.py"), "--check"],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_scene_and_preset_references_resolve():
    known = {re.search(r"^guid: (\w+)$", meta.read_text(encoding="utf-8"), re.MULTILINE).group(1)
             for root in (UNITY / "Assets", PACKAGE) for meta in root.rglob("*.meta")}
    for asset in [DEMO / "Scenes" / "Demo.unity", *PRESETS.glob("*.asset")]:
        for guid in re.findall(r"guid: (\w{32})", asset.read_text(encoding="utf-8")):
            assert guid in known | EXTERNAL_GUIDS, f"{asset.name} refers to {guid}, which no asset has"


def test_a_first_open_finds_the_demo_scene_in_the_build_settings_and_the_package_embedded():
    settings = (UNITY / "ProjectSettings" / "EditorBuildSettings.asset").read_text(encoding="utf-8")
    scene_guid = re.search(r"^guid: (\w+)$", (DEMO / "Scenes" / "Demo.unity.meta").read_text(encoding="utf-8"), re.M).group(1)
    assert "path: Assets/SMGDiff/Scenes/Demo.unity" in settings and f"guid: {scene_guid}" in settings
    package = json.loads((PACKAGE / "package.json").read_text(encoding="utf-8"))
    manifest = json.loads((UNITY / "Packages" / "manifest.json").read_text(encoding="utf-8"))
    assert package["name"] == PACKAGE.name and re.fullmatch(r"\d+\.\d+\.\d+", package["version"])
    assert package["unity"] == "6000.3"
    for dependency, version in package["dependencies"].items():
        assert manifest["dependencies"].get(dependency, version) == version, f"{dependency}: the demo project pins another version"
    assert PACKAGE.name in manifest["testables"], "the demo project's Test Runner lists the package's tests"
    assert (PACKAGE / "CHANGELOG.md").read_text(encoding="utf-8").count(f"## [{package['version']}]") == 1
    asmdefs = {json.loads(path.read_text(encoding="utf-8"))["name"]: path for path in PACKAGE.rglob("*.asmdef")}
    assert set(asmdefs) == {"SMGDiff.Core", "SMGDiff.Unity", "SMGDiff.Editor", "SMGDiff.Tests.Shared",
                            "SMGDiff.Tests.EditMode", "SMGDiff.Tests.PlayMode"}


def test_the_test_assemblies_are_what_the_test_runner_expects():
    """EditMode tests are editor-only; PlayMode tests run on any platform (the Test Runner's PlayMode
    tab); both reference the shared fake servers, whose assembly has no engine in it (mcs builds it).
    Each is a test assembly: NUnit from the Test Framework, compiled only with UNITY_INCLUDE_TESTS."""
    asmdefs = {json.loads(path.read_text(encoding="utf-8"))["name"]: json.loads(path.read_text(encoding="utf-8"))
               for path in (PACKAGE / "Tests").rglob("*.asmdef")}
    for name, asmdef in asmdefs.items():
        assert asmdef["precompiledReferences"] == ["nunit.framework.dll"] and asmdef["overrideReferences"], name
        assert asmdef["defineConstraints"] == ["UNITY_INCLUDE_TESTS"] and not asmdef["autoReferenced"], name
    assert asmdefs["SMGDiff.Tests.Shared"]["noEngineReferences"] and asmdefs["SMGDiff.Tests.Shared"]["includePlatforms"] == []
    assert asmdefs["SMGDiff.Tests.EditMode"]["includePlatforms"] == ["Editor"]
    assert asmdefs["SMGDiff.Tests.PlayMode"]["includePlatforms"] == []
    assert "UnityEngine.TestRunner" in asmdefs["SMGDiff.Tests.PlayMode"]["references"]
    for name in ("SMGDiff.Tests.EditMode", "SMGDiff.Tests.PlayMode"):
        assert "SMGDiff.Tests.Shared" in asmdefs[name]["references"], name
    internals = (PACKAGE / "Runtime" / "Unity" / "AssemblyInfo.cs").read_text(encoding="utf-8")
    assert '[assembly: InternalsVisibleTo("SMGDiff.Tests.PlayMode")]' in internals


def test_input_actions_bind_every_action_in_both_schemes():
    actions = json.loads((PACKAGE / "Runtime" / "Input" / "SMGDiffControls.inputactions").read_text(encoding="utf-8"))
    assert {scheme["name"] for scheme in actions["controlSchemes"]} == {"Keyboard&Mouse", "Gamepad"}
    (player,) = actions["maps"]
    bound = {binding["action"] for binding in player["bindings"]}
    assert bound == {action["name"] for action in player["actions"]}
    ids = [item["id"] for item in player["actions"] + player["bindings"]] + [player["id"]]
    assert len(ids) == len(set(ids))
