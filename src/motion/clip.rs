//! The clip: a uniformly sampled animation of one skeleton.
//!
//! A [`Clip`] holds, for `frames` frames at `fps`: the root's local translation, every joint's local
//! rotation (relative to its parent, as unit quaternions) and, optionally, per-frame local
//! translations of non-root joints whose offsets are animated (kept from BVH position channels).
//! Frame `i` is at time `i / fps` seconds.

use glam::{DQuat, DVec3};

use crate::error::{Error, Result};
use crate::motion::skeleton::{JointId, Skeleton};

/// An animation of a skeleton with `joints` joints.
#[derive(Clone, Debug, PartialEq)]
pub struct Clip {
    fps: f64,
    joints: usize,
    root_translation: Vec<DVec3>,
    rotations: Vec<DQuat>,
    animated_offsets: Vec<Option<Vec<DVec3>>>,
}

impl Clip {
    /// Builds a clip. `root_translation` has one entry per frame; `rotations` holds
    /// `frames × joints` local rotations, frame-major. Rotations are normalised.
    pub fn new(
        fps: f64,
        joints: usize,
        root_translation: Vec<DVec3>,
        rotations: Vec<DQuat>,
    ) -> Result<Clip> {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(Error::Clip(format!(
                "fps must be a positive number, got {fps}"
            )));
        }
        let frames = root_translation.len();
        if frames == 0 {
            return Err(Error::Clip("a clip needs at least one frame".into()));
        }
        if rotations.len() != frames * joints {
            return Err(Error::Clip(format!(
                "expected {frames} frames × {joints} joints = {} rotations, got {}",
                frames * joints,
                rotations.len()
            )));
        }
        let bad = root_translation.iter().any(|t| !t.is_finite())
            || rotations
                .iter()
                .any(|q| !q.is_finite() || q.length() < 1e-9);
        if bad {
            return Err(Error::Clip(
                "non-finite or zero rotation or translation".into(),
            ));
        }
        Ok(Clip {
            fps,
            joints,
            root_translation,
            rotations: rotations.into_iter().map(DQuat::normalize).collect(),
            animated_offsets: vec![None; joints],
        })
    }

    /// A clip that holds the rest pose for `frames` frames, the root at `root`.
    pub fn rest(skeleton: &Skeleton, fps: f64, frames: usize, root: DVec3) -> Result<Clip> {
        Clip::new(
            fps,
            skeleton.len(),
            vec![root; frames],
            vec![DQuat::IDENTITY; frames * skeleton.len()],
        )
    }

    /// Animates the local translation of non-root joint `joint` (one entry per frame).
    pub fn set_animated_offset(&mut self, joint: JointId, track: Vec<DVec3>) -> Result<()> {
        if joint.0 == 0 || joint.0 >= self.joints {
            return Err(Error::Clip(format!(
                "joint {} cannot carry an offset track",
                joint.0
            )));
        }
        if track.len() != self.frames() || track.iter().any(|t| !t.is_finite()) {
            return Err(Error::Clip(format!(
                "offset track of joint {} needs {} finite entries",
                joint.0,
                self.frames()
            )));
        }
        self.animated_offsets[joint.0] = Some(track);
        Ok(())
    }

    /// Frames per second.
    pub fn fps(&self) -> f64 {
        self.fps
    }

    /// Number of frames (at least 1).
    pub fn frames(&self) -> usize {
        self.root_translation.len()
    }

    /// Number of joints per frame.
    pub fn joint_count(&self) -> usize {
        self.joints
    }

    /// Duration in seconds from the first to the last frame: `(frames − 1) / fps`.
    pub fn duration(&self) -> f64 {
        (self.frames() - 1) as f64 / self.fps
    }

    /// Root translation of every frame, metres.
    pub fn root_translation(&self) -> &[DVec3] {
        &self.root_translation
    }

    /// Local rotations of frame `frame`, one per joint.
    pub fn pose(&self, frame: usize) -> &[DQuat] {
        &self.rotations[frame * self.joints..(frame + 1) * self.joints]
    }

    /// All local rotations, frame-major (`frames × joints`).
    pub fn rotations(&self) -> &[DQuat] {
        &self.rotations
    }

    /// The offset track of `joint`, if its offset is animated.
    pub fn animated_offset(&self, joint: JointId) -> Option<&[DVec3]> {
        self.animated_offsets[joint.0].as_deref()
    }

    /// Whether `joint`'s local translation changes over the clip (the root, or a kept track).
    pub fn has_translation_track(&self, joint: JointId) -> bool {
        joint.0 == 0 || self.animated_offsets[joint.0].is_some()
    }

    /// Local translation of `joint` at `frame`: the root translation, a kept track, or the
    /// skeleton's rest offset.
    pub fn local_translation(&self, skeleton: &Skeleton, frame: usize, joint: JointId) -> DVec3 {
        if joint.0 == 0 {
            return self.root_translation[frame];
        }
        match &self.animated_offsets[joint.0] {
            Some(track) => track[frame],
            None => skeleton.joint(joint).offset,
        }
    }

    /// Checks that the clip animates `skeleton` (same joint count).
    pub fn check_fits(&self, skeleton: &Skeleton) -> Result<()> {
        if self.joints != skeleton.len() {
            return Err(Error::Clip(format!(
                "clip has {} joints but skeleton '{}' has {}",
                self.joints,
                skeleton.name(),
                skeleton.len()
            )));
        }
        Ok(())
    }

    /// The same clip with every length multiplied by `factor`.
    pub fn scaled(&self, factor: f64) -> Clip {
        let mut out = self.clone();
        for t in &mut out.root_translation {
            *t *= factor;
        }
        for track in out.animated_offsets.iter_mut().flatten() {
            for t in track {
                *t *= factor;
            }
        }
        out
    }

    /// Frames `range` of the clip (clamped to its frames, at least one) as a clip of their own.
    pub fn frames_in(&self, range: std::ops::Range<usize>) -> Clip {
        let n = self.frames();
        let a = range.start.min(n - 1);
        let b = range.end.clamp(a + 1, n);
        let j = self.joints;
        Clip {
            fps: self.fps,
            joints: j,
            root_translation: self.root_translation[a..b].to_vec(),
            rotations: self.rotations[a * j..b * j].to_vec(),
            animated_offsets: self
                .animated_offsets
                .iter()
                .map(|t| t.as_ref().map(|t| t[a..b].to_vec()))
                .collect(),
        }
    }

    /// Assembles a clip from parts already checked by a sibling module (resampling).
    pub(crate) fn from_parts(
        fps: f64,
        joints: usize,
        root_translation: Vec<DVec3>,
        rotations: Vec<DQuat>,
        animated_offsets: Vec<Option<Vec<DVec3>>>,
    ) -> Clip {
        debug_assert_eq!(rotations.len(), root_translation.len() * joints);
        Clip {
            fps,
            joints,
            root_translation,
            rotations,
            animated_offsets,
        }
    }

    /// This clip with its local rotations replaced by `rotations` (`frames × joints`, unit
    /// quaternions, as [`Clip::rotations`]); root path and offset tracks kept.
    pub(crate) fn with_rotations(&self, rotations: Vec<DQuat>) -> Clip {
        debug_assert_eq!(rotations.len(), self.rotations.len());
        Clip {
            rotations,
            ..self.clone()
        }
    }

    /// All offset tracks, one entry per joint.
    pub(crate) fn animated_offsets(&self) -> &[Option<Vec<DVec3>>] {
        &self.animated_offsets
    }
}
