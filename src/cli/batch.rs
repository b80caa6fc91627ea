//! `omg batch JOBS.toml` and the progress display shared with `omg generate`.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{bail, Context};
use clap::{Args, ValueEnum};

use omg::batch::jobs::{self, JobFile};
use omg::batch::run::{self, Event, Options, Summary};
use omg::batch::settings::{Given, Layer};
use omg::batch::shard::{self, Shard};
use omg::species;

/// Arguments of `omg batch`.
#[derive(Debug, Args)]
pub struct BatchArgs {
    /// The job file (TOML: a [defaults] table and [[job]] entries; see the README).
    #[arg(value_name = "JOBS.toml")]
    job_file: PathBuf,
    /// Output folder (default: the job file's `out`, else out/<job file stem>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Tasks run at once (default: the number of CPU cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Run the I-th of N equal parts of the tasks, e.g. 2/8 (for render farms), or `auto`: the
    /// array index of the Slurm, Grid Engine or Kubernetes job this runs in (or OMG_SHARD=I/N).
    #[arg(long, value_name = "I/N|auto")]
    shard: Option<String>,
    /// Check the job file and list the tasks and files without generating.
    #[arg(long)]
    dry_run: bool,
    /// Redo every task, even those already done.
    #[arg(long)]
    force: bool,
    /// Progress: a bar on a terminal (auto), JSON lines on stdout, or none.
    #[arg(long, value_enum, default_value_t = Progress::Auto)]
    progress: Progress,
    /// The text model folder (default: OMG_TEXT_MODEL, then where scripts/setup.sh installs it).
    #[arg(long)]
    text_model: Option<PathBuf>,
    /// Write through symbolic links inside the output folder (refused by default: they could
    /// send files outside it).
    #[arg(long)]
    allow_symlinks: bool,
    /// Write each task's contact sheet (.png) and moving thumbnail (.gif) beside its files, and
    /// the dailies page index.html at the output root (as `previews = true` in the job file).
    #[arg(long)]
    previews: bool,
}

/// How progress is shown.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Progress {
    /// A bar with counts and ETA when stderr is a terminal; failures and a summary otherwise.
    Auto,
    /// One JSON event per line on stdout.
    Json,
    /// No progress output (`omg generate` still prints the paths of the files it wrote; failed
    /// tasks are still reported on stderr).
    None,
}

/// Default worker count: the machine's cores.
pub fn default_jobs() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Runs `omg batch`.
pub fn run(args: BatchArgs) -> anyhow::Result<ExitCode> {
    let registry = species::builtin()?;
    let overrides = Layer {
        previews: args.previews.then(|| Given::flag(true)),
        ..Layer::default()
    };
    let file = jobs::read(&args.job_file, &registry, &overrides)?;
    let (shard, found) = shard::resolve(args.shard.as_deref(), &|k| std::env::var(k).ok())?;
    if let Some(found) = &found {
        eprintln!("omg: {found}");
    }
    let out = output_folder(args.out.as_deref(), &file);
    if args.dry_run {
        return dry_run(&file, shard, &out);
    }
    let jobs_n = args.jobs.unwrap_or_else(default_jobs);
    if jobs_n == 0 {
        bail!("--jobs 0: expected at least 1");
    }
    let opts = Options {
        out,
        jobs: jobs_n,
        shard,
        force: args.force,
        text_model: args.text_model.clone(),
        job_file: args.job_file.display().to_string(),
        joint_map: None,
        allow_symlinks: args.allow_symlinks,
    };
    let summary = execute(&file, &registry, &opts, args.progress)?;
    Ok(exit_code(&summary))
}

/// The output folder of a batch: `--out`, else the job file's `out`, else `out/<job file stem>`.
pub fn output_folder(flag: Option<&Path>, file: &JobFile) -> PathBuf {
    match (flag, &file.out) {
        (Some(o), _) => o.to_path_buf(),
        (None, Some(o)) => o.clone(),
        (None, None) => {
            let stem = file
                .path
                .file_stem()
                .map_or("batch".into(), |s| s.to_string_lossy().into_owned());
            PathBuf::from("out").join(stem)
        }
    }
}

/// Exit status of a finished run: 1 if any task failed.
pub fn exit_code(summary: &Summary) -> ExitCode {
    if summary.failed > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
}

fn dry_run(
    file: &JobFile,
    shard: Option<Shard>,
    out: &std::path::Path,
) -> anyhow::Result<ExitCode> {
    let tasks = shard::selected(file, shard);
    let mut stdout = std::io::stdout().lock();
    writeln!(
        stdout,
        "{}: {} tasks{} into {}",
        file.path.display(),
        tasks.len(),
        shard.map_or(String::new(), |s| format!(
            " (shard {s} of {})",
            file.tasks.len()
        )),
        out.display()
    )?;
    for t in tasks {
        let files: Vec<String> = t
            .settings
            .formats
            .iter()
            .map(|f| run::file_path(t, *f))
            .collect();
        writeln!(
            stdout,
            "{:>5}  {:?} on {} seed {}, {} s at {} fps → {}",
            t.index,
            t.prompt,
            t.species.name,
            t.seed,
            t.settings.seconds,
            t.settings.fps,
            files.join(", ")
        )?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs `file` with `opts`, showing progress as asked.
pub fn execute(
    file: &JobFile,
    registry: &[species::Species],
    opts: &Options,
    progress: Progress,
) -> anyhow::Result<Summary> {
    let bar = progress == Progress::Auto && std::io::stderr().is_terminal();
    let state = Mutex::new(Bar {
        start: Instant::now(),
        total: 0,
        finished: 0,
        failed: 0,
    });
    let report = |e: &Event| match progress {
        Progress::Json => {
            let mut stdout = std::io::stdout().lock();
            let _ = writeln!(stdout, "{}", serde_json::to_string(e).expect("event"));
            let _ = stdout.flush();
        }
        // No progress, but a failure always reaches stderr.
        Progress::None => {
            if let Event::TaskFailed { id, error, .. } = e {
                eprintln!("omg: task {id} failed: {error}");
            }
        }
        Progress::Auto => state.lock().expect("progress lock").show(e, bar),
    };
    let summary = run::run(file, registry, opts, &report)
        .with_context(|| format!("batch {}", file.path.display()))?;
    Ok(summary)
}

/// Terminal progress state.
struct Bar {
    start: Instant,
    total: usize,
    finished: usize,
    failed: usize,
}

impl Bar {
    fn show(&mut self, e: &Event, bar: bool) {
        match e {
            Event::Started { tasks, skipped } => {
                self.total = tasks - skipped;
                self.start = Instant::now();
                if *skipped > 0 {
                    eprintln!("{skipped} of {tasks} tasks already done, skipped");
                }
            }
            Event::TaskStarted { .. } => {}
            Event::TaskDone { .. } => self.finished += 1,
            Event::TaskFailed { id, error, .. } => {
                self.finished += 1;
                self.failed += 1;
                if bar {
                    eprint!("\r\x1b[2K");
                }
                eprintln!("omg: task {id} failed: {error}");
            }
            Event::Finished {
                done,
                failed,
                skipped,
                manifest,
            } => {
                if bar {
                    eprint!("\r\x1b[2K");
                }
                eprintln!(
                    "{done} done, {failed} failed, {skipped} skipped in {:.1} s; manifest {}",
                    self.start.elapsed().as_secs_f64(),
                    manifest.display()
                );
                return;
            }
        }
        if bar && self.total > 0 {
            let width = 30;
            let filled = width * self.finished / self.total;
            let elapsed = self.start.elapsed().as_secs_f64();
            let rate = self.finished as f64 / elapsed.max(1e-9);
            let eta = if self.finished > 0 {
                format!("{:.0} s", (self.total - self.finished) as f64 / rate)
            } else {
                "?".into()
            };
            eprint!(
                "\r\x1b[2K[{}{}] {}/{} tasks, {} failed, {:.1}/s, eta {eta}",
                "=".repeat(filled),
                " ".repeat(width - filled),
                self.finished,
                self.total,
                self.failed,
                rate
            );
        }
    }
}
