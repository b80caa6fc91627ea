//! Embedding 64 short prompts in batches of 1, 16 and 64 (release build). Run:
//! `cargo bench --bench text`. Median of 5 runs, with the ratio to batch 64 measured in the same run.

use std::time::Instant;

use omg::text::encoder::{locate, TextEncoder};

fn main() {
    let dir = match locate(None) {
        Ok(d) => d,
        Err(e) => {
            println!("skipping: {e}");
            return;
        }
    };
    let model = TextEncoder::load(&dir).expect("model");
    let subjects = [
        "a dog", "the cat", "a horse", "a bear", "a fox", "a puppy", "the lion", "a deer",
    ];
    let verbs = [
        "walks forward",
        "jumps over a log",
        "sits down",
        "turns left",
        "runs in a circle",
        "waves its right paw",
        "lies down",
        "shakes itself",
    ];
    let prompts: Vec<String> = subjects
        .iter()
        .flat_map(|s| verbs.iter().map(move |v| format!("{s} {v}")))
        .collect();
    let texts: Vec<&str> = prompts.iter().map(String::as_str).collect();
    model.embed(&texts[..8]).expect("warm up");
    let time = |batch: usize| {
        let mut t: Vec<f64> = (0..5)
            .map(|_| {
                let s = Instant::now();
                model.embed_batched(&texts, batch).expect("embed");
                s.elapsed().as_secs_f64()
            })
            .collect();
        t.sort_by(f64::total_cmp);
        t[2]
    };
    let base = time(64);
    println!(
        "64 short prompts, {} threads, median of 5 runs",
        rayon::current_num_threads()
    );
    for batch in [64, 16, 1] {
        let s = if batch == 64 { base } else { time(batch) };
        println!("batch {batch:>2}: {s:.3} s  ({:.2} × batch 64)", s / base);
    }
}
