#!/usr/bin/env bash
# Builds the Unity client's engine-free Core with mono's mcs as Unity would see it (C# 7.2, no
# UnityEngine: a reference to it fails here), its EditMode tests against NUnit 2.6 and the
# headless client; then compiles the Unity-side code (Runtime/Unity, Editor) against
# compile-only stubs of the Unity API it uses (tools/unity-stubs), once per input path and for
# the editor and a player, so a typo or a wrong signature there fails here instead of in a
# user's first open (nothing of it runs). Then runs what was asked:
#   build.sh build              compile only
#   build.sh test [NUNIT ARGS]  compile, then run the EditMode tests with nunit-console
#   build.sh headless [ARGS]    compile, then run the headless client (--help for its options)
#   build.sh bench              compile, then print what the client's per-frame work costs here
#   build.sh glue               only the Unity-side compile check (reuses a built Core in the output)
# Output goes to $SMGDIFF_CSHARP_OUT (default out/csharp at the repository root).
set -euo pipefail
HERE="$(cd "$(dirname "$0")" && pwd)"
ROOT="$(dirname "$HERE")"
OUT="${SMGDIFF_CSHARP_OUT:-$ROOT/out/csharp}"
PACKAGE=Packages/com.smgdiff.client   # the UPM package, relative to unity_client/
NUNIT="${NUNIT_FRAMEWORK:-/usr/lib/cli/nunit.framework-2.6.3/nunit.framework.dll}"
CSC=(mcs -langversion:7.2 -warnaserror+ -nologo -debug)

for tool in mcs mono nunit-console; do
  command -v "$tool" >/dev/null || { echo "build.sh: $tool not found; run \`make setup\` (installs mono-devel and nunit-console)" >&2; exit 2; }
done
[[ -f "$NUNIT" ]] || { echo "build.sh: $NUNIT not found; run \`make setup\` or set NUNIT_FRAMEWORK" >&2; exit 2; }

command="${1:-build}"
shift || true
mkdir -p "$OUT"
cd "$HERE"
if [[ "$command" != glue || ! -f "$OUT/SMGDiff.Core.dll" || ! -f "$OUT/SMGDiff.Tests.Shared.dll" ]]; then
  "${CSC[@]}" -target:library -out:"$OUT/SMGDiff.Core.dll" -recurse:"$PACKAGE/Runtime/Core/*.cs"
  cp "$NUNIT" "$OUT/"
  # What both test assemblies use (the fake servers), engine-free like Core.
  "${CSC[@]}" -target:library -out:"$OUT/SMGDiff.Tests.Shared.dll" -r:"$OUT/SMGDiff.Core.dll" -r:"$OUT/nunit.framework.dll" \
    -recurse:"$PACKAGE/Tests/Shared/*.cs"
  "${CSC[@]}" -target:library -out:"$OUT/SMGDiff.Tests.EditMode.dll" -r:"$OUT/SMGDiff.Core.dll" -r:"$OUT/nunit.framework.dll" \
    -r:"$OUT/SMGDiff.Tests.Shared.dll" -recurse:"$PACKAGE/Tests/Editor/*.cs"
  "${CSC[@]}" -target:exe -out:"$OUT/smgdiff-headless.exe" -r:"$OUT/SMGDiff.Core.dll" -recurse:'headless/*.cs'
  "${CSC[@]}" -target:exe -out:"$OUT/smgdiff-client-bench.exe" -r:"$OUT/SMGDiff.Core.dll" -recurse:'bench/*.cs'
fi

# The glue against the stubs. Each compile references what its asmdef references (SMGDiff.Unity:
# Core + Unity.InputSystem; SMGDiff.Editor: Core + SMGDiff.Unity + Unity.InputSystem) plus the engine, and defines
# what Unity defines: UNITY_EDITOR in the editor, ENABLE_INPUT_SYSTEM or
# ENABLE_LEGACY_INPUT_MANAGER from Player Settings' active input handling.
STUBS="$OUT/unity-stubs"
mkdir -p "$STUBS"
"${CSC[@]}" -target:library -out:"$STUBS/UnityEngine.dll" tools/unity-stubs/UnityEngine.cs
"${CSC[@]}" -target:library -out:"$STUBS/Unity.InputSystem.dll" -r:"$STUBS/UnityEngine.dll" tools/unity-stubs/UnityEngine.InputSystem.cs
"${CSC[@]}" -target:library -out:"$STUBS/UnityEditor.dll" -r:"$STUBS/UnityEngine.dll" tools/unity-stubs/UnityEditor.cs
"${CSC[@]}" -target:library -out:"$STUBS/UnityEngine.TestRunner.dll" -r:"$STUBS/UnityEngine.dll" tools/unity-stubs/UnityEngine.TestRunner.cs
glue() {  # glue OUTPUT_NAME SOURCES_GLOB DEFINES REFERENCES... (OUTPUT_NAME may name a subfolder of the stubs' output)
  local name="$1" sources="$2" defines="$3"
  shift 3
  local refs=(-r:"$OUT/SMGDiff.Core.dll" -r:"$STUBS/UnityEngine.dll")
  for ref in "$@"; do refs+=(-r:"$ref"); done
  "${CSC[@]}" -target:library -out:"$STUBS/$name.dll" -define:"$defines" "${refs[@]}" -recurse:"$sources" ||
    { echo "build.sh: the Unity-side code does not compile ($name: $defines) against tools/unity-stubs" >&2; exit 1; }
}
# SMGDIFF_GLUE_RUNTIME / SMGDIFF_GLUE_EDITOR / SMGDIFF_GLUE_PLAYMODE point the check at other folders
# (tests/test_csharp.py checks that a broken copy fails).
RUNTIME="${SMGDIFF_GLUE_RUNTIME:-$PACKAGE/Runtime/Unity}/*.cs"
EDITOR="${SMGDIFF_GLUE_EDITOR:-$PACKAGE/Editor}/*.cs"
PLAYMODE="${SMGDIFF_GLUE_PLAYMODE:-$PACKAGE/Tests/Runtime}/*.cs"
glue SMGDiff.Unity "$RUNTIME" "UNITY_EDITOR;ENABLE_INPUT_SYSTEM" "$STUBS/Unity.InputSystem.dll" "$STUBS/UnityEditor.dll"
glue SMGDiff.Unity.LegacyInput "$RUNTIME" "UNITY_EDITOR;ENABLE_LEGACY_INPUT_MANAGER" "$STUBS/Unity.InputSystem.dll" "$STUBS/UnityEditor.dll"
glue SMGDiff.Unity.Player "$RUNTIME" "ENABLE_INPUT_SYSTEM" "$STUBS/Unity.InputSystem.dll"
glue SMGDiff.Editor "$EDITOR" "UNITY_EDITOR;ENABLE_INPUT_SYSTEM" "$STUBS/SMGDiff.Unity.dll" "$STUBS/Unity.InputSystem.dll" "$STUBS/UnityEditor.dll"
# The PlayMode tests (they run only in Unity's Test Runner), in the editor and in a player build of
# the tests. Each keeps the assembly name SMGDiff.Tests.PlayMode, the one SMGDiff.Unity lets see its
# internals, so the player build goes to a folder of its own.
TESTING=("$OUT/SMGDiff.Tests.Shared.dll" "$OUT/nunit.framework.dll" "$STUBS/UnityEngine.TestRunner.dll" "$STUBS/Unity.InputSystem.dll")
mkdir -p "$STUBS/player"
glue SMGDiff.Tests.PlayMode "$PLAYMODE" "UNITY_EDITOR;ENABLE_INPUT_SYSTEM;UNITY_INCLUDE_TESTS" "$STUBS/SMGDiff.Unity.dll" "${TESTING[@]}" "$STUBS/UnityEditor.dll"
glue player/SMGDiff.Tests.PlayMode "$PLAYMODE" "ENABLE_INPUT_SYSTEM;UNITY_INCLUDE_TESTS" "$STUBS/SMGDiff.Unity.Player.dll" "${TESTING[@]}"
# The EditMode tests as Unity compiles them (mono's build above lacks UNITY_EDITOR, so their
# `#if UNITY_EDITOR` lines are checked only here).
glue SMGDiff.Tests.EditMode "$PACKAGE/Tests/Editor/*.cs" "UNITY_EDITOR;UNITY_INCLUDE_TESTS" "$OUT/SMGDiff.Tests.Shared.dll" "$OUT/nunit.framework.dll"

case "$command" in
  build|glue) ;;
  test)
    # The tests find protocol/vectors and the server from here; -noshadow keeps that path.
    export SMGDIFF_REPO="$ROOT"
    cd "$OUT"
    nunit-console -nologo -noshadow -nodots -labels -xml="$OUT/TestResult.xml" SMGDiff.Tests.EditMode.dll "$@"
    ;;
  headless) exec mono "$OUT/smgdiff-headless.exe" "$@" ;;
  bench) exec mono "$OUT/smgdiff-client-bench.exe" ;;
  *) echo "build.sh: unknown command $command (build, test, headless, bench or glue)" >&2; exit 2 ;;
esac
