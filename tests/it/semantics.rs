//! `omg eval semantics`: the semantic suite runs on the shipped checkpoint and writes its report;
//! its checks, run on real labelled dog motion, pass that label's windows and fail the others'
//! (lie down, sit, turns), so a pass means what it says; the same run gives the same verdicts.
//! Needs the real data and the text model.

use super::util::{omg, real_dataset, text};

#[test]
fn semantic_suite_reports_every_case_and_its_checks_hold_on_real_motion() {
    let Some((dir, data)) = real_dataset() else {
        return;
    };
    let run = |out: &str| {
        let out = dir.path().join(out);
        let r = omg(&[
            "eval",
            "semantics",
            "--quick",
            "--data",
            data.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(r.status.success(), "{}", text(&r));
        let md = std::fs::read_to_string(out.join("semantics.md")).unwrap();
        let json: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("semantics.json")).unwrap()).unwrap();
        (md, json)
    };
    let (md, json) = run("a");
    let outcomes = json["outcomes"].as_array().unwrap();
    // Every fourth of the 48 cases, one seed.
    assert_eq!(outcomes.len(), 12);
    for o in outcomes {
        assert!(md.contains(o["case"]["prompt"].as_str().unwrap()), "{o}");
        let source = o["source"].as_str().unwrap();
        assert!(
            ["human ", "animal ", "captured "]
                .iter()
                .any(|k| source.starts_with(k))
                || source == "text-only",
            "{source}"
        );
    }
    let rate = json["pass_rate"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&rate));
    let calibration = json["calibration"].as_array().unwrap();
    let row = |kind: &str| {
        calibration
            .iter()
            .find(|r| r["expect"]["kind"] == kind)
            .unwrap_or_else(|| panic!("no calibration row {kind}"))
    };
    let frac = |r: &serde_json::Value, a: &str, b: &str| {
        r[a].as_f64().unwrap() / r[b].as_f64().unwrap().max(1.0)
    };
    for kind in ["lie-down", "sit", "turn"] {
        let r = row(kind);
        assert!(r["windows"].as_u64().unwrap() >= 20, "{r}");
        assert!(frac(r, "passed", "windows") >= 0.9, "{r}");
        assert!(frac(r, "others_passed", "others") <= 0.05, "{r}");
    }
    let (_, again) = run("b");
    assert_eq!(
        json["outcomes"], again["outcomes"],
        "same run, other verdicts"
    );
}
