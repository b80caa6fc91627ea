#!/usr/bin/env bash
# The test command (README, second command): builds omg, installs the real tools the output tests
# use (Python venv with usd-core and bpy, the npm glTF validator), and runs every test.
# Set OMG_REQUIRE_DATA=1 to make missing ../shared/data an error instead of a skip (CI does), and
# OMG_REQUIRE_TEXT_MODEL=1 the same for the text model.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

step() { printf '\n== %s\n' "$*"; }

step "build (release)"
cargo build --release --locked --bins --examples

step "install the text model"
scripts/setup.sh

step "install test tools"
scripts/setup-test-env.sh

step "rust tests"
cargo test --release --locked

step "output tests against usd-core, gltf-validator and Blender"
OMG_BIN="$PWD/target/release/omg" .venv/bin/python -m pytest tests/python -q

step "all tests passed"
