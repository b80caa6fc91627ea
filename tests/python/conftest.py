"""pytest fixtures: the data directory, the omg binary, and one converted case per parameter.

Each case is converted once per session (BVH + GLB + USDA in a temp dir) and its reference
joint positions are written by `omg inspect --positions`."""
from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402


def pytest_report_header(config):
    return [f"omg binary: {common.omg_bin()}", f"omg data:   {common.data_dir()}"]


@pytest.fixture(scope="session")
def data_dir() -> Path:
    d = common.data_dir()
    if not d.is_dir():
        msg = (f"motion data directory {d} not found (set OMG_DATA to the folder holding "
               f"dog-mann/, human-bandai/ and human-cmu/)")
        if os.environ.get("OMG_REQUIRE_DATA") == "1":
            pytest.fail(msg + "; OMG_REQUIRE_DATA=1 so this is an error", pytrace=False)
        print(f"\nSKIP: {msg}", file=sys.stderr)
        pytest.skip(msg)
    return d


@pytest.fixture(scope="session")
def omg() -> Path:
    b = common.omg_bin()
    if not (b.is_file() and os.access(b, os.X_OK)):
        pytest.fail(f"omg binary {b} not found or not executable (build it with `cargo build --release` "
                    f"or set OMG_BIN)", pytrace=False)
    return b


@pytest.fixture(scope="session")
def out_root(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("omg-out")


@pytest.fixture(scope="session", params=common.CASES, ids=[c.id for c in common.CASES])
def case(request, omg, data_dir, out_root) -> common.Converted:
    c: common.Case = request.param
    conv = common.convert_case(omg, c, data_dir, out_root / c.id)
    print(f"\n[{c.id}] source {conv.source.name}: {conv.ref.frames} frames @ {conv.ref.fps:g} fps, "
          f"{len(conv.ref.joints)} joints; convert {conv.timings['convert']:.2f}s, "
          f"inspect {conv.timings['inspect']:.2f}s", file=sys.stderr)
    return conv


@pytest.fixture(scope="session")
def record():
    """record(case_id, check, text): lines printed in the terminal summary (max errors etc.)."""
    return common.record


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    if not common.RESULTS:
        return
    terminalreporter.section("omg output checks: measured values")
    for (case_id, check), text in sorted(common.RESULTS.items()):
        terminalreporter.write_line(f"{case_id:32s} {check:28s} {text}")
