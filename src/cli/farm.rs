//! `omg farm slurm|openjd JOBS.toml --shards N`: the files a render farm's scheduler runs a
//! job file with.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args, ValueEnum};

use omg::batch::jobs;
use omg::batch::settings::Layer;
use omg::farm::{self, openjd, slurm, Plan};
use omg::io::atomic::write_atomic;
use omg::species;
use omg::text::encoder;

/// Arguments of `omg farm`.
#[derive(Debug, Args)]
pub struct FarmArgs {
    /// The scheduler to write files for.
    #[arg(value_enum)]
    scheduler: Scheduler,
    /// The job file.
    #[arg(value_name = "JOBS.toml")]
    job_file: PathBuf,
    /// How many shards (array tasks) to split the job file into.
    #[arg(long)]
    shards: usize,
    /// The batch's output folder, on storage every node sees (default: the job file's `out`,
    /// else out/<job file stem>, as `omg batch`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Where to write the scheduler's files (default: <out>/farm/<scheduler>).
    #[arg(long)]
    templates: Option<PathBuf>,
    /// CPU cores per shard, also its `omg batch --jobs`.
    #[arg(long, default_value_t = 4)]
    cpus: usize,
    /// Memory per shard in MiB (a shard peaks at about 273 MiB).
    #[arg(long, default_value_t = farm::DEFAULT_MEMORY_MIB)]
    memory: u64,
    /// The omg binary the nodes run (default: this one).
    #[arg(long)]
    omg: Option<PathBuf>,
    /// The text model folder the nodes read (default: OMG_TEXT_MODEL, then where
    /// scripts/setup.sh installs it).
    #[arg(long)]
    text_model: Option<PathBuf>,
    /// The job's name on the farm (default: omg-<job file stem>).
    #[arg(long)]
    name: Option<String>,
}

/// The schedulers `omg farm` writes for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Scheduler {
    /// Slurm: an sbatch array script, a merge script and submit.sh.
    Slurm,
    /// Open Job Description (AWS Deadline Cloud): a job template.
    Openjd,
}

impl Scheduler {
    fn folder(self) -> &'static str {
        match self {
            Scheduler::Slurm => "slurm",
            Scheduler::Openjd => "openjd",
        }
    }
}

/// Runs `omg farm`.
pub fn run(args: FarmArgs) -> anyhow::Result<()> {
    farm::check_sizes(args.shards, args.cpus, args.memory)?;
    let registry = species::builtin()?;
    let file = jobs::read(&args.job_file, &registry, &Layer::default())?;
    let out = absolute(&super::batch::output_folder(args.out.as_deref(), &file))?;
    let job_file = std::fs::canonicalize(&args.job_file)
        .with_context(|| format!("{}", args.job_file.display()))?;
    let omg = match &args.omg {
        Some(p) => absolute(p)?,
        None => std::env::current_exe().context("cannot tell where this omg binary is")?,
    };
    let text_model = absolute(&encoder::locate(args.text_model.as_deref())?)?;
    let stem = job_file
        .file_stem()
        .map_or("batch".into(), |s| s.to_string_lossy().into_owned());
    let plan = Plan {
        omg,
        job_file,
        out: out.clone(),
        text_model,
        shards: args.shards,
        cpus: args.cpus,
        memory_mib: args.memory,
        name: args.name.clone().unwrap_or_else(|| format!("omg-{stem}")),
        previews: file.tasks.iter().any(|t| t.settings.previews),
        command: command_line(),
    };
    let templates = match &args.templates {
        Some(t) => absolute(t)?,
        None => out.join("farm").join(args.scheduler.folder()),
    };
    let files = match args.scheduler {
        Scheduler::Slurm => slurm::files(&plan, &templates)?,
        Scheduler::Openjd => openjd::files(&plan)?,
    };
    for f in &files {
        let path = templates.join(&f.name);
        write_atomic(&path, f.text.as_bytes())?;
        if f.executable {
            executable(&path)?;
        }
    }
    let tasks = file.tasks.len();
    let per = tasks.div_ceil(plan.shards);
    eprintln!(
        "omg: {} tasks in {} shards (up to {per} each), {} cores and {} MiB per shard, into {}",
        tasks,
        plan.shards,
        plan.cpus,
        plan.memory_mib,
        out.display()
    );
    match args.scheduler {
        Scheduler::Slurm => {
            let logs = templates.join("logs");
            std::fs::create_dir_all(&logs).with_context(|| format!("{}", logs.display()))?;
            eprintln!(
                "omg: submit with: bash {}",
                templates.join("submit.sh").display()
            );
        }
        Scheduler::Openjd => {
            let t = templates.join(openjd::TEMPLATE);
            eprintln!(
                "omg: check with `openjd check {0}`; run here with `openjd run {0} -p file://{1} \
                 --step Merge --run-dependencies`; submit to Deadline Cloud with `deadline bundle \
                 submit {2}`",
                t.display(),
                templates.join(openjd::PARAMS).display(),
                templates.display()
            );
        }
    }
    for f in &files {
        println!("{}", templates.join(&f.name).display());
    }
    Ok(())
}

/// `path` made absolute against the current folder (not resolving links).
fn absolute(path: &Path) -> anyhow::Result<PathBuf> {
    std::path::absolute(path)
        .with_context(|| format!("{}: cannot make it absolute", path.display()))
}

/// This process's command line, for the files' header comments.
fn command_line() -> String {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let words: Vec<String> = args.iter().map(|a| farm::shell_quote(a)).collect();
    format!("omg {}", words.join(" "))
}

#[cfg(unix)]
fn executable(path: &Path) -> anyhow::Result<()> {
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755))
        .with_context(|| format!("{}", path.display()))
}

#[cfg(not(unix))]
fn executable(_: &Path) -> anyhow::Result<()> {
    Ok(())
}
