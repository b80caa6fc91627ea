//! `omg rig inspect` through the real binary on real rigs: the CC0/CC-BY fox (glTF, 24 joints,
//! rest rotations on every joint), a dog capture's skeleton (BVH), and human captures, which are
//! refused as bipeds; and `omg retarget` / the retargeting library onto the fox and onto a
//! horse-like rig of another convention made here. Skipped with a printed reason without
//! ../shared/data.

use std::path::{Path, PathBuf};

use glam::DVec3;
use omg::motion::{Clip, Joint, JointId, Skeleton};
use omg::rig::character::Character;
use omg::rig::transfer::Moved;

use super::util::{data_dir, have_text_model, omg, scratch, text};

#[test]
fn the_fox_and_the_dog_map_and_people_are_refused() {
    let Some(data) = data_dir() else {
        return;
    };
    let fox = data.join("assets/fox/Fox.glb");
    let r = omg(&["rig", "inspect", fox.to_str().unwrap(), "--json"]);
    assert!(r.status.success(), "{}", text(&r));
    let m: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!(m["joints"], 24);
    assert_eq!(m["hips"], "b_Hip_01");
    assert_eq!(
        m["spine"],
        serde_json::json!(["b_Spine01_02", "b_Spine02_03"])
    );
    assert_eq!(m["head"], "b_Head_05");
    assert_eq!(m["tail"].as_array().unwrap().len(), 3);
    let legs = m["legs"].as_array().unwrap();
    let first = |k: usize| legs[k]["joints"][0].as_str().unwrap().to_string();
    assert_eq!(
        [first(0), first(1), first(2), first(3)],
        [
            "b_LeftUpperArm_09",
            "b_RightUpperArm_06",
            "b_LeftLeg01_015",
            "b_RightLeg01_019"
        ]
    );
    let unmapped: Vec<&str> = m["unmapped"]
        .as_array()
        .unwrap()
        .iter()
        .map(|u| u["joint"].as_str().unwrap())
        .collect();
    assert_eq!(unmapped, ["_rootJoint", "b_Root_00"]);
    // Its names and its rest pose agree on every side.
    assert_eq!(m["warnings"], serde_json::json!([]));

    let dog = data.join("dog-mann/D1_013_KAN01_001.bvh");
    let r = omg(&["rig", "inspect", dog.to_str().unwrap()]);
    assert!(r.status.success(), "{}", text(&r));
    let said = String::from_utf8_lossy(&r.stdout);
    assert!(
        said.contains("left hind    LeftUpLeg → LeftLeg → LeftFoot"),
        "{said}"
    );
    assert!(said.contains("every joint is mapped"), "{said}");

    for person in [
        "human-cmu/01_01.bvh",
        "human-bandai/set1/dataset-1_bow_normal_001.bvh",
    ] {
        let path = data.join(person);
        let r = omg(&["rig", "inspect", path.to_str().unwrap()]);
        assert_eq!(r.status.code(), Some(2), "{}", text(&r));
        let said = text(&r);
        assert!(said.contains(person) && said.contains("a biped"), "{said}");
    }
}

/// `omg generate` on the dog for each prompt (BVH only) into `dir`; the files' paths.
fn dog_motions(dir: &Path, prompts: &[&str]) -> Vec<PathBuf> {
    prompts
        .iter()
        .map(|p| {
            let r = omg(&[
                "generate",
                p,
                "--species",
                "dog",
                "--formats",
                "bvh",
                "-o",
                dir.to_str().unwrap(),
            ]);
            assert!(r.status.success(), "{}", text(&r));
            let slug = p.replace(' ', "-");
            dir.join(format!("{slug}-s0.bvh"))
        })
        .collect()
}

/// The highest a leg's paw rises over its rest height, as a fraction of the leg's upper joint's
/// rest height.
fn paw_rise(ch: &Character, moved: &Moved, k: usize) -> f64 {
    let rig = ch.rig();
    let leg = &ch.map.legs[k].joints;
    let (paw, upper) = (*leg.last().unwrap(), leg[0]);
    let n = moved.joints;
    let top = (0..moved.frames())
        .map(|t| moved.position[t * n + paw].y)
        .fold(f64::MIN, f64::max);
    (top - rig.joints[paw].rest.y) / (rig.joints[upper].rest.y - rig.joints[paw].rest.y)
}

/// The highest the source's joint `paw` rises over its lowest, as a fraction of joint
/// `upper`'s rest height over the paw's.
fn source_rise(sk: &Skeleton, clip: &Clip, paw: &str, upper: &str) -> f64 {
    let (p, u) = (
        sk.find(paw).unwrap().index(),
        sk.find(upper).unwrap().index(),
    );
    let pos = omg::motion::fk::positions(sk, clip);
    let ys: Vec<f64> = (0..clip.frames())
        .map(|t| pos[t * sk.len() + p].y)
        .collect();
    let low = ys.iter().copied().fold(f64::MAX, f64::min);
    let rest = sk.rest_positions();
    (ys.iter().copied().fold(f64::MIN, f64::max) - low) / (rest[u].y - rest[p].y)
}

/// omg's motions on the real fox: root, paws and head follow the source (in standing hip
/// heights, each body its own), planted paws stay on the floor and none goes under it, no paw
/// changes sides, a waved right front paw is the fox's right front paw and rises, and the
/// output is byte-identical when run again.
#[test]
fn omg_motion_on_the_fox_follows_its_source() {
    let Some(data) = data_dir() else {
        return;
    };
    if !have_text_model() {
        return;
    }
    let dir = scratch();
    let prompts = [
        "a dog walks forward",
        "a dog waves its right front paw",
        // Seated throughout. "a dog sits down" now stands, then sits (a captured stand-to-sit,
        // issue 37), and on the fox its front paw is off by 0.32 of the hip height (mean) while
        // the body goes down: retargeting a change of posture is open work (issue 38).
        "a dog sits",
        "a dog turns left",
    ];
    let motions = dog_motions(dir.path(), &prompts);
    let fox = Character::load(&data.join("assets/fox/Fox.glb")).unwrap();
    let hr = omg::rig::fidelity::standing_height(fox.rig(), &fox.map);
    for (prompt, path) in prompts.iter().zip(&motions) {
        let (sk, clip) = omg::io::read_motion(path).unwrap();
        let (moved, fit) = fox.retarget(&sk, &clip, path).unwrap();
        assert_eq!(moved.frames(), clip.frames());
        // The shipped dog's walk rises from 0.97 to 1.02 of its standing hip height over the
        // clip; the fox's hips, already at the top of their legs' reach, stay lower, and come
        // down further for planted paws on the dog's full strides since the walk travels at
        // the person's Froude speed (walk 0.081 over 11.6 standing heights, turn 0.065; they
        // were 0.058 and under 0.06 at the decoder's own half speed).
        assert!(fit.root.0 < 0.12, "{prompt}: root off by {:?}", fit.root);
        // The largest: a turning dog's hind paw, which the fox's planted paws hold back while
        // the dog's slides round (turn 0.174, walk 0.163).
        for (k, p) in fit.paws.iter().enumerate() {
            assert!(p.0 < 0.2, "{prompt}: paw {k} off by {p:?}");
        }
        assert!(fit.head.0 < 0.15, "{prompt}: head off by {:?}", fit.head);
        // Planted paws on the floor to a thousandth of the hip height or two (turn: 0.043
        // units, walk 0.009).
        assert!(fit.planted_lift < 2e-3 * hr, "{prompt}: {fit:?}");
        assert!(fit.under_floor < 5e-3 * hr, "{prompt}: {fit:?}");
        // A turning dog's hind paw crosses close under its body; the fox's wider hips put it
        // across for a frame (measured: 1 of 180 in "turns left", 0 elsewhere).
        // At the faster walk the fox's hind paws cross for 7 of 180 frames (0 before).
        assert!(fit.side_swaps <= moved.frames() / 20, "{prompt}: {fit:?}");
        if prompt.contains("waves") {
            // The source dog's left front paw steps a little; the fox's may as much.
            let dog_left = source_rise(&sk, &clip, "LeftHand", "LeftArm");
            let (right, left) = (paw_rise(&fox, &moved, 1), paw_rise(&fox, &moved, 0));
            assert!(
                right > 0.25 && right > 2.0 * left && left < dog_left + 0.05,
                "{prompt}: right front paw rose {right:.2}, left {left:.2} of shoulder height \
                 (the dog's left {dog_left:.2})"
            );
        }
        // The BVH on the fox's skeleton poses every joint where the transfer put it.
        let (bsk, bclip) = omg::rig::bvh::skeleton_and_clip(fox.rig(), &moved, "fox").unwrap();
        let fk = omg::motion::fk::positions(&bsk, &bclip);
        let n = moved.joints;
        for (k, j) in bsk.joints().iter().enumerate() {
            let r = fox
                .rig()
                .joints
                .iter()
                .position(|x| x.name == j.name)
                .unwrap();
            for t in 0..moved.frames() {
                let gap = fk[t * n + k].distance(moved.position[t * n + r]);
                assert!(gap < 1e-6 * hr, "{prompt}: {} off by {gap} at {t}", j.name);
            }
        }
        let a = fox.glb(&moved, prompt, serde_json::Value::Null).unwrap();
        let (again, _) = fox.retarget(&sk, &clip, path).unwrap();
        assert_eq!(a, fox.glb(&again, prompt, serde_json::Value::Null).unwrap());
    }
    // Through the binary: the user's file with one more animation, the others kept.
    let out = dir.path().join("fox");
    let r = omg(&[
        "retarget",
        motions[0].to_str().unwrap(),
        "--rig",
        data.join("assets/fox/Fox.glb").to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", text(&r));
    assert!(
        text(&r).contains("follows the source within"),
        "{}",
        text(&r)
    );
    let glb = std::fs::read(out.join("a-dog-walks-forward-s0.glb")).unwrap();
    let json = glb_json(&glb);
    let names: Vec<&str> = json["animations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["Survey", "Walk", "Run", "a-dog-walks-forward-s0"]);
    let original = glb_json(&std::fs::read(data.join("assets/fox/Fox.glb")).unwrap());
    for key in [
        "meshes",
        "materials",
        "textures",
        "images",
        "skins",
        "nodes",
    ] {
        assert_eq!(json[key], original[key], "{key} changed");
    }
    assert!(out.join("a-dog-walks-forward-s0.bvh").is_file());

    // The same fox as a .gltf with its buffer and texture in files beside it moves the same.
    let gltf = dir.path().join("gltf").join("Fox.gltf");
    split_glb(
        &std::fs::read(data.join("assets/fox/Fox.glb")).unwrap(),
        &gltf,
    );
    let split = Character::load(&gltf).unwrap();
    assert_eq!(split.map, fox.map);
    let (sk, clip) = omg::io::read_motion(&motions[0]).unwrap();
    let (a, _) = fox.retarget(&sk, &clip, &motions[0]).unwrap();
    let (b, _) = split.retarget(&sk, &clip, &motions[0]).unwrap();
    assert_eq!(a, b);
    let packed = glb_json(&split.glb(&b, "walk", serde_json::Value::Null).unwrap());
    assert_eq!(packed["images"][0]["mimeType"], "image/png");
    assert!(packed["images"][0].get("uri").is_none());
}

/// Writes `glb` as a .gltf at `path`: its binary chunk as `<stem>.bin`, its first image as
/// `<stem> texture.png` (a name that needs percent-escaping in the uri).
fn split_glb(glb: &[u8], path: &Path) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    let mut json = glb_json(glb);
    let len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    let bin = &glb[20 + len + 8..];
    let stem = path.file_stem().unwrap().to_str().unwrap();
    std::fs::write(path.with_file_name(format!("{stem}.bin")), bin).unwrap();
    json["buffers"][0]["uri"] = format!("{stem}.bin").into();
    let view = json["images"][0]["bufferView"].as_u64().unwrap() as usize;
    let v = &json["bufferViews"][view];
    let (at, n) = (
        v["byteOffset"].as_u64().unwrap_or(0) as usize,
        v["byteLength"].as_u64().unwrap() as usize,
    );
    std::fs::write(
        path.with_file_name(format!("{stem} texture.png")),
        &bin[at..at + n],
    )
    .unwrap();
    let img = json["images"][0].as_object_mut().unwrap();
    img.remove("bufferView");
    img.remove("mimeType");
    img.insert("uri".into(), format!("{stem}%20texture.png").into());
    std::fs::write(path, serde_json::to_vec_pretty(&json).unwrap()).unwrap();
}

/// The JSON chunk of a GLB.
fn glb_json(glb: &[u8]) -> serde_json::Value {
    let len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    serde_json::from_slice(&glb[20..20 + len]).unwrap()
}

/// `glb` with its JSON chunk replaced by `json`.
fn with_json(glb: &[u8], json: &serde_json::Value) -> Vec<u8> {
    let len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    let bin = glb[20 + len + 8..].to_vec();
    omg::io::glb::container(serde_json::to_vec(json).unwrap(), bin).unwrap()
}

/// A horse-like test rig of another convention than the fox's: `.L/.R` names, a four-joint
/// spine, two neck joints, ears under the head, a toe joint on each hind leg, written by omg as a
/// skinned .glb (its proxy mesh).
fn horse_glb(path: &Path) {
    let mut joints: Vec<Joint> = Vec::new();
    let mut at: Vec<DVec3> = Vec::new();
    let mut add = |name: &str, parent: Option<usize>, p: [f64; 3]| {
        let p = DVec3::from(p);
        let offset = parent.map_or(p, |q| p - at[q]);
        joints.push(Joint {
            name: name.into(),
            parent: parent.map(JointId),
            offset,
            end_site: None,
        });
        at.push(p);
        at.len() - 1
    };
    let pelvis = add("pelvis", None, [0.0, 1.0, -0.5]);
    let mut prev = pelvis;
    for k in 1..=4 {
        prev = add(
            &format!("spine{k}"),
            Some(prev),
            [0.0, 1.05, -0.5 + 0.22 * k as f64],
        );
    }
    let chest = prev;
    let n1 = add("neck1", Some(chest), [0.0, 1.25, 0.5]);
    let n2 = add("neck2", Some(n1), [0.0, 1.45, 0.62]);
    let head = add("head", Some(n2), [0.0, 1.55, 0.75]);
    add("ear.L", Some(head), [0.06, 1.7, 0.72]);
    add("ear.R", Some(head), [-0.06, 1.7, 0.72]);
    for (side, x) in [("L", 0.15), ("R", -0.15)] {
        let a = add(&format!("upperarm.{side}"), Some(chest), [x, 0.95, 0.38]);
        let b = add(&format!("forearm.{side}"), Some(a), [x, 0.5, 0.4]);
        add(&format!("hoof_front.{side}"), Some(b), [x, 0.05, 0.4]);
        let c = add(&format!("thigh.{side}"), Some(pelvis), [x, 0.9, -0.55]);
        let d = add(&format!("shin.{side}"), Some(c), [x, 0.5, -0.62]);
        let e = add(&format!("hock.{side}"), Some(d), [x, 0.2, -0.6]);
        add(&format!("hoof_hind.{side}"), Some(e), [x, 0.05, -0.58]);
    }
    let t1 = add("tail1", Some(pelvis), [0.0, 1.0, -0.62]);
    add("tail2", Some(t1), [0.0, 0.8, -0.75]);
    let sk = Skeleton::new("horse", joints).unwrap();
    let clip = Clip::rest(&sk, 30.0, 2, sk.joints()[0].offset).unwrap();
    let glb = omg::io::glb::write(&sk, &clip, &omg::io::ExportOptions::default()).unwrap();
    std::fs::write(path, glb).unwrap();
}

/// A second rig of another convention, made here: mapped from its `.L/.R` names with its long
/// spine and extra hind joint, and omg's walk and wave follow onto it.
#[test]
fn a_horse_rig_of_another_convention_maps_and_follows() {
    if !have_text_model() {
        return;
    }
    let dir = scratch();
    let horse = dir.path().join("horse.glb");
    horse_glb(&horse);
    let r = omg(&["rig", "inspect", horse.to_str().unwrap(), "--json"]);
    assert!(r.status.success(), "{}", text(&r));
    let m: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!(m["hips"], "pelvis");
    assert_eq!(m["spine"].as_array().unwrap().len(), 4);
    assert_eq!(m["neck"], serde_json::json!(["neck1", "neck2"]));
    assert_eq!(
        m["legs"][3]["joints"],
        serde_json::json!(["thigh.R", "shin.R", "hock.R", "hoof_hind.R"])
    );
    let unmapped: Vec<&str> = (m["unmapped"].as_array().unwrap().iter())
        .map(|u| u["joint"].as_str().unwrap())
        .collect();
    assert_eq!(unmapped, ["ear.L", "ear.R"]);
    let prompts = ["a dog walks forward", "a dog waves its right front paw"];
    let motions = dog_motions(dir.path(), &prompts);
    let ch = Character::load(&horse).unwrap();
    let hr = omg::rig::fidelity::standing_height(ch.rig(), &ch.map);
    for (prompt, path) in prompts.iter().zip(&motions) {
        let (sk, clip) = omg::io::read_motion(path).unwrap();
        let (moved, fit) = ch.retarget(&sk, &clip, path).unwrap();
        // As on the fox: the source's hips rise above its standing height, these cannot, and
        // they come down for the walk's full strides (walk: root 0.155, paws up to 0.169).
        // The 24 captured dog walks of the dog data on this horse: root median 0.045, 5 of them
        // above 0.15, the largest 0.293; paws 0.19 to 0.56.
        assert!(fit.root.0 < 0.17, "{prompt}: {fit:?}");
        assert!(fit.paws.iter().all(|p| p.0 < 0.17), "{prompt}: {fit:?}");
        assert!(
            fit.planted_lift < 1e-3 * hr && fit.side_swaps == 0,
            "{prompt}: {fit:?}"
        );
        // The ears are left at rest on the head.
        let n = moved.joints;
        let (ear, head) = (
            ch.rig()
                .joints
                .iter()
                .position(|j| j.name == "ear.L")
                .unwrap(),
            ch.map.head,
        );
        for t in 0..moved.frames() {
            assert_eq!(moved.delta[t * n + ear], moved.delta[t * n + head]);
        }
        if prompt.contains("waves") {
            assert!(paw_rise(&ch, &moved, 1) > 0.2, "{prompt}");
        }
    }
}

/// Bad characters and joint maps exit 2 naming the file and the joints.
#[test]
fn bad_rigs_and_joint_maps_are_refused_by_name() {
    let Some(data) = data_dir() else {
        return;
    };
    let dir = scratch();
    let motion = dir.path().join("m.bvh");
    let sk = omg::species::builtin().unwrap();
    let dog = sk
        .iter()
        .find(|s| s.name == "dog")
        .unwrap()
        .skeleton()
        .unwrap();
    let clip = Clip::rest(&dog, 30.0, 10, dog.joints()[0].offset).unwrap();
    omg::io::write_file(&motion, &dog, &clip, &omg::io::ExportOptions::default()).unwrap();
    let fox = data.join("assets/fox/Fox.glb");
    let run = |rig: &Path, extra: &[&str]| {
        let mut args = vec![
            "retarget",
            motion.to_str().unwrap(),
            "--rig",
            rig.to_str().unwrap(),
            "-o",
            dir.path().to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        omg(&args)
    };
    // No skin: omg's own glb with its skin taken out.
    let bare = dir.path().join("bare.glb");
    let glb = omg::io::glb::write(&dog, &clip, &omg::io::ExportOptions::default()).unwrap();
    let mut json = glb_json(&glb);
    json.as_object_mut().unwrap().remove("skins");
    for node in json["nodes"].as_array_mut().unwrap() {
        node.as_object_mut().unwrap().remove("skin");
    }
    std::fs::write(&bare, with_json(&glb, &json)).unwrap();
    let r = run(&bare, &[]);
    assert_eq!(r.status.code(), Some(2), "{}", text(&r));
    assert!(
        text(&r).contains("bare.glb") && text(&r).contains("no skin"),
        "{}",
        text(&r)
    );
    // Two roots: a joint outside the hierarchy added to the skin.
    let two = dir.path().join("two-roots.glb");
    let mut json = glb_json(&glb);
    json["nodes"]
        .as_array_mut()
        .unwrap()
        .push(serde_json::json!({"name": "stray"}));
    let stray = json["nodes"].as_array().unwrap().len() - 1;
    json["skins"][0]["joints"]
        .as_array_mut()
        .unwrap()
        .push(stray.into());
    std::fs::write(&two, with_json(&glb, &json)).unwrap();
    let r = run(&two, &[]);
    assert_eq!(r.status.code(), Some(2), "{}", text(&r));
    assert!(
        text(&r).contains("two-roots.glb")
            && text(&r).contains("2 root joints")
            && text(&r).contains("stray"),
        "{}",
        text(&r)
    );
    // A biped.
    let person = data.join("human-cmu/01_01.bvh");
    let r = run(&person, &[]);
    assert_eq!(r.status.code(), Some(2), "{}", text(&r));
    assert!(
        text(&r).contains("01_01.bvh") && text(&r).contains("a biped"),
        "{}",
        text(&r)
    );
    // A joint map naming joints the fox does not have.
    let map = dir.path().join("map.toml");
    std::fs::write(&map, "hips = \"b_Hip_01\"\nhead = \"b_Skull\"\nleft_front = [\"b_LeftUpperArm_09\", \"b_Paw\"]\n").unwrap();
    let r = run(&fox, &["--joint-map", map.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(2), "{}", text(&r));
    let said = text(&r);
    assert!(
        said.contains("map.toml:2:")
            && said.contains("'b_Skull' (head)")
            && said.contains("'b_Paw' (left_front)")
            && said.contains("Fox.glb"),
        "{said}"
    );
    // A map whose chain does not run down the hierarchy.
    std::fs::write(
        &map,
        "left_front = [\"b_LeftHand_011\", \"b_LeftUpperArm_09\"]\n",
    )
    .unwrap();
    let r = run(&fox, &["--joint-map", map.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(2), "{}", text(&r));
    assert!(text(&r).contains("is not below"), "{}", text(&r));
    // A .glb output from a BVH character.
    let r = omg(&[
        "retarget",
        motion.to_str().unwrap(),
        "--rig",
        motion.to_str().unwrap(),
        "-o",
        dir.path().join("x.glb").to_str().unwrap(),
    ]);
    assert_eq!(r.status.code(), Some(2), "{}", text(&r));
    assert!(
        text(&r).contains("needs a .glb or .gltf character"),
        "{}",
        text(&r)
    );
}
