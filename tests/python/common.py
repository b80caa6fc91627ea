"""Helpers shared by the omg output tests: locating omg and the data, the test cases,
the reference positions written by `omg inspect`, a self-contained GLB reader and the
small bits of rotation math the readers need. Only numpy is used here."""
from __future__ import annotations

import json
import os
import struct
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
JS_VALIDATE = REPO / "tests" / "js" / "validate.js"

POS_TOL_M = 1e-4       # pxr / GLB world positions vs reference (metres)
BLENDER_TOL_M = 1e-3   # Blender pose-bone heads vs reference (metres)
IBM_TOL = 1e-5         # inverse bind matrices vs inverse rest world matrices (elementwise)
QUAT_NORM_TOL = 1e-6   # | |q| - 1 | for float rotation outputs
BLENDER_SAMPLES = 12   # frames sampled per clip in Blender


def omg_bin() -> Path:
    return Path(os.environ.get("OMG_BIN", REPO / "target" / "release" / "omg"))


def data_dir() -> Path:
    env = os.environ.get("OMG_DATA")
    return Path(env) if env else (REPO.parent / "shared" / "data")


# --------------------------------------------------------------------------- cases

@dataclass(frozen=True)
class Case:
    id: str
    source: str                    # how to find the input: "rel/path.bvh" or "smallest:rel/dir"
    args: tuple[str, ...]          # options shared by convert and inspect
    mesh: bool = True              # False -> also pass --no-mesh to convert

    def resolve(self, data: Path) -> Path:
        if self.source.startswith("smallest:"):
            d = data / self.source[len("smallest:"):]
            files = sorted(d.glob("*.bvh"), key=lambda p: (p.stat().st_size, p.name))
            if not files:
                raise FileNotFoundError(f"no .bvh files in {d}")
            return files[0]
        return data / self.source

    def convert_args(self) -> list[str]:
        return list(self.args) + ([] if self.mesh else ["--no-mesh"])


CMU_SCALE = "0.0564444"
CASES = [
    Case("dog-D1_010_KAN01_002", "dog-mann/D1_010_KAN01_002.bvh", ("--scale", "0.01")),
    Case("dog-D1_ex04_KAN02_003", "dog-mann/D1_ex04_KAN02_003.bvh", ("--scale", "0.01")),
    Case("dog-D1_010_KAN01_002-nomesh", "dog-mann/D1_010_KAN01_002.bvh", ("--scale", "0.01"), mesh=False),
    Case("bandai-set1-smallest", "smallest:human-bandai/set1", ("--scale", "0.01", "--keep-translations")),
    Case("bandai-set2-smallest", "smallest:human-bandai/set2", ("--scale", "0.01", "--keep-translations")),
    Case("cmu-01_01", "human-cmu/01_01.bvh", ("--scale", CMU_SCALE)),
    Case("cmu-01_01-30fps", "human-cmu/01_01.bvh", ("--scale", CMU_SCALE, "--fps", "30")),
]


@dataclass
class Reference:
    fps: float
    frames: int
    joints: list[str]
    parents: list[int]
    positions: np.ndarray          # (frames, joints, 3) float64, metres, Y up

    @staticmethod
    def load(path: Path) -> "Reference":
        d = json.loads(Path(path).read_text())
        pos = np.asarray(d["positions"], dtype=np.float64)
        ref = Reference(float(d["fps"]), int(d["frames"]), list(d["joints"]), [int(p) for p in d["parents"]], pos)
        j = len(ref.joints)
        assert pos.shape == (ref.frames, j, 3), f"{path}: positions shape {pos.shape} != ({ref.frames}, {j}, 3)"
        assert len(ref.parents) == j, f"{path}: {len(ref.parents)} parents for {j} joints"
        assert len(set(ref.joints)) == j, f"{path}: duplicate joint names"
        assert ref.frames >= 2 and ref.fps > 0
        return ref


@dataclass
class Converted:
    case: Case
    source: Path
    dir: Path
    bvh: Path
    glb: Path
    usda: Path
    ref_path: Path
    ref: Reference
    timings: dict = field(default_factory=dict)

    def __repr__(self):
        return f"Converted({self.case.id}, {self.dir})"


def run(cmd: list, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=timeout)


def convert_case(omg: Path, case: Case, data: Path, out: Path) -> Converted:
    src = case.resolve(data)
    out.mkdir(parents=True, exist_ok=True)
    stem = case.id
    c = Converted(case, src, out, out / f"{stem}.bvh", out / f"{stem}.glb", out / f"{stem}.usda",
                  out / f"{stem}.ref.json", None)  # type: ignore[arg-type]
    cmds = {
        "convert": [omg, "convert", src, "-o", c.bvh, "-o", c.glb, "-o", c.usda, *case.convert_args()],
        "inspect": [omg, "inspect", src, *case.args, "--positions", c.ref_path],
    }
    for name, cmd in cmds.items():
        t0 = time.perf_counter()
        p = run(cmd)
        c.timings[name] = time.perf_counter() - t0
        if p.returncode != 0:
            raise AssertionError(
                f"`{' '.join(map(str, cmd))}` exited {p.returncode}\nstdout:\n{p.stdout[-4000:]}\nstderr:\n{p.stderr[-4000:]}")
    for f in (c.bvh, c.glb, c.usda, c.ref_path):
        assert f.is_file() and f.stat().st_size > 0, f"omg did not write {f}"
    c.ref = Reference.load(c.ref_path)
    return c


def sample_frames(frames: int, k: int = BLENDER_SAMPLES) -> list[int]:
    """k frame indices spread over [0, frames-1], first and last included."""
    return sorted({int(round(x)) for x in np.linspace(0, frames - 1, min(k, frames))})


def yup_to_zup(p: np.ndarray) -> np.ndarray:
    """Blender's importers map Y-up (x, y, z) to Z-up (x, -z, y)."""
    p = np.asarray(p)
    return np.stack([p[..., 0], -p[..., 2], p[..., 1]], axis=-1)


def max_error(a: np.ndarray, b: np.ndarray) -> tuple[float, tuple]:
    """max Euclidean distance over the leading axes and the index where it occurs."""
    d = np.linalg.norm(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64), axis=-1)
    idx = np.unravel_index(int(np.argmax(d)), d.shape)
    return float(d[idx]), tuple(int(i) for i in idx)


def describe_error(name: str, err: float, idx: tuple, joints: list[str], got, want) -> str:
    frame, joint = idx[0], idx[1]
    return (f"{name}: max position error {err:.3e} m at frame {frame}, joint {joints[joint]!r}: "
            f"got {np.round(np.asarray(got)[idx], 6).tolist()}, reference {np.round(np.asarray(want)[idx], 6).tolist()}")


# --------------------------------------------------------------------------- rotation math

def quat_xyzw_to_mat3(q: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions (x, y, z, w), any norm -> (..., 3, 3) rotation matrices (normalised first)."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    m = np.empty(q.shape[:-1] + (3, 3))
    m[..., 0, 0] = 1 - 2 * (y * y + z * z)
    m[..., 0, 1] = 2 * (x * y - z * w)
    m[..., 0, 2] = 2 * (x * z + y * w)
    m[..., 1, 0] = 2 * (x * y + z * w)
    m[..., 1, 1] = 1 - 2 * (x * x + z * z)
    m[..., 1, 2] = 2 * (y * z - x * w)
    m[..., 2, 0] = 2 * (x * z - y * w)
    m[..., 2, 1] = 2 * (y * z + x * w)
    m[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return m


def trs_to_mat4(t: np.ndarray, r_xyzw: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Column-vector 4x4 matrices T·R·S from (..., 3), (..., 4), (..., 3)."""
    t, s = np.asarray(t, dtype=np.float64), np.asarray(s, dtype=np.float64)
    rot = quat_xyzw_to_mat3(r_xyzw)
    m = np.zeros(rot.shape[:-2] + (4, 4))
    m[..., :3, :3] = rot * s[..., None, :]
    m[..., :3, 3] = t
    m[..., 3, 3] = 1.0
    return m


def slerp_xyzw(q0: np.ndarray, q1: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Shortest-path spherical interpolation of (N, 4) quaternions, u in [0, 1] of shape (N,)."""
    q0 = q0 / np.linalg.norm(q0, axis=-1, keepdims=True)
    q1 = q1 / np.linalg.norm(q1, axis=-1, keepdims=True)
    d = np.sum(q0 * q1, axis=-1)
    q1 = np.where((d < 0)[:, None], -q1, q1)
    d = np.abs(d)
    u = u[:, None]
    theta = np.arccos(np.clip(d, -1.0, 1.0))[:, None]
    sin = np.sin(theta)
    small = sin < 1e-9
    a = np.where(small, 1 - u, np.sin((1 - u) * theta) / np.where(small, 1, sin))
    b = np.where(small, u, np.sin(u * theta) / np.where(small, 1, sin))
    q = a * q0 + b * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


# --------------------------------------------------------------------------- GLB reader

GLB_MAGIC = 0x46546C67
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942

COMPONENT_DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
TYPE_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


class Glb:
    """Minimal, strict GLB 2.0 reader (buffer 0 = the BIN chunk)."""

    def __init__(self, path: Path):
        data = Path(path).read_bytes()
        assert len(data) >= 20, f"{path}: too short for a GLB"
        magic, version, length = struct.unpack_from("<III", data, 0)
        assert magic == GLB_MAGIC, f"{path}: bad magic {magic:#x}"
        assert version == 2, f"{path}: GLB version {version}"
        assert length == len(data), f"{path}: header length {length} != file size {len(data)}"
        off = 12
        chunks = []
        while off < length:
            clen, ctype = struct.unpack_from("<II", data, off)
            off += 8
            assert clen % 4 == 0, f"{path}: chunk length {clen} not 4-aligned"
            assert off + clen <= length, f"{path}: chunk overruns file"
            chunks.append((ctype, data[off:off + clen]))
            off += clen
        assert chunks and chunks[0][0] == CHUNK_JSON, f"{path}: first chunk is not JSON"
        self.json = json.loads(chunks[0][1].decode("utf-8"))
        bins = [c for t, c in chunks[1:] if t == CHUNK_BIN]
        assert len(bins) <= 1 and (len(chunks) < 2 or chunks[1][0] == CHUNK_BIN), f"{path}: bad chunk layout"
        self.bin = bins[0] if bins else b""
        buffers = self.json.get("buffers", [])
        if buffers:
            assert "uri" not in buffers[0], f"{path}: buffer 0 has a uri (expected the GLB BIN chunk)"
            assert buffers[0]["byteLength"] <= len(self.bin), \
                f"{path}: buffer 0 byteLength {buffers[0]['byteLength']} > BIN chunk {len(self.bin)}"
            assert len(self.bin) - buffers[0]["byteLength"] < 4, f"{path}: BIN chunk padding >= 4"
        self.path = path

    def _buffer(self, i: int) -> bytes:
        assert i == 0, f"{self.path}: only buffer 0 (the BIN chunk) is supported, got buffer {i}"
        return self.bin

    def _read_view(self, view_idx: int, acc_offset: int, count: int, dtype, ncomp: int) -> np.ndarray:
        bv = self.json["bufferViews"][view_idx]
        buf = self._buffer(bv["buffer"])
        item = np.dtype(dtype).itemsize
        elem = item * ncomp
        stride = bv.get("byteStride") or elem
        assert stride >= elem, f"{self.path}: bufferView {view_idx} stride {stride} < element {elem}"
        start = bv.get("byteOffset", 0) + acc_offset
        assert start % item == 0, f"{self.path}: accessor data not aligned to its component size"
        end = start + (stride * (count - 1) + elem if count else 0)
        assert end <= bv.get("byteOffset", 0) + bv["byteLength"], f"{self.path}: accessor overruns bufferView {view_idx}"
        assert bv.get("byteOffset", 0) + bv["byteLength"] <= len(buf), f"{self.path}: bufferView {view_idx} overruns buffer"
        arr = np.ndarray((count, ncomp), dtype=np.dtype(dtype).newbyteorder("<"), buffer=buf, offset=start,
                         strides=(stride, item))
        return arr.copy()

    def accessor(self, idx: int) -> np.ndarray:
        """Accessor as float64 array (count, ncomp) (normalised ints converted per the spec)."""
        acc = self.json["accessors"][idx]
        dtype = COMPONENT_DTYPES[acc["componentType"]]
        ncomp = TYPE_COMPONENTS[acc["type"]]
        if acc["type"] in ("MAT2", "MAT3") and np.dtype(dtype).itemsize < 4:
            raise NotImplementedError("column-padded small matrices")
        count = acc["count"]
        if "bufferView" in acc:
            arr = self._read_view(acc["bufferView"], acc.get("byteOffset", 0), count, dtype, ncomp)
        else:
            arr = np.zeros((count, ncomp), dtype=dtype)
        sp = acc.get("sparse")
        if sp:
            ind = sp["indices"]
            idxs = self._read_view(ind["bufferView"], ind.get("byteOffset", 0), sp["count"],
                                   COMPONENT_DTYPES[ind["componentType"]], 1)[:, 0]
            vals = self._read_view(sp["values"]["bufferView"], sp["values"].get("byteOffset", 0), sp["count"], dtype, ncomp)
            arr[idxs.astype(np.int64)] = vals
        out = arr.astype(np.float64)
        if acc.get("normalized"):
            if dtype == np.int8:
                out = np.maximum(out / 127.0, -1.0)
            elif dtype == np.uint8:
                out = out / 255.0
            elif dtype == np.int16:
                out = np.maximum(out / 32767.0, -1.0)
            elif dtype == np.uint16:
                out = out / 65535.0
            else:
                raise AssertionError(f"{self.path}: accessor {idx}: normalized with componentType {acc['componentType']}")
        return out

    # -- scene graph

    def parents(self) -> list[int]:
        nodes = self.json.get("nodes", [])
        par = [-1] * len(nodes)
        for i, n in enumerate(nodes):
            for c in n.get("children", []):
                assert par[c] == -1, f"{self.path}: node {c} has two parents"
                par[c] = i
        return par

    def rest_trs(self, i: int):
        n = self.json["nodes"][i]
        assert "matrix" not in n or not any(k in n for k in ("translation", "rotation", "scale")), \
            f"{self.path}: node {i} has both matrix and TRS"
        return (np.array(n.get("translation", [0, 0, 0]), dtype=np.float64),
                np.array(n.get("rotation", [0, 0, 0, 1]), dtype=np.float64),
                np.array(n.get("scale", [1, 1, 1]), dtype=np.float64))

    def rest_local(self, i: int) -> np.ndarray:
        n = self.json["nodes"][i]
        if "matrix" in n:
            return np.array(n["matrix"], dtype=np.float64).reshape(4, 4).T  # column-major
        return trs_to_mat4(*self.rest_trs(i))

    def topo_order(self) -> list[int]:
        par = self.parents()
        order, seen = [], set()

        def visit(i, stack=()):
            if i in seen:
                return
            assert i not in stack, f"{self.path}: node cycle through {i}"
            if par[i] >= 0:
                visit(par[i], stack + (i,))
            seen.add(i)
            order.append(i)

        for i in range(len(par)):
            visit(i)
        return order


def sample_channel(times_in: np.ndarray, values: np.ndarray, interp: str, path: str, t: np.ndarray) -> np.ndarray:
    """Evaluate a glTF sampler (input (K,), output (K*m, n)) at times t (F,)."""
    k = len(times_in)
    if interp == "CUBICSPLINE":
        v = values.reshape(k, 3, -1)
        a_in, val, b_out = v[:, 0], v[:, 1], v[:, 2]
    else:
        val = values
    if k == 1:
        return np.repeat(val[:1], len(t), axis=0)
    i = np.clip(np.searchsorted(times_in, t, side="right") - 1, 0, k - 2)
    t0, t1 = times_in[i], times_in[i + 1]
    dt = t1 - t0
    u = np.clip((t - t0) / dt, 0.0, 1.0)
    if interp == "STEP":
        return np.where((u >= 1.0)[:, None], val[i + 1], val[i])
    if interp == "CUBICSPLINE":
        u2, u3 = u * u, u * u * u
        h = [2 * u3 - 3 * u2 + 1, (u3 - 2 * u2 + u) * dt, -2 * u3 + 3 * u2, (u3 - u2) * dt]
        out = (h[0][:, None] * val[i] + h[1][:, None] * b_out[i] + h[2][:, None] * val[i + 1]
               + h[3][:, None] * a_in[i + 1])
        if path == "rotation":
            out = out / np.linalg.norm(out, axis=-1, keepdims=True)
        return out
    assert interp == "LINEAR", interp
    if path == "rotation":
        return slerp_xyzw(val[i], val[i + 1], u)
    return val[i] * (1 - u)[:, None] + val[i + 1] * u[:, None]


# --------------------------------------------------------------------------- results for the summary

RESULTS: dict = {}


def record(case_id: str, check: str, text: str) -> None:
    RESULTS[(case_id, check)] = text


# --------------------------------------------------------------------------- a fake omg (add-on tests)

# Answers anything but `generate` with a version line (or [] for species). For `generate` it records
# its argv as JSON in $FAKE_ARGV (when set), then per $FAKE_MODE: "usage" exits 2 with an `omg:` message;
# otherwise it prints started/task_started events and writes a partial file into -o, then "hang" sleeps
# 120 s, "fail" reports a failed task and exits 1, "ok" exits 0 (without a manifest).
FAKE_OMG = r'''#!{python}
"""A stand-in for omg: records its argv, then behaves as FAKE_MODE says."""
import json, os, sys, time
argv = sys.argv[1:]
if os.environ.get("FAKE_ARGV"):
    with open(os.environ["FAKE_ARGV"], "w") as fh:
        json.dump(argv, fh)
if argv[:1] != ["generate"]:
    print("[]" if argv[:1] == ["species"] else "omg 0.0.0-fake")
    sys.exit(0)
mode = os.environ.get("FAKE_MODE", "ok")
out = argv[argv.index("-o") + 1]
def ev(**kw):
    print(json.dumps(kw), flush=True)
if mode == "usage":
    print("omg: unknown species 'dgo' (known: cat, dog)", file=sys.stderr)
    sys.exit(2)
ev(event="started", tasks=1, skipped=0)
ev(event="task_started", id="generate/dog/x-s0", index=0, total=1)
with open(os.path.join(out, "x-s0.glb.partial"), "w") as fh:
    fh.write("partial")
if mode == "hang":
    time.sleep(120)
if mode == "fail":
    ev(event="task_failed", id="generate/dog/x-s0", index=0, total=1, error="decoder produced NaN")
    ev(event="finished", done=0, failed=1, skipped=0, manifest=os.path.join(out, "manifest.json"))
    sys.exit(1)
'''


def write_fake_omg(path: Path) -> Path:
    """Writes the fake omg script (run by this Python) to `path`, executable; returns `path`."""
    import sys
    path.write_text(FAKE_OMG.replace("{python}", sys.executable))
    path.chmod(0o755)
    return path
