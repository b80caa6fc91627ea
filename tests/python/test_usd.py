"""omg's .usda (UsdSkel) read back with the real USD library (usd-core, pxr)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdSkel, UsdValidation

import common


def open_skel(path):
    stage = Usd.Stage.Open(str(path))
    assert stage, f"pxr could not open {path}"
    root = stage.GetDefaultPrim()
    assert root and root.IsValid(), f"{path}: no defaultPrim"
    assert root.IsA(UsdSkel.Root), f"{path}: defaultPrim {root.GetPath()} is {root.GetTypeName()}, not SkelRoot"
    skels = [p for p in Usd.PrimRange(root) if p.IsA(UsdSkel.Skeleton)]
    assert len(skels) == 1, f"{path}: expected 1 Skeleton under {root.GetPath()}, found {[str(p.GetPath()) for p in skels]}"
    cache = UsdSkel.Cache()
    cache.Populate(UsdSkel.Root(root), Usd.TraverseInstanceProxies())
    sq = cache.GetSkelQuery(UsdSkel.Skeleton(skels[0]))
    assert sq, f"{path}: invalid SkeletonQuery for {skels[0].GetPath()}"
    return stage, skels[0], sq


def test_usd_validation(case, record):
    stage = Usd.Stage.Open(str(case.usda))
    assert stage, f"pxr could not open {case.usda}"
    ctx = UsdValidation.ValidationContext(UsdValidation.ValidationRegistry().GetOrLoadAllValidators())
    issues = ctx.Validate(stage)
    lines = [f"{e.GetType().displayName}: {e.GetIdentifier()}: {e.GetMessage()}" for e in issues]
    errors = [e for e in issues if e.GetType() == UsdValidation.ValidationErrorType.Error]
    record(case.case.id, "usd validation", f"{len(errors)} errors, {len(issues) - len(errors)} other issues")
    for line in lines:
        print(line)
    assert not errors, f"{case.usda}: UsdValidation reported {len(errors)} error(s):\n" + "\n".join(lines)


def test_usd_stage_metadata(case):
    stage = Usd.Stage.Open(str(case.usda))
    ref = case.ref
    for key in ("upAxis", "metersPerUnit", "timeCodesPerSecond", "framesPerSecond", "startTimeCode",
                "endTimeCode", "defaultPrim"):
        assert stage.HasAuthoredMetadata(key), f"{case.usda}: stage metadata {key} not authored"
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y, f"upAxis {UsdGeom.GetStageUpAxis(stage)}"
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0, f"metersPerUnit {UsdGeom.GetStageMetersPerUnit(stage)}"
    tcps, fps = stage.GetTimeCodesPerSecond(), stage.GetFramesPerSecond()
    assert math.isclose(tcps, ref.fps, rel_tol=1e-9), f"timeCodesPerSecond {tcps} != reference fps {ref.fps}"
    assert math.isclose(fps, ref.fps, rel_tol=1e-9), f"framesPerSecond {fps} != reference fps {ref.fps}"
    assert stage.GetStartTimeCode() == 1.0, f"startTimeCode {stage.GetStartTimeCode()} != 1"
    assert stage.GetEndTimeCode() == float(ref.frames), f"endTimeCode {stage.GetEndTimeCode()} != frames {ref.frames}"


def test_usd_skeleton_and_animation(case):
    stage, skel_prim, sq = open_skel(case.usda)
    ref = case.ref
    nj = len(ref.joints)
    assert skel_prim.HasAPI(UsdSkel.BindingAPI), f"{skel_prim.GetPath()} lacks SkelBindingAPI"

    topo = sq.GetTopology()
    ok, why = topo.Validate()
    assert ok, f"joint topology invalid: {why}"
    order = [str(t) for t in sq.GetJointOrder()]
    names = [t.split("/")[-1] for t in order]
    assert names == ref.joints, f"joint names (last path component) {names} != reference {ref.joints}"
    assert list(topo.GetParentIndices()) == ref.parents, \
        f"joint parents {list(topo.GetParentIndices())} != reference {ref.parents}"

    aq = sq.GetAnimQuery()
    assert aq, f"{skel_prim.GetPath()}: no animation bound (skel:animationSource)"
    anim = UsdSkel.Animation(aq.GetPrim())
    assert anim, f"{aq.GetPrim().GetPath()} is not a SkelAnimation"
    anim_joints = [str(t) for t in anim.GetJointsAttr().Get()]
    assert len(anim_joints) == nj, f"SkelAnimation.joints has {len(anim_joints)} entries, expected {nj}"
    assert sorted(anim_joints) == sorted(order), "SkelAnimation.joints differ from Skeleton.joints"

    want_times = [float(i + 1) for i in range(ref.frames)]
    for attr in (anim.GetTranslationsAttr(), anim.GetRotationsAttr(), anim.GetScalesAttr()):
        name = attr.GetName()
        assert attr.HasAuthoredValue(), f"{name} not authored (pxr would silently fall back to the rest pose)"
        times = attr.GetTimeSamples()
        assert len(times) == ref.frames, f"{name}: {len(times)} time samples, expected {ref.frames}"
        assert list(times) == want_times, f"{name}: time samples {times[:3]}...{times[-3:]} != 1..{ref.frames}"
        for t in times:
            v = attr.Get(t)
            assert v is not None and len(v) == nj, f"{name} at time {t}: length {None if v is None else len(v)} != {nj}"
        arr = np.array(attr.Get(want_times[0]), dtype=np.float64)
        assert np.isfinite(arr).all(), f"{name} at time 1 has non-finite values"

    # the animation must actually evaluate (a broken one returns [] and pxr shows the rest pose)
    for t in (want_times[0], want_times[-1]):
        loc = aq.ComputeJointLocalTransforms(t)
        assert len(loc) == nj, f"AnimQuery.ComputeJointLocalTransforms({t}) returned {len(loc)} transforms"


def test_usd_world_positions(case, record):
    stage, _, sq = open_skel(case.usda)
    ref = case.ref
    names = [str(t).split("/")[-1] for t in sq.GetJointOrder()]
    assert sorted(names) == sorted(ref.joints), f"joint names {names} != reference {ref.joints}"
    perm = [names.index(j) for j in ref.joints]
    xc = UsdGeom.XformCache()
    got = np.empty_like(ref.positions)
    for i in range(ref.frames):
        xc.SetTime(float(i + 1))
        mats = np.array(sq.ComputeJointWorldTransforms(xc), dtype=np.float64)
        assert mats.shape == (len(names), 4, 4), f"frame {i}: ComputeJointWorldTransforms gave shape {mats.shape}"
        got[i] = mats[perm, 3, :3]  # row-vector matrices: translation in the last row
    err, idx = common.max_error(got, ref.positions)
    record(case.case.id, "usd world pos max err", f"{err:.3e} m over {ref.frames} frames x {len(ref.joints)} joints")
    assert err <= common.POS_TOL_M, common.describe_error("USD ComputeJointWorldTransforms", err, idx, ref.joints,
                                                          got, ref.positions)


def test_usd_proxy_mesh(case, record):
    """Default: a skinned proxy Mesh bound to the Skeleton; --no-mesh: no Mesh at all."""
    stage, skel_prim, sq = open_skel(case.usda)
    root = stage.GetDefaultPrim()
    meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    if not case.case.mesh:
        assert not meshes, f"--no-mesh output has Mesh prims {[str(p.GetPath()) for p in meshes]}"
        return
    assert meshes, "default conversion should carry a skinned proxy Mesh"
    cache = UsdSkel.Cache()
    cache.Populate(UsdSkel.Root(root), Usd.TraverseInstanceProxies())
    binding = cache.ComputeSkelBinding(UsdSkel.Root(root), UsdSkel.Skeleton(skel_prim), Usd.TraverseInstanceProxies())
    targets = {str(t.GetPrim().GetPath()): t for t in binding.GetSkinningTargets()}
    nj = len(case.ref.joints)
    for m in meshes:
        path = str(m.GetPath())
        assert m.HasAPI(UsdSkel.BindingAPI), f"{path} lacks SkelBindingAPI"
        assert path in targets, f"{path} is not a skinning target of {skel_prim.GetPath()}"
        skq = targets[path]
        assert skq.HasJointInfluences(), f"{path}: no joint influences"
        n_inf = skq.GetNumInfluencesPerComponent()
        npts = len(UsdGeom.Mesh(m).GetPointsAttr().Get())
        idx = np.array(skq.GetJointIndicesPrimvar().Get(), dtype=np.int64)
        w = np.array(skq.GetJointWeightsPrimvar().Get(), dtype=np.float64)
        if skq.GetInterpolation() == UsdGeom.Tokens.vertex:
            assert len(idx) == len(w) == npts * n_inf, \
                f"{path}: {len(idx)} indices / {len(w)} weights for {npts} points x {n_inf} influences"
        assert idx.min() >= 0 and idx.max() < nj, f"{path}: joint indices outside [0, {nj})"
        sums = w.reshape(-1, n_inf).sum(axis=1)
        assert np.allclose(sums, 1.0, atol=1e-5), f"{path}: joint weights sum to {sums.min()}..{sums.max()}"
    record(case.case.id, "usd proxy meshes", f"{len(meshes)} skinned mesh(es)")
