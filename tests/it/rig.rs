//! `omg rig inspect` through the real binary on real rigs: the CC0/CC-BY fox (glTF, 24 joints,
//! rest rotations on every joint), a dog capture's skeleton (BVH), and human captures, which are
//! refused as bipeds. Skipped with a printed reason without ../shared/data.

use super::util::{data_dir, omg, text};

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
