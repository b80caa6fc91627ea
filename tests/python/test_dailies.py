"""The dailies page (issue 17) opened in a real headless browser (Debian's chromium).

Once per module: `omg batch` on a small job (2 prompts x 2 species, 2 s, `--previews`) into a temp
folder. Chromium loads `index.html?selftest` from `file://` and dumps the DOM: the page's own check
(every thumbnail decoded through the DOM, each filter value shows some cards and hides others, no
script errors) is read back from `<pre id="selftest">`. A screenshot must not be blank. Then a
missing thumbnail: `omg report` rebuilds the page and that card says what is missing."""
from __future__ import annotations

import json
import re
import shutil
import struct
import subprocess
import zlib
from pathlib import Path

import pytest

import common

JOB = """
[defaults]
seconds = 2
fps = 20
formats = ["bvh"]
seeds = [0]

[[job]]
name = "walks"
prompts = ["a dog walks forward", "a dog sits down"]
species = ["dog", "fox"]
"""


def chromium() -> str:
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    pytest.fail("chromium not found: scripts/setup-test-env.sh installs Debian's chromium", pytrace=False)


def browse(page: Path, *extra: str) -> subprocess.CompletedProcess:
    cmd = [chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--allow-file-access-from-files",
           "--virtual-time-budget=5000", *extra]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def selftest(page: Path) -> dict:
    r = browse(page, "--dump-dom", page.as_uri() + "?selftest")
    m = re.search(r'<pre id="selftest">(.*?)</pre>', r.stdout, re.S)
    assert m and m.group(1).strip(), f"no self-test result in the dumped page:\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
    return json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&"))


def png_pixels(path: Path) -> tuple[int, int, bytes]:
    """Width, height and RGB(A) rows of an 8-bit non-interlaced PNG (what chromium writes)."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, w = 8, b"", 0
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, colour = struct.unpack(">IIBB", body[:10])
            channels = {2: 3, 6: 4}[colour]
            assert depth == 8
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw = zlib.decompress(idat)
    stride = w * channels
    rows, prev = [], bytearray(stride)
    for y in range(h):
        f, line = raw[y * (stride + 1)], bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - channels] if i >= channels else 0
            b, c = prev[i], prev[i - channels] if i >= channels else 0
            if f == 1:
                line[i] = (line[i] + a) & 255
            elif f == 2:
                line[i] = (line[i] + b) & 255
            elif f == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line))
        prev = line
    return w, h, b"".join(rows)


@pytest.fixture(scope="module")
def run(omg, tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("dailies")
    job = root / "job.toml"
    job.write_text(JOB)
    out = root / "out"
    r = common.run([str(omg), "batch", str(job), "--out", str(out), "--previews", "--progress", "none"])
    assert r.returncode == 0, r.stderr
    return out


def test_every_card_loads_its_thumbnail_and_the_filters_work(run):
    page = run / "index.html"
    assert page.is_file()
    result = selftest(page)
    assert result["cards"] == 4 and result["shown"] == 4, result
    assert result["images"] == 4 and result["broken"] == [], result
    assert result["errors"] == [], result
    by = {(f["filter"], f["value"]): f["shown"] for f in result["filters"]}
    assert by[("species", "dog")] == 2 and by[("species", "fox")] == 2, by
    assert by[("job", "walks")] == 4, by
    assert all(0 < n <= 4 for n in by.values()), by


def test_a_screenshot_of_the_page_is_not_blank(run, tmp_path):
    shot = tmp_path / "page.png"
    r = browse(run / "index.html", f"--screenshot={shot}", "--window-size=1200,900", (run / "index.html").as_uri())
    assert shot.is_file(), r.stderr[-2000:]
    w, h, px = png_pixels(shot)
    channels = len(px) // (w * h)
    colours = {px[i:i + 3] for i in range(0, len(px), channels * 7)}
    assert len(colours) > 20, f"{len(colours)} distinct colours: the page looks blank"


def test_a_missing_thumbnail_is_named_on_its_card(omg, run, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(run, copy)
    gif = next(copy.rglob("*.gif"))
    gif.unlink()
    r = common.run([str(omg), "report", str(copy)])
    assert r.returncode == 0, r.stderr
    html = (copy / "index.html").read_text()
    assert f"missing {gif.relative_to(copy).as_posix()}" in html
    result = selftest(copy / "index.html")
    assert result["images"] == 3 and result["broken"] == [], result


def test_report_refuses_a_manifest_from_a_newer_omg(omg, run, tmp_path):
    copy = tmp_path / "newer"
    shutil.copytree(run, copy)
    m = json.loads((copy / "manifest.json").read_text())
    m["omg_version"] = "99.0.0"
    (copy / "manifest.json").write_text(json.dumps(m))
    before = (copy / "index.html").read_bytes()
    r = common.run([str(omg), "report", str(copy)])
    assert r.returncode == 2 and "newer" in r.stderr, r.stderr
    assert (copy / "index.html").read_bytes() == before, "the page was touched"
