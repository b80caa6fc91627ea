//! The sentence encoder against sentence-transformers' own output (fixtures/text), the cache, and
//! the missing-model error. Skipped with a printed reason when the text model is not installed,
//! unless `OMG_REQUIRE_TEXT_MODEL=1` (CI).

use omg::text::cache::CachedEncoder;
use omg::text::encoder::{locate, TextEncoder, DIM};

use super::util::{omg, root, scratch, text};

fn model() -> Option<TextEncoder> {
    match locate(None) {
        Ok(dir) => Some(TextEncoder::load(&dir).unwrap()),
        Err(e) => {
            let required = std::env::var_os("OMG_REQUIRE_TEXT_MODEL").is_some_and(|v| v == "1");
            assert!(!required, "OMG_REQUIRE_TEXT_MODEL=1 but {e}");
            eprintln!("skipping: {e}");
            None
        }
    }
}

fn reference() -> (Vec<String>, Vec<Vec<f32>>) {
    let v: serde_json::Value = serde_json::from_slice(
        &std::fs::read(root().join("fixtures/text/reference-embeddings.json")).unwrap(),
    )
    .unwrap();
    let sentences = v["sentences"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap().to_string())
        .collect();
    let embeddings = v["embeddings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            e.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap() as f32)
                .collect()
        })
        .collect();
    (sentences, embeddings)
}

#[test]
fn embeddings_match_sentence_transformers() {
    let Some(m) = model() else { return };
    let (sentences, want) = reference();
    assert!(sentences.len() >= 10);
    assert!(
        sentences.iter().any(|s| s.split_whitespace().count() > 300),
        "a sentence over 256 tokens"
    );
    let texts: Vec<&str> = sentences.iter().map(String::as_str).collect();
    for batch in [1, 4, 64] {
        let got = m.embed_batched(&texts, batch).unwrap();
        for (i, (g, w)) in got.iter().zip(&want).enumerate() {
            assert_eq!(g.len(), DIM);
            let worst = g
                .iter()
                .zip(w)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max);
            assert!(
                worst < 1e-5,
                "batch {batch}, sentence {i} {:?}: max diff {worst}",
                &sentences[i][..sentences[i].len().min(40)]
            );
        }
    }
}

#[test]
fn cache_returns_the_same_vectors_and_embeds_each_text_once() {
    let Some(m) = model() else { return };
    let dir = scratch();
    let texts = ["a dog walks forward", "a cat sits", "a dog walks forward"];
    let mut first = CachedEncoder::new(&m, Some(dir.path().to_path_buf()));
    let a = first.embed(&texts).unwrap();
    assert_eq!(first.computed, 2);
    assert_eq!(a[0], a[2]);
    let mut second = CachedEncoder::new(&m, Some(dir.path().to_path_buf()));
    let b = second.embed(&texts).unwrap();
    assert_eq!(second.computed, 0, "the second run reads the cache");
    assert_eq!(a, b);
    assert!(dir.path().join(m.model_hash()).is_dir());
}

#[test]
fn embed_command_prints_json() {
    if model().is_none() {
        return;
    }
    let out = omg(&[
        "embed",
        "--format",
        "json",
        "--no-cache",
        "a dog walks forward",
        "a puppy is walking ahead",
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["dim"], 384);
    let e = v["embeddings"].as_array().unwrap();
    let dot: f64 = (0..384)
        .map(|i| e[0][i].as_f64().unwrap() * e[1][i].as_f64().unwrap())
        .sum();
    assert!((dot - 0.764190).abs() < 1e-4, "cosine {dot}");
}

#[test]
fn a_missing_model_names_the_install_command() {
    let dir = scratch();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_omg"))
        .env("OMG_TEXT_MODEL", dir.path())
        .args(["embed", "hello"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("config.json")
            && err.contains("OMG_TEXT_MODEL")
            && err.contains("scripts/setup.sh"),
        "{err}"
    );
}
