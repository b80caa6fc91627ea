//! A checkpoint's motion libraries as generation reads them (`<domain>-library.json` and
//! `.safetensors`, written by [`crate::model::library::write`]): windows, caption embeddings and
//! cues, latents, root tracks, limb and head heights, captured animal motion. Ranking them
//! against a prompt is [`super::retrieval`]'s.

use std::path::Path;

use glam::{DQuat, DVec3};

use crate::data::canonical;
use crate::error::{Error, Result};
use crate::model::library::{motion_width, Entry};
use crate::motion::skeleton::PRIMAL_SLOTS;
use crate::motion::{Clip, Skeleton};
use crate::text::cues::{cues, Cues};

/// One motion library of a checkpoint (human or animal).
pub struct Library {
    /// Windows with their captions.
    pub entries: Vec<Entry>,
    /// Each entry's captions' cues, in [`Entry::captions`] order.
    pub(super) cues: Vec<Vec<Cues>>,
    /// Caption embeddings, `captions × dim`, row-major.
    pub(super) embeddings: Vec<f32>,
    /// Width of an embedding.
    pub(super) dim: usize,
    /// Latents, `latent frames × 7 × latent_dim`, row-major.
    pub(super) latents: Vec<f32>,
    /// Width of a primal slot of the latent.
    pub(super) latent_dim: usize,
    /// Root tracks, `frames × 4` (x, z, heading, height), row-major; empty in older libraries.
    pub(super) tracks: Vec<f32>,
    /// Limb-end heights, `frames × 4` (÷ standing height), row-major; empty in older libraries.
    pub(super) limbs: Vec<f32>,
    /// Head heights, `frames` (÷ standing height, rows of `tracks`); empty in older libraries.
    pub(super) heads: Vec<f32>,
    /// Captured motion, `rows × width` (see [`crate::model::library::motion_width`]); empty
    /// in the human library and older libraries.
    pub(super) motion: Vec<f32>,
    /// Floats per `motion` row.
    pub(super) motion_width: usize,
}

impl Library {
    /// A library with no entries.
    pub fn empty(latent_dim: usize) -> Library {
        Library {
            entries: Vec::new(),
            cues: Vec::new(),
            embeddings: Vec::new(),
            dim: 0,
            latents: Vec::new(),
            latent_dim,
            tracks: Vec::new(),
            limbs: Vec::new(),
            heads: Vec::new(),
            motion: Vec::new(),
            motion_width: 0,
        }
    }

    /// Keeps only the windows `keep` accepts (their data stays in place, unreachable).
    pub fn retain(&mut self, keep: impl Fn(&Entry) -> bool) {
        let (entries, cues) = std::mem::take(&mut self.entries)
            .into_iter()
            .zip(std::mem::take(&mut self.cues))
            .filter(|(e, _)| keep(e))
            .unzip();
        (self.entries, self.cues) = (entries, cues);
    }

    /// A library from the bytes of `<domain>-library.json` and `<domain>-library.safetensors`.
    pub fn parse(
        json: &[u8],
        json_path: &Path,
        tensors: &[u8],
        tensors_path: &Path,
        latent_dim: usize,
    ) -> Result<Library> {
        let entries: Vec<Entry> = serde_json::from_slice(json)
            .map_err(|e| Error::invalid(json_path, format!("bad library index: {e}")))?;
        let map = candle_core::safetensors::load_buffer(tensors, &crate::model::device())
            .map_err(|e| Error::invalid(tensors_path, format!("not a safetensors file: {e}")))?;
        let get = |name: &str| -> Result<(Vec<usize>, Vec<f32>)> {
            let t = map
                .get(name)
                .ok_or_else(|| Error::invalid(tensors_path, format!("no tensor '{name}'")))?;
            let v = t
                .flatten_all()
                .and_then(|t| t.to_vec1())
                .map_err(|e| Error::invalid(tensors_path, format!("'{name}': {e}")))?;
            Ok((t.dims().to_vec(), v))
        };
        let (edims, embeddings) = get("embeddings")?;
        let (ldims, latents) = get("latents")?;
        let (tdims, tracks) = match map.contains_key("tracks") {
            true => get("tracks")?,
            false => (vec![0, 4], Vec::new()),
        };
        if !tracks.is_empty() && (tdims.len() != 2 || tdims[1] != 4) {
            return Err(Error::invalid(
                tensors_path,
                format!("tracks {tdims:?} are not (frames, 4): x, z, heading, height"),
            ));
        }
        let (bdims, limbs) = match map.contains_key("limbs") {
            true => get("limbs")?,
            false => (vec![0, 4], Vec::new()),
        };
        if !limbs.is_empty() && (bdims.len() != 2 || bdims[1] != 4 || bdims[0] != tdims[0]) {
            return Err(Error::invalid(
                tensors_path,
                format!("limbs {bdims:?} do not fit tracks {tdims:?}"),
            ));
        }
        let (hdims, heads) = match map.contains_key("heads") {
            true => get("heads")?,
            false => (vec![0], Vec::new()),
        };
        if !heads.is_empty() && (hdims.len() != 1 || hdims[0] != tdims[0]) {
            return Err(Error::invalid(
                tensors_path,
                format!("heads {hdims:?} do not fit tracks {tdims:?}"),
            ));
        }
        let (mdims, motion) = match map.contains_key("motion") {
            true => get("motion")?,
            false => (vec![0, 0], Vec::new()),
        };
        if mdims.len() != 2 || (!motion.is_empty() && (mdims[1] - 3) % 4 != 0) {
            return Err(Error::invalid(
                tensors_path,
                format!("motion {mdims:?} is not (frames, 3 + 4 × joints)"),
            ));
        }
        if ldims.len() != 3
            || ldims[1] != PRIMAL_SLOTS
            || ldims[2] != latent_dim
            || edims.len() != 2
        {
            return Err(Error::invalid(
                tensors_path,
                format!(
                    "latents {ldims:?} / embeddings {edims:?} do not fit a latent of {PRIMAL_SLOTS} × {latent_dim}"
                ),
            ));
        }
        for e in &entries {
            let track_out = e
                .track
                .is_some_and(|t| tdims.len() != 2 || t + e.frames > tdims[0]);
            let motion_out = e.motion.is_some_and(|m| m + e.frames > mdims[0]);
            if e.offset + e.latent_frames > ldims[0]
                || e.rows.iter().any(|&r| r >= edims[0])
                || track_out
                || motion_out
            {
                return Err(Error::invalid(
                    json_path,
                    format!("entry '{}' points outside the library tensors", e.id),
                ));
            }
        }
        let mut library = Library {
            entries,
            cues: Vec::new(),
            embeddings,
            dim: edims[1],
            latents,
            latent_dim,
            tracks,
            limbs,
            heads,
            motion,
            motion_width: mdims[1],
        };
        library.cues = (0..library.entries.len())
            .map(|i| {
                library.entries[i]
                    .captions
                    .iter()
                    .map(|c| {
                        let mut c = cues(c);
                        c.side = c.side.or_else(|| library.motion_side(i, &c));
                        c
                    })
                    .collect()
            })
            .collect();
        Ok(library)
    }

    /// The root track of entry `i` from frame `start`, `(x, z, heading, height)` per frame (see
    /// [`crate::data::tracks::track`]), if the library has tracks.
    pub fn track(&self, i: usize, start: usize) -> Option<Vec<[f32; 4]>> {
        self.rows(&self.tracks, i, start)
    }

    /// The limb-end heights of entry `i` from frame `start` (see
    /// [`crate::data::tracks::limb_heights`]), if the library has them.
    pub fn limbs(&self, i: usize, start: usize) -> Option<Vec<[f32; 4]>> {
        self.rows(&self.limbs, i, start)
    }

    /// The head heights of entry `i` from frame `start` (see
    /// [`crate::data::tracks::head_heights`]), if the library has them.
    pub fn heads(&self, i: usize, start: usize) -> Option<Vec<f32>> {
        let e = &self.entries[i];
        let t = e.track.filter(|_| !self.heads.is_empty())?;
        Some(self.heads[t + start.min(e.frames)..t + e.frames].to_vec())
    }

    /// Entry `i`'s captured motion, frames `start..start + frames` (20 fps, clamped to the
    /// window), as a clip on `skeleton` (the library's own domain skeleton) re-centred like a
    /// training window (first root at the x/z origin facing +Z); `None` when the library keeps
    /// no captured motion for it.
    pub fn captured(
        &self,
        i: usize,
        start: usize,
        frames: usize,
        skeleton: &Skeleton,
    ) -> Option<Result<Clip>> {
        let e = &self.entries[i];
        let first = e.motion.filter(|_| !self.motion.is_empty())?;
        let start = start.min(e.frames.saturating_sub(1));
        let n = frames.min(e.frames - start).max(1);
        Some(self.captured_rows(first + start, n, skeleton))
    }

    /// Rows `row..row + frames` of the captured motion table as a clip on `skeleton`,
    /// re-centred like a training window (see [`Library::captured`]).
    pub fn captured_rows(&self, row: usize, frames: usize, skeleton: &Skeleton) -> Result<Clip> {
        let joints = skeleton.len();
        if self.motion_width != motion_width(joints) {
            return Err(Error::Argument(format!(
                "the library's captured motion has {} floats a frame, a {joints}-joint skeleton needs {}",
                self.motion_width,
                motion_width(joints)
            )));
        }
        let rows_total = self.motion.len() / self.motion_width.max(1);
        let n = frames.min(rows_total.saturating_sub(row)).max(1);
        if row + n > rows_total {
            return Err(Error::Argument(format!(
                "captured rows {row}..{} are outside the library's {rows_total}",
                row + n
            )));
        }
        let rows = &self.motion[row * self.motion_width..(row + n) * self.motion_width];
        let mut root = Vec::with_capacity(n);
        let mut rotations = Vec::with_capacity(n * joints);
        for r in rows.chunks_exact(self.motion_width) {
            root.push(DVec3::new(r[0] as f64, r[1] as f64, r[2] as f64));
            rotations.extend(r[3..].chunks_exact(4).map(|q| {
                DQuat::from_xyzw(q[0] as f64, q[1] as f64, q[2] as f64, q[3] as f64).normalize()
            }));
        }
        Clip::new(canonical::FPS, joints, root, rotations)
            .and_then(|c| canonical::window(skeleton, &c, 0, n))
    }

    /// The captured clips the windows come from, each once: `(clip id, first row, rows)` of the
    /// captured motion table, in library order (windows of one clip share its rows).
    pub fn captured_clips(&self) -> Vec<(String, usize, usize)> {
        let mut out: Vec<(String, usize, usize)> = Vec::new();
        for e in &self.entries {
            let Some(row) = e.motion.filter(|_| !self.motion.is_empty()) else {
                continue;
            };
            let clip = e.id.rsplit_once('/').map_or(e.id.as_str(), |(c, _)| c);
            match out.iter_mut().find(|(id, ..)| id == clip) {
                Some((_, first, rows)) => {
                    let end = (*first + *rows).max(row + e.frames);
                    *first = (*first).min(row);
                    *rows = end - *first;
                }
                None => out.push((clip.to_string(), row, e.frames)),
            }
        }
        out
    }

    /// Entry `i`'s rows of a per-frame table of 4 columns, from frame `start`.
    fn rows(&self, table: &[f32], i: usize, start: usize) -> Option<Vec<[f32; 4]>> {
        let e = &self.entries[i];
        let t = e.track.filter(|_| !table.is_empty())?;
        let rows = &table[(t + start.min(e.frames)) * 4..(t + e.frames) * 4];
        Some(
            rows.chunks_exact(4)
                .map(|r| [r[0], r[1], r[2], r[3]])
                .collect(),
        )
    }

    /// The latent of entry `i`: `latent_frames × 7 × latent_dim` floats.
    pub fn latent(&self, i: usize) -> &[f32] {
        let e = &self.entries[i];
        let frame = PRIMAL_SLOTS * self.latent_dim;
        &self.latents[e.offset * frame..(e.offset + e.latent_frames) * frame]
    }
}
