//! The dataset on disk: `index.json` (clips, windows, captions, splits), `motion.safetensors`
//! (per domain: `{domain}.rotations` f32 `[frames, joints, 4]` as x, y, z, w; `{domain}.root` f32
//! `[frames, 3]`; `{domain}.mean` / `{domain}.std` f32 `[joints + 1, 6]`) and the skeleton files
//! under `skeletons/`. Writing is deterministic: the same dataset gives the same bytes.

use std::fmt;
use std::path::Path;

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::io::atomic::write_atomic;
use crate::motion::skeleton_file::{self, SkeletonFile};
use crate::motion::{Clip, Skeleton};

use super::canonical::{self, FPS};
use super::split::Split;

/// The two motion domains of a dataset.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DomainKind {
    /// The animal captures (the species the model learns to animate).
    Animal,
    /// The human captures (the source of motion knowledge).
    Human,
}

impl DomainKind {
    /// Both, in storage order.
    pub const ALL: [DomainKind; 2] = [DomainKind::Animal, DomainKind::Human];

    /// `"animal"` or `"human"`: the name in files, window ids and tensor names.
    pub fn name(self) -> &'static str {
        match self {
            DomainKind::Animal => "animal",
            DomainKind::Human => "human",
        }
    }

    /// The domain called `name`, if any.
    pub fn of_name(name: &str) -> Option<DomainKind> {
        DomainKind::ALL.into_iter().find(|d| d.name() == name)
    }
}

impl fmt::Display for DomainKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One value per domain, serialised as `{"animal": …, "human": …}` (both required on read).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerDomain<T> {
    /// The animal domain's.
    pub animal: T,
    /// The human domain's.
    pub human: T,
}

impl<T> PerDomain<T> {
    /// Both values with their domain, in storage order.
    pub fn iter(&self) -> impl Iterator<Item = (DomainKind, &T)> {
        [
            (DomainKind::Animal, &self.animal),
            (DomainKind::Human, &self.human),
        ]
        .into_iter()
    }
}

impl<T> std::ops::Index<DomainKind> for PerDomain<T> {
    type Output = T;
    fn index(&self, kind: DomainKind) -> &T {
        match kind {
            DomainKind::Animal => &self.animal,
            DomainKind::Human => &self.human,
        }
    }
}

/// Version of the on-disk layout.
pub const VERSION: u32 = 1;

/// One clip in the index.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClipEntry {
    /// Clip name, unique in its domain.
    pub name: String,
    /// Source file name.
    pub source: String,
    /// Coarse label (splits are stratified by it).
    pub label: String,
    /// Style label, for human clips.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub style: Option<String>,
    /// Which split the clip (and every window of it) belongs to.
    pub split: Split,
    /// First frame of the clip in the domain's frame arrays.
    pub offset: usize,
    /// Number of frames (at 20 fps).
    pub frames: usize,
}

/// One training window in the index.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WindowEntry {
    /// `domain/clip/start`, e.g. `animal/D1_010_KAN01_002/0040`.
    pub id: String,
    /// Index of the clip in the domain's clip list.
    pub clip: usize,
    /// First frame within the clip.
    pub start: usize,
    /// Length in frames (40 to 196).
    pub len: usize,
    /// Detected actions (dog) or the content label (human).
    pub actions: Vec<String>,
    /// Captions, at least three.
    pub captions: Vec<String>,
}

/// One domain (animal or human) in the index.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DomainIndex {
    /// Name of the skeleton.
    pub skeleton: String,
    /// Total frames over all clips.
    pub frames: usize,
    /// The clips, in source order.
    pub clips: Vec<ClipEntry>,
    /// The windows, clip by clip.
    pub windows: Vec<WindowEntry>,
}

/// The whole index.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Index {
    /// Layout version ([`VERSION`]).
    pub version: u32,
    /// Frame rate of every clip.
    pub fps: f64,
    /// Both domains.
    pub domains: PerDomain<DomainIndex>,
}

/// One domain in memory: its skeleton, canonical clips and feature statistics.
#[derive(Clone, Debug)]
pub struct Domain {
    /// The skeleton file the clips are on.
    pub skeleton: SkeletonFile,
    /// Canonical clips, in index order.
    pub clips: Vec<Clip>,
    /// Mean of the model's input features, `[joints + 1][6]` (6D rotations, then root x, y, z, 0, 0, 0).
    pub mean: Vec<[f32; 6]>,
    /// Standard deviation of the same features (1 where a feature is constant).
    pub std: Vec<[f32; 6]>,
}

/// A dataset: the index plus each domain's motion.
#[derive(Clone, Debug)]
pub struct Dataset {
    /// Clips, windows, captions and splits.
    pub index: Index,
    /// Motion per domain.
    pub domains: PerDomain<Domain>,
}

impl Dataset {
    /// The index and the motion of domain `kind`.
    pub fn domain(&self, kind: DomainKind) -> (&DomainIndex, &Domain) {
        (&self.index.domains[kind], &self.domains[kind])
    }

    /// The window with `id`, as a re-centred clip of its own, with its skeleton and entry.
    pub fn window(&self, id: &str) -> Result<(&Skeleton, Clip, &WindowEntry)> {
        let domain_name = id.split('/').next().unwrap_or_default();
        let Some(kind) = DomainKind::of_name(domain_name) else {
            return Err(Error::Argument(format!(
                "window '{id}': unknown domain '{domain_name}' (expected animal/... or human/...)"
            )));
        };
        let (index, domain) = self.domain(kind);
        let entry = index.windows.iter().find(|w| w.id == id).ok_or_else(|| {
            let example = index.windows.first().map_or("", |w| w.id.as_str());
            Error::Argument(format!(
                "no window '{id}' in the dataset (ids look like '{example}')"
            ))
        })?;
        let skeleton = &domain.skeleton.skeleton;
        let clip = canonical::window(skeleton, &domain.clips[entry.clip], entry.start, entry.len)?;
        Ok((skeleton, clip, entry))
    }
}

fn f32_bytes(values: impl Iterator<Item = f64>) -> Vec<u8> {
    values.flat_map(|v| (v as f32).to_le_bytes()).collect()
}

/// Writes `dataset` into `dir` (created if missing), each file atomically.
pub fn write(dataset: &Dataset, dir: &Path) -> Result<()> {
    let mut tensors: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
    for (name, domain) in dataset.domains.iter() {
        let n = domain.skeleton.skeleton.len();
        let frames: usize = domain.clips.iter().map(Clip::frames).sum();
        let rot = f32_bytes(
            domain
                .clips
                .iter()
                .flat_map(|c| c.rotations().iter().flat_map(|q| q.to_array())),
        );
        let root = f32_bytes(
            domain
                .clips
                .iter()
                .flat_map(|c| c.root_translation().iter().flat_map(|t| t.to_array())),
        );
        let stat = |s: &[[f32; 6]]| {
            s.iter()
                .flatten()
                .flat_map(|v| v.to_le_bytes())
                .collect::<Vec<u8>>()
        };
        tensors.push((format!("{name}.rotations"), vec![frames, n, 4], rot));
        tensors.push((format!("{name}.root"), vec![frames, 3], root));
        tensors.push((format!("{name}.mean"), vec![n + 1, 6], stat(&domain.mean)));
        tensors.push((format!("{name}.std"), vec![n + 1, 6], stat(&domain.std)));
        let toml = skeleton_file::to_toml(&domain.skeleton);
        write_atomic(
            &dir.join("skeletons").join(format!("{name}.toml")),
            toml.as_bytes(),
        )?;
    }
    let views: Vec<(String, safetensors::tensor::TensorView)> = tensors
        .iter()
        .map(|(name, shape, data)| {
            let view =
                safetensors::tensor::TensorView::new(safetensors::Dtype::F32, shape.clone(), data)
                    .expect("shape matches data");
            (name.clone(), view)
        })
        .collect();
    let bytes = safetensors::serialize(views, None)
        .map_err(|e| Error::Argument(format!("cannot serialise dataset tensors: {e}")))?;
    write_atomic(&dir.join("motion.safetensors"), &bytes)?;
    let index = serde_json::to_vec_pretty(&dataset.index).expect("index serialises");
    write_atomic(&dir.join("index.json"), &index)
}

fn floats(
    st: &safetensors::SafeTensors,
    name: &str,
    shape: &[usize],
    path: &Path,
) -> Result<Vec<f32>> {
    let t = st
        .tensor(name)
        .map_err(|e| Error::invalid(path, format!("tensor '{name}': {e}")))?;
    if t.shape() != shape || t.dtype() != safetensors::Dtype::F32 {
        return Err(Error::invalid(
            path,
            format!(
                "tensor '{name}' has shape {:?} {:?} (expected F32 {shape:?})",
                t.shape(),
                t.dtype()
            ),
        ));
    }
    Ok(t.data()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect())
}

/// Reads a dataset written by [`write`].
pub fn read(dir: &Path) -> Result<Dataset> {
    let index_path = dir.join("index.json");
    let text = std::fs::read_to_string(&index_path).map_err(|e| Error::io(&index_path, e))?;
    let index: Index = serde_json::from_str(&text)
        .map_err(|e| Error::parse(&index_path, e.line(), e.to_string()))?;
    if index.version != VERSION || index.fps != FPS {
        return Err(Error::invalid(
            &index_path,
            format!("dataset version {} at {} fps (expected version {VERSION} at {FPS} fps); rebuild it with `omg data build`", index.version, index.fps),
        ));
    }
    let st_path = dir.join("motion.safetensors");
    let bytes = std::fs::read(&st_path).map_err(|e| Error::io(&st_path, e))?;
    let st = safetensors::SafeTensors::deserialize(&bytes)
        .map_err(|e| Error::invalid(&st_path, e.to_string()))?;
    let read_domain = |name: DomainKind, di: &DomainIndex| -> Result<Domain> {
        let skel_path = dir.join("skeletons").join(format!("{name}.toml"));
        let skeleton = skeleton_file::load(&skel_path)?;
        let n = skeleton.skeleton.len();
        let rot = floats(
            &st,
            &format!("{name}.rotations"),
            &[di.frames, n, 4],
            &st_path,
        )?;
        let root = floats(&st, &format!("{name}.root"), &[di.frames, 3], &st_path)?;
        let stat = |which: &str| -> Result<Vec<[f32; 6]>> {
            let v = floats(&st, &format!("{name}.{which}"), &[n + 1, 6], &st_path)?;
            Ok(v.chunks_exact(6)
                .map(|c| c.try_into().expect("six"))
                .collect())
        };
        let (mean, std) = (stat("mean")?, stat("std")?);
        let mut clips = Vec::with_capacity(di.clips.len());
        for c in &di.clips {
            let (a, b) = (c.offset, c.offset + c.frames);
            if b > di.frames {
                return Err(Error::invalid(
                    &index_path,
                    format!("clip '{}' runs past the stored frames", c.name),
                ));
            }
            let rotations = rot[a * n * 4..b * n * 4]
                .chunks_exact(4)
                .map(|q| DQuat::from_xyzw(q[0] as f64, q[1] as f64, q[2] as f64, q[3] as f64))
                .collect();
            let roots = root[a * 3..b * 3]
                .chunks_exact(3)
                .map(|t| DVec3::new(t[0] as f64, t[1] as f64, t[2] as f64))
                .collect();
            clips.push(Clip::new(index.fps, n, roots, rotations)?);
        }
        Ok(Domain {
            skeleton,
            clips,
            mean,
            std,
        })
    };
    let domains = PerDomain {
        animal: read_domain(DomainKind::Animal, &index.domains.animal)?,
        human: read_domain(DomainKind::Human, &index.domains.human)?,
    };
    Ok(Dataset { index, domains })
}
