"""`omg preview` to MP4 through the real ffmpeg (issue 17), read back with ffprobe: the video has
one frame per step at the asked rate and size; without ffmpeg on PATH the error says so and
nothing is written."""
from __future__ import annotations

import json
import os
import shutil
import subprocess

import pytest

import common


@pytest.fixture(scope="module")
def bvh(omg, tmp_path_factory):
    root = tmp_path_factory.mktemp("previews")
    r = common.run([str(omg), "generate", "a dog trots forward", "--species", "dog", "--seconds", "2",
                    "--fps", "30", "--formats", "bvh", "-o", str(root), "--progress", "none"])
    assert r.returncode == 0, r.stderr
    return next(root.glob("*.bvh"))


def test_mp4_has_a_frame_per_step_at_the_asked_size(omg, bvh, tmp_path):
    if shutil.which("ffmpeg") is None or shutil.which("ffprobe") is None:
        pytest.fail("ffmpeg not found: scripts/setup-test-env.sh installs Debian's ffmpeg", pytrace=False)
    out = tmp_path / "trot.mp4"
    r = common.run([str(omg), "preview", str(bvh), "-o", str(out), "--fps", "15", "--size", "320x240"])
    assert r.returncode == 0, r.stderr
    probe = subprocess.run(["ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0", "-show_entries",
                            "stream=width,height,nb_read_frames,r_frame_rate,codec_name", "-of", "json", str(out)],
                           capture_output=True, text=True, check=True)
    s = json.loads(probe.stdout)["streams"][0]
    assert (s["width"], s["height"], s["codec_name"]) == (320, 240, "h264"), s
    assert s["r_frame_rate"] == "15/1" and int(s["nb_read_frames"]) == 30, s
    assert not list(tmp_path.glob("*.partial.mp4"))


def test_mp4_without_ffmpeg_is_a_clear_error(omg, bvh, tmp_path):
    out = tmp_path / "none.mp4"
    env = dict(os.environ, PATH=str(tmp_path))
    r = subprocess.run([str(omg), "preview", str(bvh), "-o", str(out)], capture_output=True, text=True, env=env)
    assert r.returncode == 2 and "ffmpeg" in r.stderr and "PATH" in r.stderr, r.stderr
    assert not out.exists()
