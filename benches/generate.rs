//! Generation speed (release build): the latency of one 6-second, 30 fps task broken into its
//! stages, and the throughput of a 200-task batch with all three formats at `--jobs 1` and 2.
//! Run: `cargo bench --bench generate`. Medians of 5 (latency) and 3 (throughput); each stage is
//! also given as a ratio to the whole task measured in the same run.

use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

use omg::batch::jobs;
use omg::batch::run::{self, Event, Options};
use omg::generate::checkpoint::Checkpoint;
use omg::generate::retrieval::Query;
use omg::generate::{self, Motion, Request};
use omg::io::{self, ExportOptions, Format};
use omg::motion::fk;
use omg::text::encoder::{locate, TextEncoder};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time<T>(runs: usize, mut f: impl FnMut() -> T) -> f64 {
    median(
        (0..runs)
            .map(|_| {
                let s = Instant::now();
                std::hint::black_box(f());
                s.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

fn main() {
    let dir = match locate(None) {
        Ok(d) => d,
        Err(e) => {
            println!("skipping: {e}");
            return;
        }
    };
    let load = Instant::now();
    let ck = Checkpoint::load(None).expect("checkpoint");
    let load_ck = load.elapsed().as_secs_f64();
    let load = Instant::now();
    let model = TextEncoder::load(&dir).expect("text model");
    let load_text = load.elapsed().as_secs_f64();
    let registry = omg::species::builtin().expect("species");
    let species = omg::species::find("fox").expect("fox");
    let texts = generate::texts("a dog walks forward", &species, &registry);
    let embed = || model.embed(&[&texts.animal, &texts.human]).expect("embed");
    let e = embed();
    let req = Request {
        prompt: "a dog walks forward".into(),
        species: species.clone(),
        seed: 0,
        seconds: 6.0,
        fps: 30.0,
        in_place: false,
        clean_feet: false,
        motion: Motion::Library,
    };
    let g = generate::generate(&ck, &req, &e[0], &e[1]).expect("generate");
    let opts = ExportOptions::default();
    let t_text = time(5, embed);
    let t_rank = time(5, || ck.library.rank(&Query::new(&e[1], &req.prompt), 120));
    let t_gen = time(5, || {
        generate::generate(&ck, &req, &e[0], &e[1]).expect("generate")
    });
    let t_fk = time(5, || fk::positions(&g.skeleton, &g.clip));
    let writers: Vec<(Format, f64)> = [Format::Bvh, Format::Glb, Format::Usda]
        .into_iter()
        .map(|f| {
            (
                f,
                time(5, || {
                    io::encode(f, &g.skeleton, &g.clip, &opts).expect("encode")
                }),
            )
        })
        .collect();
    let total = t_text + t_gen + writers.iter().map(|w| w.1).sum::<f64>();
    println!(
        "load once: checkpoint {:.1} ms, text model {:.1} ms",
        load_ck * 1e3,
        load_text * 1e3
    );
    println!("one 6 s task at 30 fps (180 frames, fox, library motion), median of 5:");
    let row = |name: &str, t: f64| {
        println!("  {name:<34} {:>8.2} ms  {:>5.2}", t * 1e3, t / total);
    };
    row("text: embed 2 prompts (uncached)", t_text);
    row("retrieval: rank the library", t_rank);
    row("network + post (incl. retrieval)", t_gen);
    row("  of which network + post only", t_gen - t_rank);
    row("FK of the output (for reference)", t_fk);
    for (f, t) in &writers {
        row(&format!("write {}", f.extension()), *t);
    }
    row("task total (text + generate + writers)", total);

    let prompts: Vec<String> = [
        "a dog walks forward",
        "a dog runs fast",
        "a dog walks backwards",
        "a dog turns to the left",
        "a dog jumps",
        "a dog sits down",
        "a dog trots in a circle",
        "a dog lies down",
        "a dog walks slowly",
        "a dog stands up on its hind legs",
    ]
    .iter()
    .map(|s| format!("{s:?}"))
    .collect();
    let file = format!(
        "[defaults]\nseconds = 6\nfps = 30\nseeds = [0, 1]\n[[job]]\nname = \"bench\"\n\
         prompts = [{}]\nspecies = [\"dog\", \"fox\", \"wolf\", \"cat\", \"horse\", \"deer\", \
         \"lion\", \"tiger\", \"bear\", \"sheep\"]\n",
        prompts.join(", ")
    );
    let job = jobs::parse(
        &file,
        &PathBuf::from("bench.toml"),
        &registry,
        &Default::default(),
    )
    .expect("job file");
    assert_eq!(job.tasks.len(), 200);
    println!("batch of 200 six-second tasks, bvh + glb + usda, median of 3:");
    for jobs_n in [1, 2] {
        let mut rates = Vec::new();
        let mut walls = Vec::new();
        for _ in 0..3 {
            let out = tempfile::tempdir().expect("temp dir");
            let opts = Options {
                out: out.path().to_path_buf(),
                jobs: jobs_n,
                shard: None,
                force: true,
                text_model: Some(dir.clone()),
                job_file: "bench.toml".into(),
                joint_map: None,
                allow_symlinks: false,
            };
            let marks: Mutex<(Option<Instant>, Option<Instant>)> = Mutex::new((None, None));
            let report = |e: &Event| {
                let mut m = marks.lock().unwrap();
                match e {
                    Event::Started { .. } => m.0 = Some(Instant::now()),
                    Event::Finished { .. } => m.1 = Some(Instant::now()),
                    _ => {}
                }
            };
            let start = Instant::now();
            let s = run::run(&job, &registry, &opts, &report).expect("batch");
            walls.push(start.elapsed().as_secs_f64());
            assert_eq!(s.done, 200);
            let (a, b) = *marks.lock().unwrap();
            rates.push(200.0 / (b.unwrap() - a.unwrap()).as_secs_f64());
        }
        println!(
            "  --jobs {jobs_n}: {:>6.1} tasks/s after loading, {:.2} s wall in all (load + embed + run)",
            median(rates),
            median(walls)
        );
    }
}
