//! Mutation fuzzing of omg's input readers and of the writers on what they accept.
//!
//! ```sh
//! cargo run --release --example fuzz -- --minutes 10            # by hand
//! cargo run --release --example fuzz -- --seconds 60 --seed 1    # CI's short budget
//! ```
//!
//! Seeds are the project's own files (fixtures, pipelines, skeletons, species) plus, when
//! `../shared/data` (or `OMG_DATA`) is there, the first frames of a real dog and human capture,
//! and a generated `.npy`. Each case mutates one seed ([`mutate::mutate`]) and runs it through
//! the library entry point of its kind: BVH → reader → glTF, USD and BVH writers → our readers of
//! those files; job files; `.npy` human motion; skeleton and species TOML → writers; training
//! configs. An input may be rejected with an error; a panic, a writer output that does not read
//! back, or a non-finite number in it is a failure. Every failing input is saved under `--out`
//! (default `target/fuzz`), and the input being run is kept in `--out/current` so that an abort
//! (which no harness can catch) leaves it behind. `--keep N` also saves the glTF and USD files
//! of the first N accepted BVH mutants under `--out/accepted` for the real validators.
//! Exits 1 when anything failed.

mod mutate;
mod targets;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use mutate::{mutate, pick, Rng};
use targets::{Kind, Outcome};

/// Largest mutant run, bytes (bigger ones are cut: the readers' size limits have tests of their own).
const MAX_INPUT: usize = 1 << 20;

struct Args {
    budget: Duration,
    seed: u64,
    out: PathBuf,
    keep: usize,
}

fn args() -> Result<Args, String> {
    let mut a = Args {
        budget: Duration::from_secs(60),
        seed: 0,
        out: PathBuf::from("target/fuzz"),
        keep: 0,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or(format!("{flag} needs a value"));
        let number = |v: String| {
            v.parse::<f64>()
                .map_err(|_| format!("{flag} {v}: not a number"))
        };
        match flag.as_str() {
            "--minutes" => a.budget = Duration::from_secs_f64(60.0 * number(value()?)?),
            "--seconds" => a.budget = Duration::from_secs_f64(number(value()?)?),
            "--seed" => a.seed = number(value()?)? as u64,
            "--out" => a.out = PathBuf::from(value()?),
            "--keep" => a.keep = number(value()?)? as usize,
            other => {
                return Err(format!(
                    "unknown argument {other} (expected --minutes M, --seconds S, --seed N, --out DIR, --keep N)"
                ))
            }
        }
    }
    Ok(a)
}

/// Per kind: cases run, accepted, failed, the slowest case.
#[derive(Default)]
struct Tally {
    cases: usize,
    accepted: usize,
    failed: usize,
    slowest: Duration,
}

fn main() -> std::process::ExitCode {
    let a = match args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("fuzz: {e}");
            return std::process::ExitCode::from(2);
        }
    };
    // Keep a mutated job file from asking for millions of tasks per case.
    std::env::set_var("OMG_MAX_TASKS", "20000");
    let seeds = match targets::seeds() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("fuzz: {e}");
            return std::process::ExitCode::from(2);
        }
    };
    let work = a.out.join("work");
    let accepted_dir = a.out.join("accepted");
    for d in [&a.out, &work, &accepted_dir] {
        if let Err(e) = std::fs::create_dir_all(d) {
            eprintln!("fuzz: {}: {e}", d.display());
            return std::process::ExitCode::from(2);
        }
    }
    // Panics are caught and counted; their messages are kept, not printed by the hook.
    std::panic::set_hook(Box::new(|_| {}));
    let ctx = match targets::Context::new(&work) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("fuzz: {e}");
            return std::process::ExitCode::from(2);
        }
    };
    let mut rng = Rng(a.seed);
    let mut tallies: Vec<(Kind, Tally)> =
        Kind::ALL.iter().map(|&k| (k, Tally::default())).collect();
    let (start, mut kept, mut failures) = (Instant::now(), 0usize, 0usize);
    let mut case = 0u64;
    while start.elapsed() < a.budget {
        let seed = pick(&mut rng, &seeds);
        let mut input = mutate(&seed.bytes, &mut rng);
        input.truncate(MAX_INPUT);
        let current = a.out.join(format!("current.{}", seed.kind.extension()));
        let _ = std::fs::write(&current, &input);
        let keep_dir = (seed.kind == Kind::Bvh && kept < a.keep)
            .then(|| accepted_dir.join(format!("case-{case}")));
        let began = Instant::now();
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            targets::run(seed.kind, &input, &ctx, keep_dir.as_deref())
        }))
        .unwrap_or_else(|p| Outcome::Failed(format!("panic: {}", panic_text(&p))));
        let took = began.elapsed();
        let t = &mut tallies.iter_mut().find(|(k, _)| *k == seed.kind).unwrap().1;
        t.cases += 1;
        t.slowest = t.slowest.max(took);
        match outcome {
            Outcome::Rejected => {}
            Outcome::Accepted { kept: k } => {
                t.accepted += 1;
                kept += k as usize;
            }
            Outcome::Failed(why) => {
                t.failed += 1;
                failures += 1;
                save_failure(&a.out, case, seed, &input, &why);
            }
        }
        case += 1;
    }
    let _ = std::fs::remove_dir_all(&work);
    println!(
        "{case} cases in {:.0} s (seed {}), {failures} failures",
        start.elapsed().as_secs_f64(),
        a.seed
    );
    println!(
        "{:<10} {:>8} {:>9} {:>7} {:>11}",
        "kind", "cases", "accepted", "failed", "slowest ms"
    );
    for (k, t) in &tallies {
        println!(
            "{:<10} {:>8} {:>9} {:>7} {:>11.1}",
            k.name(),
            t.cases,
            t.accepted,
            t.failed,
            t.slowest.as_secs_f64() * 1e3
        );
    }
    if kept > 0 {
        println!(
            "{kept} accepted BVH mutants' files in {}",
            accepted_dir.display()
        );
    }
    if failures > 0 {
        println!("failing inputs in {}", a.out.display());
        return std::process::ExitCode::from(1);
    }
    std::process::ExitCode::SUCCESS
}

fn panic_text(p: &Box<dyn std::any::Any + Send>) -> String {
    p.downcast_ref::<String>()
        .cloned()
        .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "(no message)".into())
}

fn save_failure(out: &Path, case: u64, seed: &targets::Seed, input: &[u8], why: &str) {
    let stem = out.join(format!("failure-{case}-{}", seed.name));
    let _ = std::fs::write(stem.with_extension(seed.kind.extension()), input);
    let _ = std::fs::write(stem.with_extension("txt"), format!("{why}\n"));
    eprintln!("fuzz: case {case} ({}): {why}", seed.name);
}
