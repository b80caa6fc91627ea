//! Every kind of bad BVH input: exit code 2, a message naming file, line and expectation, and no
//! output file.

use super::util::{omg, scratch, text};

const GOOD: &str = "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n  JOINT Spine\n  {\n    OFFSET 0 10 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n    End Site\n    {\n      OFFSET 0 5 0\n    }\n  }\n}\nMOTION\nFrames: 2\nFrame Time: 0.033333\n0 90 0 0 0 0 10 0 0\n1 90 0 0 5 0 20 0 0\n";

/// Converts `bvh` text and asserts failure with exit code 2, a message containing `file:line`
/// and `expect`, and no output left behind.
fn assert_rejected(bvh: &str, line: usize, expect: &str) {
    let dir = scratch();
    let input = dir.path().join("bad.bvh");
    std::fs::write(&input, bvh).unwrap();
    let outs: Vec<_> = ["bvh", "glb", "usda"]
        .iter()
        .map(|e| dir.path().join(format!("out.{e}")))
        .collect();
    let mut args = vec!["convert", input.to_str().unwrap()];
    for o in &outs {
        args.extend(["-o", o.to_str().unwrap()]);
    }
    let out = omg(&args);
    let all = text(&out);
    assert_eq!(out.status.code(), Some(2), "{all}");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let place = format!("bad.bvh:{line}:");
    assert!(stderr.contains(&place), "expected '{place}' in:\n{all}");
    assert!(stderr.contains(expect), "expected '{expect}' in:\n{all}");
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != "bad.bvh")
        .collect();
    assert!(left.is_empty(), "files left behind: {left:?}");
}

#[test]
fn good_input_converts() {
    let dir = scratch();
    let input = dir.path().join("good.bvh");
    std::fs::write(&input, GOOD).unwrap();
    let o = dir.path().join("o.glb");
    let out = omg(&[
        "convert",
        input.to_str().unwrap(),
        "-o",
        o.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(o.is_file());
}

#[test]
fn truncated_file() {
    let cut = &GOOD[..GOOD.find("CHANNELS 3").unwrap() + 10];
    assert_rejected(cut, 9, "file ends early");
}

#[test]
fn truncated_frames() {
    let cut = GOOD.trim_end().rsplit_once('\n').unwrap().0;
    assert_rejected(cut, 19, "file ends after 1 of 2 frames");
}

#[test]
fn wrong_value_count() {
    assert_rejected(
        &GOOD.replace("1 90 0 0 5 0 20 0 0", "1 90 0 0 5 0 20 0"),
        20,
        "frame 2 has 8 values (expected 9",
    );
}

#[test]
fn non_numeric_value() {
    assert_rejected(
        &GOOD.replace("1 90 0 0 5", "1 90 abc 0 5"),
        20,
        "value 3 of frame 2 'abc' is not a number",
    );
}

#[test]
fn nan_value() {
    assert_rejected(
        &GOOD.replace("0 90 0 0 0 0 10", "0 90 0 NaN 0 0 10"),
        19,
        "'NaN' is not a finite number",
    );
}

#[test]
fn frame_counts_the_file_does_not_hold_allocate_nothing() {
    for claim in ["2000000000", "18446744073709551615"] {
        assert_rejected(
            &GOOD.replace("Frames: 2", &format!("Frames: {claim}")),
            20,
            &format!("file ends after 2 of {claim} frames"),
        );
    }
}

#[test]
fn extreme_numbers_are_rejected_with_their_line() {
    assert_rejected(
        &GOOD.replace("Frame Time: 0.033333", "Frame Time: 5e-324"),
        18,
        "Frame Time 5e-324 is inf frames per second",
    );
    assert_rejected(
        &GOOD.replace("Frame Time: 0.033333", "Frame Time: 100"),
        18,
        "expected 0.0001 to 10 seconds a frame",
    );
    assert_rejected(
        &GOOD.replace("OFFSET 0 10 0", "OFFSET 0 1e308 0"),
        8,
        "OFFSET value: '1e308' is out of range",
    );
    assert_rejected(
        &GOOD.replace("0 90 0 0 0 0 10", "0 1e300 0 0 0 0 10"),
        19,
        "value 2 of frame 1 '1e300' is out of range",
    );
}

#[test]
fn nesting_and_joint_count_have_limits() {
    let deep = 300;
    let mut bvh = String::from(
        "HIERARCHY\nROOT J0\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\n",
    );
    for i in 1..deep {
        bvh.push_str(&format!("JOINT J{i}\n{{\nOFFSET 0 1 0\nCHANNELS 0\n"));
    }
    bvh.push_str(&"}\n".repeat(deep));
    bvh.push_str("MOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0\n");
    assert_rejected(&bvh, 6 + 4 * 255, "joints nested deeper than 256 levels");
    let mut wide = String::from(
        "HIERARCHY\nROOT R\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\n",
    );
    for i in 1..=2048 {
        wide.push_str(&format!("JOINT J{i}\n{{\nOFFSET 0 1 0\nCHANNELS 0\n}}\n"));
    }
    wide.push_str("}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0\n");
    assert_rejected(&wide, 5 + 5 * 2047 + 1, "more than 2048 joints");
}

#[test]
fn zero_frames() {
    assert_rejected(&GOOD.replace("Frames: 2", "Frames: 0"), 17, "Frames: 0");
}

#[test]
fn unknown_keyword() {
    assert_rejected(
        &GOOD.replace("JOINT Spine", "JIONT Spine"),
        6,
        "unknown keyword 'JIONT'",
    );
}

#[test]
fn duplicate_joint_names() {
    assert_rejected(
        &GOOD.replace("JOINT Spine", "JOINT Hips"),
        6,
        "duplicate joint name 'Hips'",
    );
}

#[test]
fn crlf_tabs_and_extra_blank_lines_are_fine() {
    let messy = GOOD.replace("  ", "\t").replace('\n', "\r\n") + "\r\n\r\n";
    let dir = scratch();
    let input = dir.path().join("messy.bvh");
    std::fs::write(&input, messy).unwrap();
    let out = omg(&["inspect", input.to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "{}", text(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["frames"], 2);
    assert_eq!(v["fps"], 30.0);
}

#[test]
fn moving_child_positions_need_the_flag() {
    let six = GOOD
        .replace(
            "OFFSET 0 10 0\n    CHANNELS 3 Zrotation",
            "OFFSET 0 10 0\n    CHANNELS 6 Xposition Yposition Zposition Zrotation",
        )
        .replace("0 90 0 0 0 0 10 0 0", "0 90 0 0 0 0 0 10 0 10 0 0")
        .replace("1 90 0 0 5 0 20 0 0", "1 90 0 0 5 0 0 12 0 20 0 0");
    assert_rejected(
        &six,
        9,
        "joint 'Spine' has position channels (Xposition Yposition Zposition) that move",
    );
    let dir = scratch();
    let input = dir.path().join("six.bvh");
    std::fs::write(&input, &six).unwrap();
    let o = dir.path().join("o.bvh");
    let out = omg(&[
        "convert",
        input.to_str().unwrap(),
        "--keep-translations",
        "-o",
        o.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let written = std::fs::read_to_string(&o).unwrap();
    assert_eq!(written.matches("CHANNELS 6").count(), 2, "{written}");
}

#[test]
fn a_still_dummy_root_over_moving_hips_is_dropped() {
    // The layout of the Bandai captures: a root that never moves or turns, and one child whose
    // position channels carry the motion.
    let dummy = "HIERARCHY\nROOT joint_Root\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n  JOINT Hips\n  {\n    OFFSET 0 90 0\n    CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n    JOINT Spine\n    {\n      OFFSET 0 10 0\n      CHANNELS 3 Zrotation Xrotation Yrotation\n      End Site\n      {\n        OFFSET 0 5 0\n      }\n    }\n  }\n}\nMOTION\nFrames: 2\nFrame Time: 0.033333\n0 0 0 0 0 0 0 90 0 0 0 0 10 0 0\n0 0 0 0 0 0 4 91 0 0 5 0 20 0 0\n";
    let dir = scratch();
    let input = dir.path().join("dummy.bvh");
    std::fs::write(&input, dummy).unwrap();
    let out = omg(&["inspect", input.to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "{}", text(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["dropped_root"], "joint_Root");
    assert_eq!(v["joints"][0]["name"], "Hips");
    assert_eq!(v["joints"].as_array().unwrap().len(), 2);
    let out = omg(&["inspect", input.to_str().unwrap()]);
    assert!(
        text(&out).contains("dropped root: 'joint_Root'"),
        "{}",
        text(&out)
    );
    let o = dir.path().join("o.bvh");
    let out = omg(&[
        "convert",
        input.to_str().unwrap(),
        "-o",
        o.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let written = std::fs::read_to_string(&o).unwrap();
    assert!(
        written.contains("ROOT Hips") && !written.contains("joint_Root"),
        "{written}"
    );
    // The hips' own motion is the root's now: 4 across and 1 up in the second frame.
    let last = written.lines().last().unwrap();
    let xyz: Vec<f64> = last
        .split_whitespace()
        .take(3)
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(xyz, vec![4.0, 91.0, 0.0], "{last}");
    // A root that turns is not a dummy: its moving child still needs the flag.
    let turning = dummy.replace("0 0 0 0 0 0 4 91", "0 0 0 0 7 0 4 91");
    assert_rejected(&turning, 9, "joint 'Hips' has position channels");
}

#[test]
fn unknown_output_extension_writes_nothing() {
    let dir = scratch();
    let o = dir.path().join("x.fbx");
    let ok = dir.path().join("x.glb");
    let out = omg(&[
        "convert",
        "fixtures/tiny.bvh",
        "-o",
        ok.to_str().unwrap(),
        "-o",
        o.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown output format '.fbx'"));
    assert!(!ok.exists() && !o.exists());
}

#[test]
fn missing_input_names_the_file() {
    let out = omg(&["inspect", "no/such.bvh"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no/such.bvh"), "{}", text(&out));
    // The reason once, not again from the error chain.
    assert_eq!(err.matches("os error 2").count(), 1, "{}", text(&out));
}
