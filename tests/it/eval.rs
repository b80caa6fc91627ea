//! `omg eval --quick` on the real dataset with the committed evaluator: the report is written,
//! real motion scores as real (FID near 0 and below retrieval's, R-precision well above chance),
//! every number is in range, the paper's claims are checked in the Markdown, the prompt-by-prompt
//! page adds up to the MM-Dist gap, the composed-prompt protocol reports its segments and
//! joins, and the same run gives the same numbers on 1 thread as on 2. Needs the real data and
//! the text model.

use std::path::Path;

use super::util::{omg_threads, real_dataset, text};

fn eval(data: &Path, out: &Path, threads: usize) -> serde_json::Value {
    let r = omg_threads(
        &[
            "eval",
            "--quick",
            "--data",
            data.to_str().unwrap(),
            "--systems",
            "real,retrieval,human-source,full,full-train-humans",
            "--out",
            out.to_str().unwrap(),
        ],
        threads,
    );
    assert!(r.status.success(), "{}", text(&r));
    let md = std::fs::read_to_string(out.join("eval.md")).unwrap();
    assert!(
        md.contains("- full above retrieval on R@3 ("),
        "no claim check in\n{md}"
    );
    let json = std::fs::read(out.join("eval.json")).unwrap();
    serde_json::from_slice(&json).unwrap()
}

#[test]
fn quick_evaluation_scores_real_motion_as_real_and_repeats_exactly() {
    let Some((dir, data)) = real_dataset() else {
        return;
    };
    let a = eval(&data, &dir.path().join("a"), 2);
    let tables = a["protocols"].as_array().unwrap();
    assert_eq!(tables.len(), 2);
    // The row of system `name` in protocol table `t` (0 in distribution, 1 out of it).
    let row_of = |t: usize, name: &str| {
        (tables[t][1].as_array().unwrap().iter())
            .find(|r| r["key"] == name)
            .unwrap_or_else(|| panic!("no row for {name} in table {t}"))
    };
    let system = |name: &str| row_of(0, name);
    let real = system("real");
    let m = |row: &serde_json::Value, k: &str| row["metrics"][k]["mean"].as_f64().unwrap();
    // The prompts weight each test window by its caption count, so not exactly the reference.
    assert!(m(real, "FID") < 0.01, "real vs itself: {}", m(real, "FID"));
    assert!(
        m(real, "R@3") > 0.2,
        "evaluator near chance: R@3 {}",
        m(real, "R@3")
    );
    for table in tables {
        for row in table[1].as_array().unwrap() {
            for k in ["R@1", "R@2", "R@3"] {
                assert!((0.0..=1.0).contains(&m(row, k)), "{row}");
            }
            assert!(m(row, "R@1") <= m(row, "R@2") && m(row, "R@2") <= m(row, "R@3"));
            assert!(m(row, "MM-Dist") > 0.0 && m(row, "Diversity") > 0.0);
            // Human motion has no FID against animal motion.
            let fid = row["metrics"].get("FID");
            assert_eq!(fid.is_none(), row["key"] == "human-source", "{row}");
            assert!(fid.is_none() || m(row, "FID") >= 0.0);
        }
    }
    let retrieval = system("retrieval");
    assert!(
        m(real, "FID") < m(retrieval, "FID"),
        "real is not closest to real"
    );
    let full = system("full");
    assert!(m(full, "MModality") > 0.0, "seeds change nothing");
    let fallback = m(full, "text-only %");
    assert!((0.0..=100.0).contains(&fallback), "text-only % {fallback}");
    assert!(real["metrics"].get("text-only %").is_none());
    // Out of distribution the prompts are the human test captions: without the test clips in
    // its human library the full model draws on other sources, and scores otherwise.
    assert_ne!(
        m(row_of(1, "full"), "MM-Dist"),
        m(row_of(1, "full-train-humans"), "MM-Dist"),
        "the human test clips were not taken out of the library"
    );
    // The prompt-by-prompt page: per protocol, the shares of its action groups add up to the
    // difference of the two rows' MM-Dist.
    let prompts = std::fs::read_to_string(dir.path().join("a/eval-prompts.md")).unwrap();
    let alls: Vec<f64> = (prompts.lines())
        .filter(|l| l.starts_with("| all |"))
        .map(|l| {
            l.trim_end_matches(" |")
                .rsplit("| ")
                .next()
                .unwrap()
                .parse()
                .unwrap()
        })
        .collect();
    assert_eq!(alls.len(), 2, "{prompts}");
    for (t, all) in alls.iter().enumerate() {
        let gap = m(row_of(t, "full"), "MM-Dist") - m(row_of(t, "retrieval"), "MM-Dist");
        assert!(
            (all - gap).abs() < 1e-3,
            "table {t}: {all} vs {gap}\n{prompts}"
        );
    }
    assert!(
        prompts.contains("| human human/"),
        "no sources listed\n{prompts}"
    );
    // The composed-prompt protocol: segments cut from two-caption timelines score in range,
    // and every join has its transition metrics.
    let c = &a["composed"];
    let r3 = |k: &str| c[k]["mean"].as_f64().unwrap();
    for k in ["r3_composed", "r3_alone"] {
        assert!((0.0..=1.0).contains(&r3(k)), "{c}");
    }
    assert!(r3("r3_alone") > 0.0, "{c}");
    let joins = c["joins"].as_u64().unwrap();
    assert_eq!(joins, 3 * c["timelines"].as_u64().unwrap(), "{c}");
    assert!(c["mean"]["peak_jerk"].as_f64().unwrap() > 0.0, "{c}");
    let md = std::fs::read_to_string(dir.path().join("a/eval.md")).unwrap();
    assert!(md.contains("## Composed prompts"), "{md}");
    let b = eval(&data, &dir.path().join("b"), 1);
    assert_eq!(
        a["protocols"], b["protocols"],
        "same run, other numbers on 1 thread"
    );
    assert_eq!(
        a["composed"], b["composed"],
        "composed: other numbers on 1 thread"
    );
}
