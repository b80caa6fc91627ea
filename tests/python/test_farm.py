"""Render farms for real: `omg farm openjd` run by the Open Job Description CLI (`openjd check`,
`openjd run`), and `omg farm slurm` submitted to a single-node Slurm cluster on localhost
(tests/farm/slurm-cluster.sh: munged, slurmctld and slurmd from Debian's slurm-wlm). Each farm
run's tree must equal a single-machine `omg batch` of the same job file byte for byte, also
after one shard is requeued mid-run, or cancelled and rerun. The Kubernetes example Jobs
(pipelines/kubernetes/) are checked against the API schema (kubernetes-validate) and their
command is run by omg as the pod would run it (no cluster here).

Skipped with a printed reason where openjd or Slurm is missing; under OMG_REQUIRE_FARM=1 (CI)
that is an error."""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

import common

REPO = common.REPO
FARM_TOML = REPO / "pipelines" / "farm.toml"
CLUSTER = REPO / "tests" / "farm" / "slurm-cluster.sh"
SHARDS = 4


def missing(what: str):
    msg = f"{what}; scripts/setup-test-env.sh installs it"
    if os.environ.get("OMG_REQUIRE_FARM") == "1":
        pytest.fail(msg + " (OMG_REQUIRE_FARM=1 makes this an error)", pytrace=False)
    print(f"\nSKIP: {msg}", file=sys.stderr)
    pytest.skip(msg)


def tree(root: Path) -> dict[str, bytes]:
    """Every file under root but the farm's own (its scripts, logs and shard manifests)."""
    out = {}
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root).as_posix()
        if p.is_file() and not rel.startswith("farm/") and not rel.startswith("manifest.shard-"):
            out[rel] = p.read_bytes()
    return out


def assert_same_tree(farm: Path, single: Path):
    a, b = tree(farm), tree(single)
    assert sorted(a) == sorted(b), (
        f"only in the farm run: {sorted(set(a) - set(b))[:5]}, "
        f"only in the single run: {sorted(set(b) - set(a))[:5]}")
    differ = [k for k in a if a[k] != b[k]]
    assert not differ, f"{len(differ)} files differ, e.g. {differ[:5]}"
    assert not (farm / ".omg").exists(), "a shard left its journal or lock behind"


@pytest.fixture(scope="module")
def job_files(tmp_path_factory) -> dict[str, Path]:
    """farm.toml and a copy that also makes previews (slower shards, and the Report step)."""
    d = tmp_path_factory.mktemp("jobs").resolve()
    plain = d / "farm.toml"
    shutil.copy(FARM_TOML, plain)
    previews = d / "farm-previews.toml"
    previews.write_text(FARM_TOML.read_text().replace("[defaults]\n", "[defaults]\npreviews = true\n", 1))
    return {"plain": plain, "previews": previews}


@pytest.fixture(scope="module")
def single(omg, job_files, tmp_path_factory) -> dict[str, Path]:
    """Each job file run on one machine, the tree the farm runs must reproduce."""
    d = tmp_path_factory.mktemp("single").resolve()
    outs = {}
    for name, jobs in job_files.items():
        out = d / name
        subprocess.run([str(omg), "batch", str(jobs), "--out", str(out), "--progress", "none"],
                       check=True, timeout=600)
        outs[name] = out
    return outs


def farm(omg, scheduler: str, jobs: Path, out: Path, *extra: str) -> Path:
    r = subprocess.run([str(omg), "farm", scheduler, str(jobs), "--shards", str(SHARDS),
                        "--out", str(out), *extra], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    return out / "farm" / scheduler


# --------------------------------------------------------------------------- Open Job Description

def openjd() -> Path:
    exe = Path(sys.executable).parent / "openjd"
    if not exe.is_file():
        missing(f"the Open Job Description CLI is not installed ({exe}; PyPI openjd-cli)")
    return exe


def test_openjd_template_passes_check_and_runs_to_the_single_machine_files(
        omg, job_files, single, tmp_path):
    exe = openjd()
    out = tmp_path / "out"
    folder = farm(omg, "openjd", job_files["previews"], out, "--cpus", "1")
    template = folder / "template.yaml"
    check = subprocess.run([str(exe), "check", str(template)], capture_output=True, text=True)
    assert check.returncode == 0, check.stdout + check.stderr
    assert "passes validation checks" in check.stdout
    r = subprocess.run([str(exe), "run", str(template), "-p", f"file://{folder / 'params.json'}",
                        "--step", "Report", "--run-dependencies"],
                       capture_output=True, text=True, timeout=900, cwd=tmp_path)
    log = r.stdout + r.stderr
    assert r.returncode == 0, log[-3000:]
    assert "Session ended successfully" in log, log[-3000:]
    for i in range(1, SHARDS + 1):
        assert (out / f"manifest.shard-{i}-of-{SHARDS}.json").is_file()
    assert (out / "index.html").is_file(), "the Report step wrote no dailies page"
    assert_same_tree(out, single["previews"])


# --------------------------------------------------------------------------- Slurm

@pytest.fixture(scope="module")
def slurm(tmp_path_factory):
    for tool in ("slurmctld", "slurmd", "munged", "sbatch", "scontrol"):
        if shutil.which(tool) is None and not Path(f"/usr/sbin/{tool}").exists():
            missing(f"Slurm is not installed ({tool} not found; Debian's slurm-wlm and munge)")
    if os.geteuid() != 0:
        missing("the Slurm test cluster needs root (slurmd starts jobs as their users)")
    d = tmp_path_factory.mktemp("slurm").resolve()
    r = subprocess.run(["bash", str(CLUSTER), "start", str(d)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, f"the test cluster did not start: {r.stdout}{r.stderr}"
    env = dict(os.environ, SLURM_CONF=str(d / "slurm.conf"))
    try:
        yield env
    finally:
        subprocess.run(["bash", str(CLUSTER), "stop", str(d)], timeout=60)


def scontrol(env, *args: str) -> str:
    r = subprocess.run(["scontrol", *args], env=env, capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    return r.stdout


def state(env, job: str) -> str:
    text = scontrol(env, "show", "job", job)
    return text.split("JobState=", 1)[1].split()[0]


def submit(env, folder: Path) -> tuple[str, str]:
    r = subprocess.run(["bash", str(folder / "submit.sh")], env=env, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    found = re.search(r"array job (\d+) .* merge as job (\d+)", r.stdout)
    assert found, r.stdout
    return found.group(1), found.group(2)


def wait_for(done, what: str, seconds: float = 600):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if done():
            return
        time.sleep(0.25)
    raise AssertionError(f"timed out after {seconds} s waiting for {what}")


def finished(env, merge: str) -> bool:
    s = state(env, merge)
    assert s in ("PENDING", "RUNNING", "COMPLETING", "COMPLETED"), f"the merge job is {s}"
    return s == "COMPLETED"


def test_slurm_array_and_merge_give_the_single_machine_files(omg, job_files, single, slurm,
                                                             tmp_path):
    out = tmp_path / "out"
    folder = farm(omg, "slurm", job_files["plain"], out, "--cpus", "1")
    array, merge = submit(slurm, folder)
    wait_for(lambda: finished(slurm, merge), "the merge step")
    for i in range(1, SHARDS + 1):
        assert state(slurm, f"{array}_{i}") == "COMPLETED"
        log = (folder / "logs" / f"shard-{i}-of-{SHARDS}.log").read_text()
        assert f"shard {i}/{SHARDS} from Slurm (SLURM_ARRAY_TASK_ID={i}" in log, log
    merged = json.loads((out / "manifest.json").read_text())
    assert merged["tasks_total"] == len(merged["tasks"]) == 200
    assert_same_tree(out, single["plain"])


def start_then_kill_shard_2(slurm, omg, job_files, tmp_path):
    """Submits the previews job file and waits until shard 2 is mid-run: some tasks done."""
    out = tmp_path / "out"
    folder = farm(omg, "slurm", job_files["previews"], out, "--cpus", "1")
    array, merge = submit(slurm, folder)
    journal = out / ".omg" / f"journal-2-of-{SHARDS}.jsonl"
    wait_for(lambda: journal.is_file() and len(journal.read_text().splitlines()) >= 3,
             "shard 2 to finish a few tasks")
    return out, folder, array, merge, journal


def test_a_shard_requeued_mid_run_resumes_and_the_merge_still_runs(omg, job_files, single, slurm,
                                                                   tmp_path):
    out, folder, array, merge, journal = start_then_kill_shard_2(slurm, omg, job_files, tmp_path)
    victim = f"{array}_2"
    # Slurm kills the running task and queues it again (as after a node failure).
    scontrol(slurm, "requeue", victim)
    # Slurm holds a requeued job back for a while; start it now.
    scontrol(slurm, "update", f"JobId={victim}", "StartTime=now")
    wait_for(lambda: finished(slurm, merge), "the merge step after the requeue")
    log = (folder / "logs" / f"shard-2-of-{SHARDS}.log").read_text()
    assert "DUE TO JOB REQUEUE" in log and "start 2" in log, log
    assert_same_tree(out, single["previews"])


def test_a_cancelled_shard_rerun_resumes_to_the_same_files(omg, job_files, single, slurm,
                                                           tmp_path):
    out, folder, array, merge, journal = start_then_kill_shard_2(slurm, omg, job_files, tmp_path)
    victim = f"{array}_2"
    subprocess.run(["scancel", victim], env=slurm, check=True, timeout=30)
    wait_for(lambda: state(slurm, victim) == "CANCELLED", "the cancel")
    done_before = len(journal.read_text().splitlines())
    assert done_before < 50, "shard 2 had finished before it was cancelled"
    # The merge depended on every shard succeeding: Slurm cancels it once the array ends.
    wait_for(lambda: state(slurm, merge) == "CANCELLED", "the first merge to be cancelled")
    assert not (out / "manifest.json").exists()
    r = subprocess.run(["bash", str(folder / "rerun.sh"), "2"], env=slurm, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    rerun_merge = re.search(r"merge as job (\d+)", r.stdout).group(1)
    wait_for(lambda: finished(slurm, rerun_merge), "the rerun's merge")
    log = (folder / "logs" / f"shard-2-of-{SHARDS}.log").read_text()
    assert "CANCELLED" in log and log.count(f"shard 2/{SHARDS} from Slurm") == 2, log
    assert_same_tree(out, single["previews"])
    bad = subprocess.run(["bash", str(folder / "rerun.sh"), "5"], env=slurm, capture_output=True,
                         text=True, timeout=60)
    assert bad.returncode == 2 and "expected a number from 1 to 4" in bad.stderr, bad.stderr


# --------------------------------------------------------------------------- Kubernetes

KUBE = REPO / "pipelines" / "kubernetes"


def test_kubernetes_example_jobs_validate_and_their_command_runs(omg, tmp_path):
    import yaml
    exe = Path(sys.executable).parent / "kubernetes-validate"
    if not exe.is_file():
        missing(f"kubernetes-validate is not installed ({exe})")
    files = [KUBE / "shards-job.yaml", KUBE / "merge-job.yaml"]
    r = subprocess.run([str(exe), "--strict", *map(str, files)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    shards = yaml.safe_load(files[0].read_text())
    merge = yaml.safe_load(files[1].read_text())
    spec = shards["spec"]
    assert spec["completionMode"] == "Indexed"
    pod = spec["template"]["spec"]["containers"][0]
    env = {e["name"]: e["value"] for e in pod["env"]}
    n = spec["completions"]
    assert env["OMG_SHARD_COUNT"] == str(n), "OMG_SHARD_COUNT must equal completions"
    merge_command = merge["spec"]["template"]["spec"]["containers"][0]["command"]
    assert [a for a in merge_command if "manifest.shard-" in a] == [
        f"/work/out/manifest.shard-{i}-of-{n}.json" for i in range(1, n + 1)]
    # The pod's command as omg runs it, its /work paths mapped to here, for the second pod.
    text_model = Path(os.environ.get("OMG_TEXT_MODEL",
                                     Path.home() / ".local/share/omg/text-model"))
    mapped = {"/work/farm.toml": str(FARM_TOML), "/work/out": str(tmp_path / "out"),
              "/work/text-model": str(text_model)}
    command = [mapped.get(a, a) for a in pod["command"]]
    assert command[0] == "omg", command
    assert all(a in mapped for a in pod["command"] if a.startswith("/work")), pod["command"]
    run_env = {k: v for k, v in os.environ.items()
               if not k.startswith(("SLURM_", "SGE_", "OMG_SHARD"))}
    run_env.update(env, JOB_COMPLETION_INDEX="1")
    r = subprocess.run([str(omg), *command[1:], "--dry-run"], env=run_env, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert f"omg: shard 2/{n} from Kubernetes (JOB_COMPLETION_INDEX=1, OMG_SHARD_COUNT={n})" \
        in r.stderr, r.stderr
    assert f"(shard 2/{n} of 200)" in r.stdout, r.stdout[:300]
