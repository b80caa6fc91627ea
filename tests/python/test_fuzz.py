"""The fuzz harness (examples/fuzz) for a short budget: no input kind may crash a reader or make
a writer produce a file our readers refuse, and the glTF and USD files written for accepted BVH
mutants pass the Khronos validator and UsdValidation."""
from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest
from pxr import Usd, UsdValidation

import common

FUZZ_SECONDS = float(os.environ.get("OMG_FUZZ_SECONDS", "45"))
KEEP = 16


@pytest.fixture(scope="module")
def fuzzed(tmp_path_factory) -> tuple[Path, str]:
    exe = common.REPO / "target" / "release" / "examples" / "fuzz"
    assert exe.is_file(), f"{exe} missing: `cargo test --release` (or `cargo build --release --examples`) builds it"
    out = tmp_path_factory.mktemp("fuzz")
    p = common.run([str(exe), "--seconds", str(FUZZ_SECONDS), "--seed", "7", "--keep", str(KEEP),
                    "--out", str(out)], timeout=FUZZ_SECONDS + 300)
    print(p.stdout)
    print(p.stderr)
    assert p.returncode == 0, f"fuzz exited {p.returncode}:\n{p.stdout}\n{p.stderr}"
    return out, p.stdout


def test_fuzz_finds_no_failures(fuzzed):
    _, report = fuzzed
    assert " 0 failures" in report.splitlines()[0], report
    rows = {line.split()[0]: line.split()[1:] for line in report.splitlines()[2:8]}
    assert set(rows) == {"bvh", "jobs", "npy", "skeleton", "species", "train"}, report
    for kind, (cases, accepted, failed, _) in rows.items():
        assert int(cases) > 100, f"{kind}: only {cases} cases"
        assert int(accepted) > 0, f"{kind}: no mutant accepted, so nothing past the parser ran"
        assert int(failed) == 0


def kept(fuzzed, ext: str) -> list[Path]:
    out, _ = fuzzed
    files = sorted((out / "accepted").glob(f"case-*/out.{ext}"))
    assert len(files) == KEEP, f"{len(files)} kept .{ext} files (expected {KEEP})"
    return files


def test_accepted_mutants_glb_pass_the_khronos_validator(fuzzed):
    node = shutil.which("node")
    assert node, "node not found on PATH (needed for tests/js/validate.js)"
    files = kept(fuzzed, "glb")
    p = common.run([node, common.JS_VALIDATE, *map(str, files)], timeout=300)
    reports = [json.loads(line) for line in p.stdout.splitlines() if line.strip()]
    assert len(reports) == len(files), p.stdout + p.stderr
    for rep in reports:
        bad = [m for m in rep["messages"] if m["severity"] in (0, 1)]
        assert rep["errors"] == 0 and rep["warnings"] == 0, \
            f"{rep['file']}: " + "\n".join(f"  {m['code']} {m.get('pointer')}: {m['message']}" for m in bad)


def test_accepted_mutants_usda_pass_usd_validation(fuzzed):
    registry = UsdValidation.ValidationRegistry()
    for path in kept(fuzzed, "usda"):
        stage = Usd.Stage.Open(str(path))
        assert stage, f"pxr could not open {path}"
        issues = UsdValidation.ValidationContext(registry.GetOrLoadAllValidators()).Validate(stage)
        errors = [f"{e.GetIdentifier()}: {e.GetMessage()}" for e in issues
                  if e.GetType() == UsdValidation.ValidationErrorType.Error]
        assert not errors, f"{path}:\n" + "\n".join(errors)
