#!/usr/bin/env bash
# Installs the tools the Python/Node test harness (tests/python, tests/js) validates omg's outputs with:
#   <repo>/.venv            python3.11 venv with tests/python/requirements.txt (usd-core, bpy, numpy, pytest)
#   <repo>/tests/js/node_modules   gltf-validator via `npm ci` (exact version from package-lock.json)
#   chromium, ffmpeg, slurm-wlm, munge   Debian's packages (apt-get): a headless browser for the
#                                  dailies page, the MP4 encoder (and ffprobe) for previews, a
#                                  Slurm cluster for the farm tests
# Idempotent: each step is skipped when its stamp (keyed on the hash of its input files) is current.
# Run from anywhere. Needs network access to PyPI and the npm registry on the first run.
# Env: PYTHON (default: python3.11, else python3; must be CPython 3.11 because bpy 5.0.1 is cp311-only).
set -euo pipefail

SCRIPT_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(git -C "$SCRIPT_DIR" rev-parse --show-toplevel 2>/dev/null || (cd "$SCRIPT_DIR/.." && pwd))"
VENV="$REPO/.venv"
REQ="$REPO/tests/python/requirements.txt"
JS_DIR="$REPO/tests/js"

log() { printf '[setup-test-env] %s\n' "$*"; }

hash_of() { cat "$@" | sha256sum | cut -d' ' -f1; }

# ---------- Python ----------
if [[ -z "${PYTHON:-}" ]]; then
    if command -v python3.11 >/dev/null 2>&1; then PYTHON=python3.11; else PYTHON=python3; fi
fi
PYVER="$("$PYTHON" -c 'import sys; print("%d.%d" % sys.version_info[:2])')"
if [[ "$PYVER" != "3.11" ]]; then
    log "ERROR: $PYTHON is Python $PYVER; bpy==5.0.1 needs CPython 3.11 (set PYTHON=/path/to/python3.11)"
    exit 1
fi

if [[ ! -x "$VENV/bin/python" ]]; then
    log "creating venv $VENV with $PYTHON ($("$PYTHON" --version 2>&1))"
    "$PYTHON" -m venv "$VENV"
else
    log "venv $VENV exists"
fi

REQ_HASH="$(hash_of "$REQ")"
PY_STAMP="$VENV/.omg-requirements.sha256"
if [[ -f "$PY_STAMP" && "$(cat "$PY_STAMP")" == "$REQ_HASH" ]] \
    && "$VENV/bin/python" -c 'import pxr, bpy, numpy, pytest' >/dev/null 2>&1 \
    && [[ -x "$VENV/bin/openjd" && -x "$VENV/bin/kubernetes-validate" ]]; then
    log "python requirements already installed (stamp $REQ_HASH)"
else
    log "installing $REQ into $VENV (bpy is a ~370 MB wheel; this takes a minute)"
    "$VENV/bin/python" -m pip install --disable-pip-version-check --quiet --upgrade pip
    "$VENV/bin/python" -m pip install --disable-pip-version-check -r "$REQ"
    "$VENV/bin/python" -c 'import bpy, numpy; from pxr import Usd; print("bpy", bpy.app.version_string, "usd", Usd.GetVersion(), "numpy", numpy.__version__)'
    printf '%s\n' "$REQ_HASH" >"$PY_STAMP"
    log "python requirements installed"
fi

# ---------- Node ----------
if ! command -v npm >/dev/null 2>&1; then
    log "ERROR: npm not found (need Node >= 18 with npm)"
    exit 1
fi
JS_HASH="$(hash_of "$JS_DIR/package.json" "$JS_DIR/package-lock.json")"
JS_STAMP="$JS_DIR/node_modules/.omg-lock.sha256"
if [[ -f "$JS_STAMP" && "$(cat "$JS_STAMP")" == "$JS_HASH" && -f "$JS_DIR/node_modules/gltf-validator/package.json" ]]; then
    log "node modules already installed (stamp $JS_HASH)"
else
    log "npm ci in $JS_DIR"
    (cd "$JS_DIR" && npm ci --no-audit --no-fund)
    printf '%s\n' "$JS_HASH" >"$JS_STAMP"
    log "gltf-validator $(node -p "require('$JS_DIR/node_modules/gltf-validator/package.json').version") installed"
fi

# ---------- Debian packages ----------
# chromium opens the dailies page headless (tests/python/test_dailies.py); ffmpeg encodes and
# ffprobe reads back MP4 previews (tests/python/test_previews.py); slurm-wlm and munge make the
# single-node Slurm cluster of tests/python/test_farm.py (tests/farm/slurm-cluster.sh).
if command -v chromium >/dev/null 2>&1 && command -v ffmpeg >/dev/null 2>&1 \
    && command -v slurmctld >/dev/null 2>&1 && command -v munged >/dev/null 2>&1; then
    log "chromium, ffmpeg, slurm and munge already installed ($(chromium --version 2>/dev/null | head -1))"
else
    SUDO=""
    if [[ "$(id -u)" != "0" ]]; then
        if command -v sudo >/dev/null 2>&1; then SUDO="sudo"; else
            log "ERROR: a Debian package is missing and installing it needs root (apt-get install chromium ffmpeg slurm-wlm munge)"
            exit 1
        fi
    fi
    log "installing chromium, ffmpeg, slurm-wlm and munge with apt-get (Debian's packages)"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium ffmpeg slurm-wlm munge >/dev/null
    log "installed $(chromium --version 2>/dev/null | head -1), $(ffmpeg -version 2>/dev/null | head -1), $(slurmctld -V 2>/dev/null)"
fi

log "done. Run: $VENV/bin/python -m pytest $REPO/tests/python -q"
