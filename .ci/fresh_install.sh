#!/usr/bin/env bash
# Installs cgdsl the way a user does, in a clean venv and without the lock, and builds every
# model: this catches an upstream release that breaks cgdsl (manifold3d 4.0 did) before
# users do.
#   1. `pip install .` (core only): a STEP export must be a user error naming the extra.
#   2. `pip install ".[step]"` with the NEWEST versions the ranges in pyproject.toml allow:
#      every models/*.cg builds (exit 0) and every export it reports exists and is not empty.
#   3. the LOWEST versions (each `>=` bound of pyproject.toml pinned): the same build.
# Usage: .ci/fresh_install.sh [newest|lowest|both] (default both). Needs the registry.
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
which="${1:-both}"
PY="${PY:-python3}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
venv="$work/venv"
pip() { "$venv/bin/python" -m pip --disable-pip-version-check "$@"; }

"$PY" -m venv "$venv"
pip install --quiet --upgrade pip
# a copy of the working tree: pip builds a local folder in place (build/, *.egg-info)
mkdir "$work/src"
(cd "$repo" && tar --exclude=./.git --exclude=./.venv --exclude=./build --exclude=./out \
   --exclude='*.egg-info' -cf - .) | tar -xf - -C "$work/src"
src="$work/src"
cd "$work"  # never import cgdsl from the source tree

echo "fresh install: pip install . (core only)"
pip install --quiet "$src"
set +e
"$venv/bin/cgdsl" check "$repo/models/box_lid.cg" >"$work/check.out" 2>&1
rc=$?
set -e
if [ "$rc" != 1 ] || ! grep -q 'error: STEP export needs cgdsl\[step\]: pip install "cgdsl\[step\]"' "$work/check.out"; then
  echo "fresh install: FAILED: without [step], check of a STEP export should say which extra (exit 1), got exit $rc:"
  cat "$work/check.out"
  exit 1
fi
echo "fresh install: core only: a STEP export names the missing extra (exit 1): ok"

build_all() {  # $1: label
  local out="$work/out-$1"
  if ! "$venv/bin/cgdsl" build "$repo"/models/*.cg -o "$out" -q --report "$out/report.json" \
      >"$work/build-$1.log" 2>&1; then
    echo "fresh install ($1): FAILED: cgdsl build models/*.cg"
    cat "$work/build-$1.log"
    echo "versions:"; pip list --format=freeze
    exit 1
  fi
  "$venv/bin/python" - "$out" "$1" <<'EOF'
import json, pathlib, sys
out, label = pathlib.Path(sys.argv[1]), sys.argv[2]
report = json.loads((out / "report.json").read_text())
paths = [pathlib.Path(e["path"]) for s in report["scripts"] for e in s["exports"]]
missing = [str(p) for p in paths if not p.is_file() or p.stat().st_size == 0]
if missing or not paths:
    sys.exit(f"fresh install ({label}): FAILED: exports missing or empty: {missing or 'none written'}")
print(f"fresh install ({label}): {len(report['scripts'])} models built, {len(paths)} files written")
EOF
  echo "fresh install ($1): $(pip list --format=freeze | grep -i -E '^(lark|numpy|scipy|trimesh|manifold3d|ezdxf|rich|cadquery-ocp-novtk)==' | tr '\n' ' ')"
}

if [ "$which" = newest ] || [ "$which" = both ]; then
  echo "fresh install: pip install \".[step]\" (newest versions the ranges allow)"
  pip install --quiet --upgrade --upgrade-strategy eager "$src[step]"
  build_all newest
fi

if [ "$which" = lowest ] || [ "$which" = both ]; then
  # every lower bound of the core dependencies and of [step], pinned
  "$venv/bin/python" - "$src/pyproject.toml" >"$work/lowest.txt" <<'EOF'
import re, sys, tomllib
meta = tomllib.load(open(sys.argv[1], "rb"))["project"]
for req in meta["dependencies"] + meta["optional-dependencies"]["step"]:
    m = re.match(r"\s*([A-Za-z0-9_.-]+)\s*>=\s*([^,;\s]+)", req)
    if m:
        print(f"{m.group(1)}=={m.group(2)}")
EOF
  echo "fresh install: lowest versions: $(tr '\n' ' ' <"$work/lowest.txt")"
  pip install --quiet --only-binary=:all: -r "$work/lowest.txt"
  build_all lowest
fi
