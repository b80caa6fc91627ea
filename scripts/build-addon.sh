#!/usr/bin/env bash
# Builds the installable Blender extension zip of blender-addon/omg and validates it:
#   target/blender-addon/omg-<version>.zip   (the package's files, blender_manifest.toml at the top)
# Usage: scripts/build-addon.sh [OUT_DIR]
# The builder is Blender's own extension tool, found as (in order):
#   1. $BLENDER or `blender` on PATH:  blender --command extension build / validate
#   2. the copy inside the test venv's bpy (scripts/setup-test-env.sh): the same blender_ext.py
#   3. otherwise python3's zipfile, following the manifest's [build] paths_exclude_pattern
# OMG_ADDON_BUILDER=zipfile forces the third (the tests compare it with Blender's).
# Install the zip in Blender: Edit > Preferences > Get Extensions > Install from Disk, or
#   blender --command extension install-file -r user_default -e target/blender-addon/omg-<version>.zip
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

SRC="blender-addon/omg"
OUT="${1:-target/blender-addon}"
mkdir -p "$OUT"
VERSION="$(sed -n 's/^version *= *"\(.*\)"/\1/p' "$SRC/blender_manifest.toml" | head -n1)"
ZIP="$OUT/omg-$VERSION.zip"
rm -f "$ZIP"

log() { printf '[build-addon] %s\n' "$*"; }

BLENDER="${BLENDER:-$(command -v blender || true)}"
VENV_PY=".venv/bin/python"
EXT_TOOL="$(ls .venv/lib/python3*/site-packages/bpy/*/scripts/addons_core/bl_pkg/cli/blender_ext.py 2>/dev/null | head -n1 || true)"
if [[ "${OMG_ADDON_BUILDER:-}" == "zipfile" ]]; then
    BLENDER="" EXT_TOOL=""
fi

if [[ -n "$BLENDER" ]]; then
    log "building with $BLENDER --command extension build"
    "$BLENDER" --factory-startup --command extension build --source-dir "$SRC" --output-filepath "$ZIP"
    "$BLENDER" --factory-startup --command extension validate "$ZIP"
elif [[ -n "$EXT_TOOL" && -x "$VENV_PY" ]]; then
    # Blender's `--command extension` runs this same file, with the tags list Blender ships.
    TAGS="$(dirname "$EXT_TOOL")/../../../modules/_bpy_internal/extensions/tags.py"
    log "building with $EXT_TOOL"
    "$VENV_PY" "$EXT_TOOL" build --source-dir "$SRC" --output-filepath "$ZIP" --valid-tags "$TAGS"
    "$VENV_PY" "$EXT_TOOL" validate "$ZIP" --valid-tags "$TAGS"
else
    log "no Blender found: building with python3 zipfile (not validated by Blender's tool)"
    python3 - "$SRC" "$ZIP" <<'EOF'
import fnmatch, os, sys, tomllib, zipfile
src, out = sys.argv[1], sys.argv[2]
with open(os.path.join(src, "blender_manifest.toml"), "rb") as fh:
    patterns = tomllib.load(fh).get("build", {}).get("paths_exclude_pattern", [])
def excluded(rel, is_dir):
    # gitignore-style, as Blender's builder reads them: "/x" anchors at the package root,
    # a trailing "/" matches folders only, otherwise any path component may match.
    for pat in patterns:
        anchored, dir_only = pat.startswith("/"), pat.endswith("/")
        pat = pat.strip("/")
        if dir_only and not is_dir:
            continue
        if anchored:
            if fnmatch.fnmatchcase(rel, pat):
                return True
        elif any(fnmatch.fnmatchcase(part, pat) for part in rel.split("/")):
            return True
    return False
with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
    for root, dirs, files in os.walk(src):
        rel_root = os.path.relpath(root, src).replace(os.sep, "/")
        rel_root = "" if rel_root == "." else rel_root + "/"
        dirs[:] = sorted(d for d in dirs if not excluded(rel_root + d, True))
        for f in sorted(files):
            if not excluded(rel_root + f, False):
                z.write(os.path.join(root, f), rel_root + f)
print(f"created: {out}")
EOF
fi

python3 - "$ZIP" <<'EOF'
import sys, zipfile
names = zipfile.ZipFile(sys.argv[1]).namelist()
assert "blender_manifest.toml" in names and "__init__.py" in names, f"bad layout: {names}"
print(f"[build-addon] {sys.argv[1]}: {len(names)} files, blender_manifest.toml at the top level")
EOF
