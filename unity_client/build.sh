#!/usr/bin/env bash
# Builds the Unity client's engine-free Core with mono's mcs as Unity would see it (C# 7.2, no
# UnityEngine: a reference to it fails here), its EditMode tests against NUnit 2.6 and the
# headless client, then runs what was asked:
#   build.sh build              compile only
#   build.sh test [NUNIT ARGS]  compile, then run the EditMode tests with nunit-console
#   build.sh headless [ARGS]    compile, then run the headless client (--help for its options)
# Output goes to $SMGDIFF_CSHARP_OUT (default out/csharp at the repository root).
set -euo pipefail
HERE="$(cd "$(dirname "$0")" && pwd)"
ROOT="$(dirname "$HERE")"
OUT="${SMGDIFF_CSHARP_OUT:-$ROOT/out/csharp}"
NUNIT="${NUNIT_FRAMEWORK:-/usr/lib/cli/nunit.framework-2.6.3/nunit.framework.dll}"
CSC=(mcs -langversion:7.2 -warnaserror+ -nologo -debug)

for tool in mcs mono nunit-console; do
  command -v "$tool" >/dev/null || { echo "build.sh: $tool not found; run \`make setup\` (installs mono-devel and nunit-console)" >&2; exit 2; }
done
[[ -f "$NUNIT" ]] || { echo "build.sh: $NUNIT not found; run \`make setup\` or set NUNIT_FRAMEWORK" >&2; exit 2; }

mkdir -p "$OUT"
cd "$HERE"
"${CSC[@]}" -target:library -out:"$OUT/SMGDiff.Core.dll" -recurse:'Assets/SMGDiff/Runtime/Core/*.cs'
cp "$NUNIT" "$OUT/"
"${CSC[@]}" -target:library -out:"$OUT/SMGDiff.Tests.EditMode.dll" -r:"$OUT/SMGDiff.Core.dll" -r:"$OUT/nunit.framework.dll" \
  -recurse:'Assets/SMGDiff/Tests/EditMode/*.cs'
"${CSC[@]}" -target:exe -out:"$OUT/smgdiff-headless.exe" -r:"$OUT/SMGDiff.Core.dll" -recurse:'headless/*.cs'

command="${1:-build}"
shift || true
case "$command" in
  build) ;;
  test)
    # The tests find protocol/vectors and the server from here; -noshadow keeps that path.
    export SMGDIFF_REPO="$ROOT"
    cd "$OUT"
    nunit-console -nologo -noshadow -nodots -labels -xml="$OUT/TestResult.xml" SMGDiff.Tests.EditMode.dll "$@"
    ;;
  headless) exec mono "$OUT/smgdiff-headless.exe" "$@" ;;
  *) echo "build.sh: unknown command $command (build, test or headless)" >&2; exit 2 ;;
esac
