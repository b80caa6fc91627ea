"""The Blender add-on as a package (issue 8), without running Blender's UI: the manifest against
Blender's extension rules (by hand and with Blender's own validator), the installable zip built by
scripts/build-addon.sh, the code rules (register-only __init__, relative imports, no network, no
shell, docstrings, file size), and the bpy-free `cli` module driving a fake omg (progress events,
cancellation removing partial files, exit codes 1 and 2, the prompt after `--`)."""
from __future__ import annotations

import ast
import importlib.util
import json
import os
import re
import subprocess
import sys
import time
import tomllib
import zipfile
from pathlib import Path

import pytest

import common

PKG = common.REPO / "blender-addon" / "omg"
MANIFEST = PKG / "blender_manifest.toml"
BUILD = common.REPO / "scripts" / "build-addon.sh"

REQUIRED = ("schema_version", "id", "version", "name", "tagline", "maintainer", "type",
            "blender_version_min", "license")
PERMISSIONS = {"files", "network", "clipboard", "camera", "microphone"}
SEMVER = re.compile(r"^(0|[1-9]\d*)\.(0|[1-9]\d*)\.(0|[1-9]\d*)(-[0-9A-Za-z.-]+)?(\+[0-9A-Za-z.-]+)?$")
SPDX = {"GPL-2.0-or-later", "GPL-3.0-or-later", "MIT", "Apache-2.0", "BSD-2-Clause", "BSD-3-Clause",
        "MPL-2.0", "LGPL-2.1-or-later", "LGPL-3.0-or-later", "Zlib", "CC0-1.0"}
NETWORK_MODULES = {"urllib", "http", "socket", "requests", "ftplib", "smtplib", "ssl", "urllib3", "xmlrpc"}


def blender_ext_tool() -> tuple[Path, Path]:
    """Blender's own extension tool (blender_ext.py) and tags list inside the venv's bpy."""
    import bpy  # a missing bpy is an error, not a skip
    base = Path(bpy.utils.resource_path('LOCAL'))           # .../bpy/5.0
    tools = sorted(base.glob("scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    tags = sorted(base.glob("scripts/modules/_bpy_internal/extensions/tags.py"))
    assert tools and tags, f"Blender's extension tool not found under {base}"
    return tools[-1], tags[-1]


def terse_ok(text: str) -> str | None:
    """Blender's rule for taglines and permission reasons: ≤ 64 chars, ends alphanumeric (or a bracket)."""
    if not text or text != text.strip():
        return "empty or padded"
    if len(text) > 64:
        return f"{len(text)} characters (> 64)"
    if not (text[-1].isalnum() or text[-1] in ")]}"):
        return f"ends with punctuation {text[-1]!r}"
    return None


def load_cli():
    """The add-on's bpy-free cli.py as a standalone module."""
    spec = importlib.util.spec_from_file_location("omg_addon_cli", PKG / "cli.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


cli = load_cli()


# --------------------------------------------------------------------------- manifest

def test_manifest_rules():
    m = tomllib.loads(MANIFEST.read_text(encoding="utf-8"))
    missing = [k for k in REQUIRED if k not in m]
    assert not missing, f"blender_manifest.toml lacks required fields {missing}"
    assert m["schema_version"] == "1.0.0"
    assert m["id"] == "omg" and re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", m["id"])
    assert SEMVER.match(m["version"]), f"version {m['version']!r} is not semver"
    assert m["type"] == "add-on"
    assert m["blender_version_min"] == "4.2.0"
    assert (err := terse_ok(m["tagline"])) is None, f"tagline {m['tagline']!r}: {err}"
    assert isinstance(m["license"], list) and m["license"], "license must be a non-empty list"
    for lic in m["license"]:
        assert lic.startswith("SPDX:") and lic[5:] in SPDX, f"license {lic!r} is not an SPDX identifier"
    perms = m.get("permissions")
    assert isinstance(perms, dict) and "files" in perms, "the files permission must be declared"
    assert set(perms) <= PERMISSIONS, f"unknown permissions {set(perms) - PERMISSIONS}"
    assert "network" not in perms, "the add-on must not ask for network access"
    for key, reason in perms.items():
        assert (err := terse_ok(reason)) is None, f"permission {key} reason {reason!r}: {err}"

    def no_empty(value, where):
        assert value not in ("", [], {}), f"{where} is empty (Blender forbids empty values)"
        if isinstance(value, dict):
            for k, v in value.items():
                no_empty(v, f"{where}.{k}")
        elif isinstance(value, list):
            for i, v in enumerate(value):
                no_empty(v, f"{where}[{i}]")
    no_empty(m, "manifest")


def test_manifest_blender_validator():
    tool, tags = blender_ext_tool()
    p = common.run([sys.executable, tool, "validate", PKG, "--valid-tags", tags])
    assert p.returncode == 0, f"Blender's extension validator rejected {PKG}:\n{p.stdout}\n{p.stderr}"


# --------------------------------------------------------------------------- the zip

@pytest.mark.parametrize("builder", ["blender", "zipfile"])
def test_build_zip(tmp_path, builder, record):
    env = dict(os.environ)
    if builder == "zipfile":
        env["OMG_ADDON_BUILDER"] = "zipfile"
    t0 = time.perf_counter()
    p = subprocess.run([str(BUILD), str(tmp_path)], capture_output=True, text=True, env=env, timeout=120)
    assert p.returncode == 0, f"{BUILD} failed:\n{p.stdout}\n{p.stderr}"
    record("addon", f"build zip ({builder})", f"{time.perf_counter() - t0:.2f} s")
    version = tomllib.loads(MANIFEST.read_text())["version"]
    zpath = tmp_path / f"omg-{version}.zip"
    assert zpath.is_file(), f"no {zpath.name} in {sorted(os.listdir(tmp_path))}"
    names = zipfile.ZipFile(zpath).namelist()
    sources = sorted(f.name for f in PKG.glob("*.py"))
    assert "blender_manifest.toml" in names, f"blender_manifest.toml not at the zip's top level: {names}"
    assert sorted(n for n in names if n.endswith(".py")) == sources, names
    assert not [n for n in names if "__pycache__" in n or n.endswith(".pyc")], names
    tool, tags = blender_ext_tool()
    v = common.run([sys.executable, tool, "validate", zpath, "--valid-tags", tags])
    assert v.returncode == 0, f"Blender's validator rejected {zpath}:\n{v.stdout}\n{v.stderr}"


def test_zip_installs_and_enables(tmp_path, omg):
    """The zip installs with Blender's own extension installer and the add-on then works."""
    import bpy
    assert not hasattr(bpy.types, "OMG_OT_generate"), "another copy of the add-on is still registered"
    p = subprocess.run([str(BUILD), str(tmp_path / "dist")], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    zpath = next((tmp_path / "dist").glob("omg-*.zip"))
    repos = bpy.context.preferences.extensions.repos
    repo = repos.new(name="omg zip", module="omg_zip_test", custom_directory=str(tmp_path / "repo"), source='USER')
    try:
        res = bpy.ops.extensions.package_install_files(filepath=str(zpath), repo=repo.module, enable_on_install=True)
        assert res == {'FINISHED'}
        name = f"bl_ext.{repo.module}.omg"
        assert name in bpy.context.preferences.addons, list(bpy.context.preferences.addons.keys())
        assert (tmp_path / "repo" / "omg" / "blender_manifest.toml").is_file()
        bpy.context.preferences.addons[name].preferences.executable = str(omg)
        assert bpy.ops.omg.check() == {'FINISHED'}
    finally:
        repos.remove(repo)
    assert not hasattr(bpy.types, "OMG_OT_generate")


# --------------------------------------------------------------------------- code rules

def modules() -> dict[str, ast.Module]:
    return {f.name: ast.parse(f.read_text(encoding="utf-8"), filename=str(f)) for f in sorted(PKG.glob("*.py"))}


def test_init_only_registers():
    tree = modules()["__init__.py"]
    names = {n.id for node in ast.walk(tree) if isinstance(node, ast.Assign) for n in node.targets
             if isinstance(n, ast.Name)}
    assert "bl_info" not in names, "extensions have no bl_info"
    defs = [n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))]
    assert defs == ["register", "unregister"], f"__init__.py defines {defs}; it should only register"
    for node in tree.body:
        assert isinstance(node, (ast.Import, ast.ImportFrom, ast.FunctionDef, ast.Expr, ast.Assign)), \
            f"__init__.py line {node.lineno}: {type(node).__name__} (only imports and register/unregister)"


def test_code_rules():
    local = {f.stem for f in PKG.glob("*.py")} | {"omg"}
    for name, tree in modules().items():
        lines = len((PKG / name).read_text().splitlines())
        assert lines <= 500, f"{name}: {lines} lines (keep files under ~500)"
        assert ast.get_docstring(tree), f"{name}: no module docstring"
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for a in node.names:
                    top = a.name.split(".")[0]
                    assert top not in local, f"{name}:{node.lineno}: absolute import of {a.name} (use relative)"
                    assert top not in NETWORK_MODULES, f"{name}:{node.lineno}: imports {a.name} (no network access)"
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                top = (node.module or "").split(".")[0]
                assert top not in local, f"{name}:{node.lineno}: absolute import from {node.module} (use relative)"
                assert top not in NETWORK_MODULES, f"{name}:{node.lineno}: imports {node.module} (no network)"
            elif isinstance(node, ast.Call):
                for kw in node.keywords:
                    assert not (kw.arg == "shell" and not (isinstance(kw.value, ast.Constant) and not kw.value.value)), \
                        f"{name}:{node.lineno}: subprocess with shell=True"
            if isinstance(node, (ast.FunctionDef, ast.ClassDef)) and not node.name.startswith("_"):
                assert ast.get_docstring(node), f"{name}:{node.lineno}: public {node.name} has no docstring"
            if isinstance(node, ast.ClassDef) and any(
                    isinstance(b, ast.Name) and b.id in ("Operator", "Panel", "AddonPreferences") for b in node.bases):
                fields = {t.id for s in node.body if isinstance(s, ast.Assign) for t in s.targets
                          if isinstance(t, ast.Name)}
                need = {"bl_idname", "bl_label"} if "Preferences" not in node.name else {"bl_idname"}
                assert need <= fields, f"{name}: {node.name} lacks {need - fields}"
                props = [s for s in node.body if isinstance(s, ast.Assign) and isinstance(s.value, ast.Call)
                         and getattr(s.value.func, "id", "").endswith("Property")]
                assert not props, f"{name}: {node.name} declares properties by assignment, not annotation"


# --------------------------------------------------------------------------- cli with a fake omg



@pytest.fixture()
def fake_omg(tmp_path, monkeypatch):
    monkeypatch.setenv("FAKE_ARGV", str(tmp_path / "argv.json"))
    return common.write_fake_omg(tmp_path / "fake-omg")


def start(fake, tmp_path, mode, monkeypatch, prompt="a dog walks"):
    monkeypatch.setenv("FAKE_MODE", mode)
    staging = cli.make_staging(str(tmp_path / "out"))
    args = cli.generate_args(prompt, "dog", staging, seconds=2, fps=30)
    return cli.Run([str(fake), *args], staging), staging


def test_cli_cancel_terminates_and_removes_partial_files(fake_omg, tmp_path, monkeypatch, record):
    run, staging = start(fake_omg, tmp_path, "hang", monkeypatch)
    deadline = time.monotonic() + 30
    while not (run.progress.current and os.listdir(staging)):
        assert time.monotonic() < deadline, "no task_started event from the fake omg"
        run.poll()
        time.sleep(0.05)
    assert run.progress.current == "generate/dog/x-s0" and run.progress.tasks == 1
    assert "Esc to cancel" in run.status_text()
    t0 = time.perf_counter()
    run.cancel()
    record("addon", "cli cancel (terminate + clean)", f"{time.perf_counter() - t0:.3f} s")
    assert run.returncode is not None, "omg still runs after cancel()"
    assert not os.path.exists(staging), f"partial files left in {staging}"


def test_cli_failed_task_exit_1(fake_omg, tmp_path, monkeypatch):
    run, staging = start(fake_omg, tmp_path, "fail", monkeypatch)
    assert run.wait(30) == 1
    with pytest.raises(cli.OmgError, match=r"^omg: generate/dog/x-s0: decoder produced NaN$"):
        run.check()
    assert not os.path.exists(staging)


def test_cli_usage_error_exit_2(fake_omg, tmp_path, monkeypatch):
    run, staging = start(fake_omg, tmp_path, "usage", monkeypatch)
    assert run.wait(30) == 2
    with pytest.raises(cli.OmgError, match=r"^omg: unknown species 'dgo' \(known: cat, dog\)$"):
        run.check()
    assert not os.path.exists(staging)


def test_cli_prompt_after_double_dash(fake_omg, tmp_path, monkeypatch):
    run, _ = start(fake_omg, tmp_path, "usage", monkeypatch, prompt="--seed 5 is not an option")
    run.wait(30)
    argv = json.loads((tmp_path / "argv.json").read_text())
    assert argv[0] == "generate" and argv[-2:] == ["--", "--seed 5 is not an option"], argv
    assert argv[argv.index("--species") + 1] == "dog" and argv[argv.index("--progress") + 1] == "json"
    assert argv[argv.index("--seconds") + 1] == "2" and argv[argv.index("--fps") + 1] == "30"


def test_cli_error_messages():
    assert cli.error_message("omg: prompt is empty\n", 2) == "omg: prompt is empty"
    clap = ("error: unexpected argument '--bogus' found\n\n  tip: to pass '--bogus' as a value, use '-- --bogus'"
            "\n\nUsage: omg generate [OPTIONS]\n")
    assert cli.error_message(clap, 2) == "omg: error: unexpected argument '--bogus' found"
    assert cli.error_message("", 101) == "omg exited with code 101"
    with pytest.raises(cli.OmgError, match="not found"):
        cli.find_executable(str(common.REPO / "no-such-omg"))
    with pytest.raises(cli.OmgError, match="not executable"):
        cli.find_executable(str(MANIFEST))


def test_defaults_match_omg_settings():
    """The add-on's seconds / fps defaults and limits are omg's (`omg settings --json`)."""
    out = subprocess.run([str(common.omg_bin()), "settings", "--json"], capture_output=True, text=True,
                         check=True).stdout
    s = json.loads(out)
    assert (cli.DEFAULT_SECONDS, [cli.MIN_SECONDS, cli.MAX_SECONDS]) == (s["seconds"], s["seconds_range"])
    assert (cli.DEFAULT_FPS, [cli.MIN_FPS, cli.MAX_FPS]) == (s["fps"], s["fps_range"])
