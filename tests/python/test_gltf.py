"""omg's .glb checked with the Khronos glTF validator and re-read by our own GLB parser."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

import common


def test_gltf_validator(case, record):
    node = shutil.which("node")
    assert node, "node not found on PATH (needed for tests/js/validate.js)"
    assert (common.REPO / "tests" / "js" / "node_modules" / "gltf-validator").is_dir(), \
        "tests/js/node_modules/gltf-validator missing: run scripts/setup-test-env.sh"
    p = common.run([node, common.JS_VALIDATE, case.glb], timeout=300)
    lines = [ln for ln in p.stdout.splitlines() if ln.strip()]
    assert len(lines) == 1, f"validate.js printed {len(lines)} lines (rc {p.returncode}):\n{p.stdout}\n{p.stderr}"
    rep = json.loads(lines[0])
    record(case.case.id, "gltf validator",
           f"{rep['errors']} errors, {rep['warnings']} warnings, {rep['infos']} infos, {rep['hints']} hints")
    bad = [m for m in rep["messages"] if m["severity"] in (0, 1)]
    for m in rep["messages"]:
        print(m)
    assert rep["errors"] == 0 and rep["warnings"] == 0, \
        f"{case.glb}: validator: {rep['errors']} errors, {rep['warnings']} warnings:\n" + \
        "\n".join(f"  {m['code']} {m.get('pointer')}: {m['message']}" for m in bad)
    assert p.returncode == 0, f"validate.js exited {p.returncode}: {p.stderr}"


@pytest.fixture(scope="module")
def glbs():
    return {}


def load(case, glbs) -> common.Glb:
    if case.case.id not in glbs:
        glbs[case.case.id] = common.Glb(case.glb)
    return glbs[case.case.id]


def skin_joints(g: common.Glb) -> list[int]:
    skins = g.json.get("skins", [])
    assert len(skins) == 1, f"expected exactly 1 skin, found {len(skins)}"
    return skins[0]["joints"]


def test_gltf_structure(case, glbs):
    g = load(case, glbs)
    ref = case.ref
    nodes = g.json["nodes"]
    joints = skin_joints(g)
    names = [nodes[j].get("name") for j in joints]
    assert names == ref.joints, f"skin joint node names {names} != reference {ref.joints}"
    # hierarchy of the joint nodes matches the reference parents
    par = g.parents()
    pos = {n: k for k, n in enumerate(joints)}
    got_par = []
    for j in joints:
        p = par[j]
        while p >= 0 and p not in pos:  # a non-joint node between joints attaches to the next joint up
            p = par[p]
        got_par.append(pos[p] if p >= 0 else -1)
    assert got_par == ref.parents, f"joint parents {got_par} != reference {ref.parents}"
    anims = g.json.get("animations", [])
    assert len(anims) == 1, f"expected exactly 1 animation, found {len(anims)}"
    for s in anims[0]["samplers"]:
        assert s.get("interpolation", "LINEAR") == "LINEAR", f"sampler interpolation {s.get('interpolation')}"
    meshes = g.json.get("meshes", [])
    if case.case.mesh:
        skinned = [n for n in nodes if "mesh" in n and "skin" in n]
        assert skinned, "default conversion should carry a skinned proxy mesh (node with mesh + skin)"
        for n in skinned:
            for prim in meshes[n["mesh"]]["primitives"]:
                assert {"JOINTS_0", "WEIGHTS_0"} <= set(prim["attributes"]), \
                    f"skinned mesh primitive lacks JOINTS_0/WEIGHTS_0: {sorted(prim['attributes'])}"
    else:
        assert not meshes, f"--no-mesh output has {len(meshes)} mesh(es)"


def test_gltf_inverse_bind_matrices(case, glbs, record):
    g = load(case, glbs)
    joints = skin_joints(g)
    skin = g.json["skins"][0]
    assert "inverseBindMatrices" in skin, "skin has no inverseBindMatrices"
    acc = g.json["accessors"][skin["inverseBindMatrices"]]
    assert acc["type"] == "MAT4" and acc["componentType"] == 5126, f"IBM accessor {acc}"
    ibm = g.accessor(skin["inverseBindMatrices"]).reshape(-1, 4, 4).transpose(0, 2, 1)  # column-major
    assert len(ibm) >= len(joints), f"{len(ibm)} inverse bind matrices for {len(joints)} joints"
    # rest world matrices from the node hierarchy (no animation)
    par = g.parents()
    world = {}
    for i in g.topo_order():
        loc = g.rest_local(i)
        world[i] = loc if par[i] < 0 else world[par[i]] @ loc
    err = 0.0
    worst = None
    for k, j in enumerate(joints):
        want = np.linalg.inv(world[j])
        e = float(np.max(np.abs(ibm[k] - want)))
        if e > err:
            err, worst = e, k
    record(case.case.id, "gltf IBM max err", f"{err:.3e}")
    assert err <= common.IBM_TOL, (f"inverse bind matrix of joint {case.ref.joints[worst]!r} differs from the inverse "
                                   f"of its rest world matrix by {err:.3e}:\n{ibm[worst]}\nvs\n"
                                   f"{np.linalg.inv(world[joints[worst]])}")


def evaluate_animation(g: common.Glb, ref):
    """World positions (frames, joints, 3) of the skin joints at the keyframe times of the animation."""
    anim = g.json["animations"][0]
    samplers = anim["samplers"]
    inputs = {}
    for s in samplers:
        if s["input"] not in inputs:
            acc = g.json["accessors"][s["input"]]
            assert acc["type"] == "SCALAR" and acc["componentType"] == 5126, f"input accessor {acc}"
            inputs[s["input"]] = (acc, g.accessor(s["input"])[:, 0])
    times = None
    want_t = np.arange(ref.frames, dtype=np.float64) / ref.fps
    for idx, (acc, t) in inputs.items():
        assert len(t) == ref.frames, f"input accessor {idx}: {len(t)} keys, expected {ref.frames} (one per frame)"
        tol = 1e-6 * want_t + 1e-7
        bad = np.nonzero(np.abs(t - want_t) > tol)[0]
        assert not len(bad), (f"input accessor {idx}: key {bad[0]} at t={t[bad[0]]!r}, expected {want_t[bad[0]]!r} "
                              f"(= {bad[0]}/{ref.fps:g}); {len(bad)} keys off")
        assert np.all(np.diff(t) > 0), f"input accessor {idx} not strictly increasing"
        assert "min" in acc and "max" in acc, f"input accessor {idx} lacks min/max"
        assert np.float32(acc["min"][0]) == np.float32(t[0]), f"input {idx}: min {acc['min']} != first time {t[0]}"
        assert np.float32(acc["max"][0]) == np.float32(t[-1]), f"input {idx}: max {acc['max']} != last time {t[-1]}"
        if times is None:
            times = t
    assert times is not None, "animation has no samplers"

    nodes = g.json["nodes"]
    n = len(nodes)
    F = len(times)
    T = np.empty((n, F, 3))
    R = np.empty((n, F, 4))
    S = np.empty((n, F, 3))
    for i in range(n):
        if "matrix" in nodes[i]:
            continue
        t, r, s = g.rest_trs(i)
        T[i], R[i], S[i] = t, r, s
    has_matrix = {i for i in range(n) if "matrix" in nodes[i]}
    seen = set()
    quat_err = 0.0
    for ch in anim["channels"]:
        tgt = ch["target"]
        node, path = tgt.get("node"), tgt["path"]
        if node is None or path == "weights":
            continue
        assert (node, path) not in seen, f"duplicate channel target node {node} {path}"
        seen.add((node, path))
        assert node not in has_matrix, f"animated node {node} uses matrix"
        s = samplers[ch["sampler"]]
        interp = s.get("interpolation", "LINEAR")
        t_in = inputs[s["input"]][1]
        out_acc = g.json["accessors"][s["output"]]
        vals = g.accessor(s["output"])
        if path == "rotation":
            assert out_acc["type"] == "VEC4", f"rotation output type {out_acc['type']}"
            norms = np.linalg.norm(vals, axis=1)
            # float quaternions must be unit length to 1e-6; normalised ints can only hit 1 to ~1 quantum
            tol = common.QUAT_NORM_TOL if out_acc["componentType"] == 5126 else \
                2.0 / {5120: 127, 5122: 32767}[out_acc["componentType"]]
            e = float(np.max(np.abs(norms - 1.0)))
            quat_err = max(quat_err, e)
            assert e <= tol, f"rotation output of node {node} ({nodes[node].get('name')}): max | |q|-1 | = {e:.3e}"
            R[node] = common.sample_channel(t_in, vals, interp, path, times)
        elif path == "translation":
            T[node] = common.sample_channel(t_in, vals, interp, path, times)
        elif path == "scale":
            S[node] = common.sample_channel(t_in, vals, interp, path, times)

    par = g.parents()
    world = {}
    for i in g.topo_order():
        loc = np.broadcast_to(g.rest_local(i), (F, 4, 4)) if i in has_matrix else common.trs_to_mat4(T[i], R[i], S[i])
        world[i] = loc if par[i] < 0 else world[par[i]] @ loc
    joints = g.json["skins"][0]["joints"]
    pos = np.stack([world[j][:, :3, 3] for j in joints], axis=1)
    return pos, quat_err


def test_gltf_world_positions(case, glbs, record):
    g = load(case, glbs)
    ref = case.ref
    names = [g.json["nodes"][j].get("name") for j in skin_joints(g)]
    assert sorted(names) == sorted(ref.joints), f"skin joint names {names} != reference {ref.joints}"
    got, quat_err = evaluate_animation(g, ref)
    perm = [names.index(j) for j in ref.joints]
    got = got[:, perm]
    err, idx = common.max_error(got, ref.positions)
    record(case.case.id, "gltf quat norm max err", f"{quat_err:.3e}")
    record(case.case.id, "gltf world pos max err", f"{err:.3e} m over {ref.frames} frames x {len(ref.joints)} joints")
    assert err <= common.POS_TOL_M, common.describe_error("glTF node TRS + animation", err, idx, ref.joints, got,
                                                          ref.positions)
