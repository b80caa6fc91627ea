//! `omg data build`: source captures → canonical clips → windows with captions → splits and
//! statistics → a [`Dataset`]. Clips are processed in parallel and collected in source order, so
//! the result does not depend on the thread count.

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::io::bvh::{self, ReadOptions};
use crate::motion::skeleton_file::SkeletonFile;
use crate::motion::Clip;

use super::canonical::{self, WindowSpec, FPS};
use super::caption;
use super::detect::{self, Action};
use super::features::Stats;
use super::rig;
use super::source::{self, SourceClip};
use super::split::{fnv1a, test_split, Split};
use super::store::{
    ClipEntry, Dataset, Domain, DomainIndex, DomainKind, Index, PerDomain, WindowEntry, VERSION,
};

/// Which captioner a domain uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// Dog-topology animals: captions from the motion, refined by clip labels.
    Animal,
    /// Bandai-layout humans: captions from content × style labels.
    Human,
}

/// One domain's source.
#[derive(Clone, Debug)]
pub struct DomainSource {
    /// Folder of captures.
    pub dir: PathBuf,
    /// The skeleton file the captures import onto.
    pub skeleton: SkeletonFile,
    /// Length factor to metres (0.01 for centimetres).
    pub scale: f64,
    /// How clips are cut into windows.
    pub windows: WindowSpec,
    /// Captioner.
    pub kind: Kind,
}

impl DomainSource {
    /// Dog-rig captures in `dir` on `skeleton` (lengths × `scale`), with the default windows.
    pub fn animal(dir: PathBuf, skeleton: SkeletonFile, scale: f64) -> DomainSource {
        DomainSource {
            dir,
            skeleton,
            scale,
            windows: ANIMAL_WINDOWS,
            kind: Kind::Animal,
        }
    }

    /// Bandai-layout human captures in `dir` on `skeleton`, with the default windows.
    pub fn human(dir: PathBuf, skeleton: SkeletonFile, scale: f64) -> DomainSource {
        DomainSource {
            dir,
            skeleton,
            scale,
            windows: HUMAN_WINDOWS,
            kind: Kind::Human,
        }
    }

    /// The shared data's two folders (`dog-mann/`, `human-bandai/` under `data`) on the
    /// built-in skeletons, in centimetres.
    pub fn shared(data: &std::path::Path) -> Result<(DomainSource, DomainSource)> {
        use crate::motion::skeleton_file::builtin;
        Ok((
            DomainSource::animal(data.join("dog-mann"), builtin("dog-mann")?, 0.01),
            DomainSource::human(data.join("human-bandai"), builtin("human-bandai")?, 0.01),
        ))
    }
}

/// Default windows for dog captures: 6 s, a new one every 1.5 s.
pub const ANIMAL_WINDOWS: WindowSpec = WindowSpec {
    length: 120,
    stride: 30,
};

/// Default windows for human captures: up to 9.8 s (most Bandai clips are one window), stride 2 s.
pub const HUMAN_WINDOWS: WindowSpec = WindowSpec {
    length: 196,
    stride: 40,
};

/// A built dataset and the problems skipped on the way.
#[derive(Debug)]
pub struct Built {
    /// The dataset.
    pub dataset: Dataset,
    /// One line per skipped file or label (only with `skip_bad`).
    pub warnings: Vec<String>,
    /// Clips shorter than the shortest window, which give no windows.
    pub too_short: Vec<PathBuf>,
}

struct Processed {
    clip: Clip,
    windows: Vec<WindowEntry>,
}

/// Fraction of window `start..start+len` (frames at 20 fps) inside the label span.
fn label_cover(trim: (Option<f64>, Option<f64>), start: usize, len: usize) -> f64 {
    let (a, b) = (start as f64 / FPS, (start + len) as f64 / FPS);
    let lo = trim.0.unwrap_or(0.0).max(a);
    let hi = trim.1.unwrap_or(f64::INFINITY).min(b);
    ((hi - lo) / (b - a)).max(0.0)
}

fn process(src: &SourceClip, domain: &DomainSource, name: &str) -> Result<Processed> {
    let file = bvh::read(
        &src.path,
        ReadOptions {
            keep_translations: true,
        },
    )?;
    let skeleton = &domain.skeleton.skeleton;
    let clip = rig::import(&file, domain.scale, &domain.skeleton)
        .map_err(|e| Error::invalid(&src.path, e.to_string()))?;
    let clip = canonical::canonicalize(skeleton, &clip)?;
    let mut windows = Vec::new();
    for (start, len) in canonical::window_ranges(clip.frames(), domain.windows) {
        let id = format!("{name}/{}/{start:04}", src.name);
        let seed = fnv1a(&id);
        let (actions, captions) = match domain.kind {
            Kind::Human => {
                let style = src.style.as_deref().unwrap_or("normal");
                if !caption::known_human_labels(&src.label, style) {
                    return Err(Error::invalid(
                        &src.path,
                        format!("no captions for content '{}' × style '{style}'", src.label),
                    ));
                }
                (
                    vec![src.label.clone()],
                    caption::human(&src.label, style, seed),
                )
            }
            Kind::Animal => {
                let w = canonical::window(skeleton, &clip, start, len)?;
                let found: Vec<Action> = detect::detect(skeleton, &w);
                let label =
                    (label_cover(src.trim, start, len) >= 0.5).then_some(src.label.as_str());
                let names = found.iter().map(|a| a.name().to_string()).collect();
                (names, caption::dog(&found, label, seed))
            }
        };
        windows.push(WindowEntry {
            id,
            clip: 0,
            start,
            len,
            actions,
            captions,
        });
    }
    Ok(Processed { clip, windows })
}

fn build_domain(
    name: &str,
    domain: &DomainSource,
    skip_bad: bool,
    warnings: &mut Vec<String>,
    too_short: &mut Vec<PathBuf>,
    progress: &(dyn Fn(&str, usize, usize) + Sync),
) -> Result<(DomainIndex, Domain)> {
    let sources = match domain.kind {
        Kind::Animal => source::animal(&domain.dir, skip_bad, warnings)?,
        Kind::Human => source::bandai(&domain.dir)?,
    };
    let done = AtomicUsize::new(0);
    let total = sources.len();
    let results: Vec<Result<Processed>> = sources
        .par_iter()
        .map(|s| {
            let r = process(s, domain, name);
            progress(name, done.fetch_add(1, Ordering::Relaxed) + 1, total);
            r
        })
        .collect();
    let mut kept: Vec<(&SourceClip, Processed)> = Vec::new();
    for (s, r) in sources.iter().zip(results) {
        match r {
            Ok(p) if p.windows.is_empty() => too_short.push(s.path.clone()),
            Ok(p) => kept.push((s, p)),
            Err(e) if skip_bad => warnings.push(format!("skipped {e}")),
            Err(e) => return Err(e),
        }
    }
    let pairs: Vec<(&str, &str)> = kept
        .iter()
        .map(|(s, _)| (s.name.as_str(), s.label.as_str()))
        .collect();
    let test = test_split(&pairs);
    let n = domain.skeleton.skeleton.len();
    let mut stats = Stats::new(n + 1);
    let (mut clips, mut entries, mut windows) = (Vec::new(), Vec::new(), Vec::new());
    let mut offset = 0;
    for (i, ((s, p), is_test)) in kept.into_iter().zip(test).enumerate() {
        let frames = p.clip.frames();
        entries.push(ClipEntry {
            name: s.name.clone(),
            source: s
                .path
                .file_name()
                .unwrap_or_default()
                .to_string_lossy()
                .into_owned(),
            label: s.label.clone(),
            style: s.style.clone(),
            split: if is_test { Split::Test } else { Split::Train },
            offset,
            frames,
        });
        offset += frames;
        for mut w in p.windows {
            if !is_test {
                let clip = canonical::window(&domain.skeleton.skeleton, &p.clip, w.start, w.len)?;
                stats.add_clip(&clip);
            }
            w.clip = i;
            windows.push(w);
        }
        clips.push(p.clip);
    }
    let (mean, std) = stats.finish();
    let index = DomainIndex {
        skeleton: domain.skeleton.skeleton.name().to_string(),
        frames: offset,
        clips: entries,
        windows,
    };
    let data = Domain {
        skeleton: domain.skeleton.clone(),
        clips,
        mean,
        std,
    };
    Ok((index, data))
}

/// Builds the dataset from the animal and human sources. `progress(domain, done, total)` is called
/// after each clip (from worker threads).
pub fn build(
    animal: &DomainSource,
    human: &DomainSource,
    skip_bad: bool,
    progress: &(dyn Fn(&str, usize, usize) + Sync),
) -> Result<Built> {
    let mut warnings = Vec::new();
    let mut too_short = Vec::new();
    let mut one = |kind: DomainKind, src| {
        build_domain(
            kind.name(),
            src,
            skip_bad,
            &mut warnings,
            &mut too_short,
            progress,
        )
    };
    let (animal_index, animal) = one(DomainKind::Animal, animal)?;
    let (human_index, human) = one(DomainKind::Human, human)?;
    Ok(Built {
        dataset: Dataset {
            index: Index {
                version: VERSION,
                fps: FPS,
                domains: PerDomain {
                    animal: animal_index,
                    human: human_index,
                },
            },
            domains: PerDomain { animal, human },
        },
        warnings,
        too_short,
    })
}
