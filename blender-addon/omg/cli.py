"""Running the omg command line tool: finding the executable, building argument lists, reading
its `--progress json` events and its error messages, cancelling it, and reading manifest.json.

This module does not import bpy, so it can be used (and tested) outside Blender. It owns no UI:
the operators turn an `OmgError` into a report, and a finished `Run` into imported objects."""
from __future__ import annotations

import json
import os
import queue
import shutil
import subprocess
import tempfile
import threading
import time
from dataclasses import dataclass, field

# omg's task defaults and limits, as `omg settings --json` prints them (a test keeps the two
# equal). Blender property defaults are fixed when the add-on registers, so they are held here
# rather than asked of omg at run time.
DEFAULT_SECONDS = 6.0
MIN_SECONDS = 0.1
MAX_SECONDS = 600.0
DEFAULT_FPS = 30.0
MIN_FPS = 1.0
MAX_FPS = 240.0
from pathlib import Path

#: Formats `omg generate` writes, as named in manifest.json and by `--formats`.
FORMATS = ("glb", "usda", "bvh")

#: Seconds a short query (`--version`, `species --json`) may take before it is abandoned.
QUICK_TIMEOUT_S = 30.0

STAGING_PREFIX = ".omg-partial-"


class OmgError(Exception):
    """A failure to show the user as it is: omg's own message, or why omg could not be run."""


# --------------------------------------------------------------------------- the executable

def find_executable(configured: str = "") -> str:
    """The omg executable to run: `configured` (an absolute path) when set, else `omg` on PATH.

    Raises OmgError naming the path when it is missing, a folder or not executable."""
    if configured:
        path = os.path.abspath(os.path.expanduser(configured))
        if os.path.isdir(path):
            raise OmgError(f"omg executable '{path}' is a folder, not a program (fix it in the add-on preferences)")
        if not os.path.isfile(path):
            raise OmgError(f"omg executable '{path}' not found (fix it in the add-on preferences)")
        if not os.access(path, os.X_OK):
            raise OmgError(f"omg executable '{path}' is not executable")
        return path
    found = shutil.which("omg")
    if not found:
        raise OmgError("omg executable not found on PATH: set its path in the add-on preferences")
    return found


def error_message(stderr: str, returncode: int | None = None) -> str:
    """omg's own message from its stderr: the `omg: ...` lines, or a usage error's `error: ...`
    paragraph, or else the last line; `returncode` is mentioned only when there is no text."""
    lines = [ln.rstrip() for ln in stderr.splitlines()]
    own = [ln for ln in lines if ln.startswith("omg: ")]
    if own:
        return "; ".join(own)
    for i, ln in enumerate(lines):
        if ln.startswith("error: "):
            para = [ln]
            for nxt in lines[i + 1:]:
                if not nxt.strip():
                    break
                para.append(nxt.strip())
            return "omg: " + " ".join(para)
    text = [ln for ln in lines if ln.strip()]
    if text:
        return "omg: " + text[-1].strip()
    return f"omg exited with code {returncode}" if returncode is not None else "omg failed without a message"


def run_quick(exe: str, args: list[str], timeout: float = QUICK_TIMEOUT_S) -> str:
    """Runs `exe args...` to completion and returns its stdout; raises OmgError with omg's message
    when it cannot start, times out or exits non-zero."""
    argv = [exe, *args]
    try:
        p = subprocess.run(argv, stdin=subprocess.DEVNULL, capture_output=True, text=True,
                           encoding="utf-8", errors="replace", timeout=timeout)
    except subprocess.TimeoutExpired:
        raise OmgError(f"'{' '.join(argv)}' did not finish within {timeout:g} s") from None
    except OSError as e:
        raise OmgError(f"cannot run '{exe}': {e.strerror or e}") from None
    if p.returncode != 0:
        raise OmgError(error_message(p.stderr, p.returncode))
    return p.stdout


def version(exe: str) -> str:
    """`omg --version` as printed, e.g. "omg 0.1.0"."""
    return run_quick(exe, ["--version"]).strip()


def species(exe: str) -> list[dict]:
    """The species omg can animate (`omg species --json`): dicts with at least "name"."""
    out = run_quick(exe, ["species", "--json"])
    try:
        data = json.loads(out)
    except json.JSONDecodeError as e:
        raise OmgError(f"'omg species --json' printed invalid JSON: {e}") from None
    if not isinstance(data, list) or not all(isinstance(s, dict) and "name" in s for s in data):
        raise OmgError("'omg species --json' did not print a list of species")
    return data


# --------------------------------------------------------------------------- argument lists

def _num(x: float) -> str:
    """A number as omg should read it: integers without a fraction, others exactly (repr)."""
    x = float(x)
    return str(int(x)) if x.is_integer() else repr(x)


def model_args(checkpoint: str = "", text_model: str = "") -> list[str]:
    """The `--checkpoint` / `--text-model` options for the paths that are set."""
    args = []
    if checkpoint:
        args += ["--checkpoint", checkpoint]
    if text_model:
        args += ["--text-model", text_model]
    return args


def generate_args(prompt: str, species_name: str, out_dir: str, *, seed: int = 0,
                  seconds: float = DEFAULT_SECONDS, fps: float = DEFAULT_FPS, in_place: bool = False, formats: tuple[str, ...] = (),
                  checkpoint: str = "", text_model: str = "", rig: str = "") -> list[str]:
    """Arguments of `omg generate` (without the executable). The prompt comes last, after `--`,
    so a prompt starting with '-' is not read as an option. `rig`: a character file to animate."""
    args = ["generate", "--species", species_name, "--seed", str(int(seed)), "--seconds", _num(seconds),
            "--fps", _num(fps), "--progress", "json", "--previews", "-o", out_dir]
    if formats:
        args += ["--formats", ",".join(formats)]
    if in_place:
        args.append("--in-place")
    if rig:
        args += ["--rig", rig]
    args += model_args(checkpoint, text_model)
    return [*args, "--", prompt]


# --------------------------------------------------------------------------- a running omg

@dataclass
class Progress:
    """What the `--progress json` events said so far."""
    tasks: int = 0
    done: int = 0
    failed: int = 0
    current: str = ""                                  # id of the task being worked on
    errors: list[str] = field(default_factory=list)    # "<task id>: <error>" per failed task
    files: list[str] = field(default_factory=list)     # relative paths of finished tasks
    manifest: str = ""                                 # from the "finished" event


class Run:
    """One omg process started with an argument list (never a shell). Two reader threads collect
    its stdout events and stderr text without touching bpy; `poll()` hands the events over.

    `staging` is a folder owned by this run (omg's `-o`); `cancel()` and failures remove it."""

    def __init__(self, argv: list[str], staging: str | None = None):
        self.argv = [str(a) for a in argv]
        self.staging = staging
        self.progress = Progress()
        self.started = time.monotonic()
        self._events: queue.Queue = queue.Queue()
        self._stderr: list[str] = []
        try:
            self.proc = subprocess.Popen(self.argv, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                         stderr=subprocess.PIPE, text=True, encoding="utf-8",
                                         errors="replace", bufsize=1)
        except OSError as e:
            self.discard()
            raise OmgError(f"cannot run '{self.argv[0]}': {e.strerror or e}") from None
        self._threads = [threading.Thread(target=self._read_stdout, daemon=True),
                         threading.Thread(target=self._read_stderr, daemon=True)]
        for t in self._threads:
            t.start()

    def _read_stdout(self):
        for line in self.proc.stdout:
            line = line.strip()
            if not line:
                continue
            try:
                ev = json.loads(line)
            except json.JSONDecodeError:
                continue                      # not an event (omg prints only events with --progress json)
            if isinstance(ev, dict) and "event" in ev:
                self._events.put(ev)

    def _read_stderr(self):
        for line in self.proc.stderr:
            self._stderr.append(line)

    @property
    def stderr(self) -> str:
        """Everything omg wrote to stderr so far."""
        return "".join(self._stderr)

    @property
    def elapsed(self) -> float:
        """Seconds since the process started."""
        return time.monotonic() - self.started

    def _apply(self, ev: dict):
        p, kind = self.progress, ev.get("event")
        if kind == "started":
            p.tasks = int(ev.get("tasks", 0))
        elif kind == "task_started":
            p.current = str(ev.get("id", ""))
            p.tasks = int(ev.get("total", p.tasks) or p.tasks)
        elif kind == "task_done":
            p.done += 1
            p.files += [str(f) for f in ev.get("files", [])]
        elif kind == "task_failed":
            p.failed += 1
            p.errors.append(f"{ev.get('id', '?')}: {ev.get('error', 'failed')}")
        elif kind == "finished":
            p.manifest = str(ev.get("manifest", ""))

    def poll(self) -> list[dict]:
        """The events that arrived since the last call (already applied to `progress`)."""
        out = []
        while True:
            try:
                ev = self._events.get_nowait()
            except queue.Empty:
                return out
            self._apply(ev)
            out.append(ev)

    @property
    def returncode(self) -> int | None:
        """The exit status, or None while omg runs."""
        return self.proc.poll()

    def _join(self):
        for t in self._threads:
            t.join(timeout=5)
        self.poll()

    def wait(self, timeout: float | None = None) -> int:
        """Blocks until omg exits (cancelling it after `timeout` seconds) and returns its status."""
        try:
            rc = self.proc.wait(timeout=timeout or None)
        except subprocess.TimeoutExpired:
            self.cancel()
            raise OmgError(f"omg did not finish within {timeout:g} s and was stopped") from None
        self._join()
        return rc

    def cancel(self):
        """Terminates omg (killing it if it does not stop) and removes the partial files."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._join()
        self.discard()

    def discard(self):
        """Removes this run's output folder (`staging`) with whatever is in it."""
        if self.staging and os.path.isdir(self.staging):
            shutil.rmtree(self.staging, ignore_errors=True)

    def check(self) -> str:
        """After exit: the manifest path on success; otherwise removes the partial files and raises
        OmgError with omg's message (exit 2), the failed tasks' errors (exit 1) or the exit code."""
        rc = self.proc.poll()
        if rc is None:
            raise OmgError("omg is still running")
        self._join()
        if rc == 0:
            manifest = self.progress.manifest or (os.path.join(self.staging, "manifest.json") if self.staging else "")
            if not manifest or not os.path.isfile(manifest):
                self.discard()
                raise OmgError("omg finished but wrote no manifest.json")
            return manifest
        self.discard()
        if rc == 1 and self.progress.errors:
            raise OmgError("omg: " + "; ".join(self.progress.errors))
        if rc < 0:
            raise OmgError(f"omg was stopped by signal {-rc}")
        raise OmgError(error_message(self.stderr, rc))

    def status_text(self) -> str:
        """One line for the status bar: what omg is doing and for how long."""
        p = self.progress
        what = p.current or "starting"
        count = f" ({p.done + p.failed}/{p.tasks})" if p.tasks > 1 else ""
        return f"omg: {what}{count}, {self.elapsed:.0f} s (Esc to cancel)"


# --------------------------------------------------------------------------- output folders

def make_staging(out_root: str) -> str:
    """A new, empty folder inside `out_root` for one run's files (created with its parents)."""
    os.makedirs(out_root, exist_ok=True)
    return tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=out_root)


def publish(staging: str, dest: str) -> str:
    """Moves a finished run's folder to `dest`, replacing an older result there; returns `dest`."""
    if os.path.isdir(dest):
        shutil.rmtree(dest)
    os.replace(staging, dest)
    return dest


# --------------------------------------------------------------------------- manifest.json

@dataclass
class Task:
    """One task of a manifest, with its files as absolute paths by format."""
    id: str
    prompt: str
    species: str
    seed: int
    seconds: float
    fps: float
    frames: int
    status: str
    error: str | None
    files: dict[str, str]
    entry: dict                     # the manifest's task object as written

    @property
    def label(self) -> str:
        """Name for the imported armature: species and the prompt omg embedded for it (a batch
        applies one prompt to several species, so "a dog walks" becomes "a fox walks" for a fox)."""
        return f"{self.species}: {self.entry.get('prompt_used') or self.prompt}"


def load_manifest(path: str) -> list[Task]:
    """Reads an omg manifest.json (from `omg generate` or `omg batch`); raises OmgError when it is
    not one. File paths in it are relative to its folder."""
    base = Path(path).resolve().parent
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as e:
        raise OmgError(f"cannot read {path}: {e.strerror or e}") from None
    except json.JSONDecodeError as e:
        raise OmgError(f"{path}: not JSON ({e})") from None
    if not isinstance(data, dict) or not isinstance(data.get("tasks"), list):
        raise OmgError(f"{path}: not an omg manifest (no \"tasks\" list)")
    tasks = []
    for i, t in enumerate(data["tasks"]):
        try:
            files = {str(f["format"]): str(base / f["path"]) for f in t.get("files") or []}
            tasks.append(Task(id=str(t["id"]), prompt=str(t["prompt"]), species=str(t["species"]),
                              seed=int(t.get("seed", 0)), seconds=float(t["seconds"]), fps=float(t["fps"]),
                              frames=int(t["frames"]), status=str(t.get("status", "done")),
                              error=t.get("error"), files=files, entry=t))
        except (KeyError, TypeError, ValueError) as e:
            raise OmgError(f"{path}: task {i} is malformed ({type(e).__name__}: {e})") from None
    return tasks


def describe(task: Task) -> str:
    """One line about a finished task, for the report after an import."""
    files = ", ".join(sorted(os.path.basename(f) for f in task.files.values()))
    return f"{task.id}: {task.species}, seed {task.seed}, {task.frames} frames at {task.fps:g} fps ({files})"
