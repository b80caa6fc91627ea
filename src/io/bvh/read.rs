//! BVH reader: any channel layout, any rotation order per joint, End Sites, tabs or spaces, CRLF.
//!
//! Position channels of the root give its translation. Position channels of other joints replace
//! their OFFSET; when they are constant over the clip (every component within 1e-4 file units of
//! its mean) they are folded into the offset, otherwise they are an error unless
//! [`ReadOptions::keep_translations`] is set, which keeps them as per-frame offset tracks.

use std::path::Path;

use glam::{DQuat, DVec3};

use crate::error::{Error, Result};
use crate::motion::repose::drop_root;
use crate::motion::rotation::{Axis, EulerOrder};
use crate::motion::skeleton::{Joint, JointId, Skeleton};
use crate::motion::Clip;

/// Most joints a BVH file may have (real rigs, fingers and face included, stay far below).
pub const MAX_JOINTS: usize = 2048;

/// Deepest JOINT nesting a BVH file may have, root included.
pub const MAX_DEPTH: usize = 256;

/// Largest magnitude of a number in a BVH file (offsets, channel values): beyond it the
/// positions of a long chain overflow. The same as a skeleton's own limit.
pub const MAX_MAGNITUDE: f64 = crate::motion::skeleton::MAX_OFFSET;

/// Fastest frame rate a BVH file may give (`1 / Frame Time`), frames per second.
pub const MAX_FILE_FPS: f64 = 10_000.0;

/// Slowest frame rate a BVH file may give, frames per second.
pub const MIN_FILE_FPS: f64 = 0.1;

/// How position channels of non-root joints that move are treated.
#[derive(Clone, Copy, Debug, Default)]
pub struct ReadOptions {
    /// Keep moving position channels of non-root joints as offset tracks instead of failing.
    pub keep_translations: bool,
}

/// A BVH file read into the data model.
#[derive(Clone, Debug)]
pub struct BvhFile {
    /// The hierarchy; its root offset is the file's root OFFSET.
    pub skeleton: Skeleton,
    /// The motion, in file units.
    pub clip: Clip,
    /// Per joint, its rotation order when it has exactly three rotation channels.
    pub orders: Vec<Option<EulerOrder>>,
    /// Non-root joints whose constant position channels were folded into their offset.
    pub folded: Vec<JointId>,
    /// Non-root joints whose moving position channels were kept as offset tracks.
    pub kept: Vec<JointId>,
    /// The file's root when it was a translation-only dummy whose one child carries the motion
    /// (a common capture layout: a still `joint_Root` above a moving `Hips`): the child is the
    /// root here, with the dummy's offset and translation added to its own.
    pub dropped_root: Option<String>,
    /// `1 / Frame Time` as written in the file, before snapping to a whole number.
    pub file_fps: f64,
}

/// Largest deviation from the mean, in file units, for position channels to count as constant.
pub const CONSTANT_TOLERANCE: f64 = 1e-4;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Channel {
    Position(Axis),
    Rotation(Axis),
}

impl Channel {
    fn parse(token: &str) -> Option<Channel> {
        let lower = token.to_ascii_lowercase();
        let axis = match lower.as_bytes().first()? {
            b'x' => Axis::X,
            b'y' => Axis::Y,
            b'z' => Axis::Z,
            _ => return None,
        };
        match &lower[1..] {
            "position" => Some(Channel::Position(axis)),
            "rotation" => Some(Channel::Rotation(axis)),
            _ => None,
        }
    }

    fn name(self) -> String {
        match self {
            Channel::Position(a) => format!("{}position", a.letter()),
            Channel::Rotation(a) => format!("{}rotation", a.letter()),
        }
    }
}

struct RawJoint {
    name: String,
    parent: Option<usize>,
    offset: DVec3,
    channels: Vec<Channel>,
    channels_line: usize,
    end_site: Option<DVec3>,
}

/// Whitespace tokens with their 1-based line numbers.
struct Lexer<'a> {
    lines: Vec<&'a str>,
    line: usize,
    rest: std::str::SplitAsciiWhitespace<'a>,
}

impl<'a> Lexer<'a> {
    fn new(text: &'a str) -> Lexer<'a> {
        Lexer {
            lines: text.split('\n').collect(),
            line: 0,
            rest: "".split_ascii_whitespace(),
        }
    }

    /// Next token and its line.
    fn next(&mut self) -> Option<(usize, &'a str)> {
        loop {
            if let Some(t) = self.rest.next() {
                return Some((self.line, t));
            }
            if self.line >= self.lines.len() {
                return None;
            }
            self.rest = self.lines[self.line].split_ascii_whitespace();
            self.line += 1;
        }
    }

    /// The remaining tokens of the current line.
    fn rest_of_line(&mut self) -> Vec<&'a str> {
        self.rest.by_ref().collect()
    }

    /// Lines after the current one, with their 1-based numbers.
    fn remaining_lines(&self) -> impl Iterator<Item = (usize, &'a str)> + '_ {
        self.lines[self.line..]
            .iter()
            .enumerate()
            .map(move |(i, l)| (self.line + i + 1, *l))
    }
}

struct Parser<'a> {
    lex: Lexer<'a>,
    path: &'a Path,
    joints: Vec<RawJoint>,
}

impl<'a> Parser<'a> {
    fn err(&self, line: usize, message: impl Into<String>) -> Error {
        Error::parse(self.path, line.max(1), message)
    }

    fn token(&mut self, expected: &str) -> Result<(usize, &'a str)> {
        let last = self.lex.line;
        self.lex.next().ok_or_else(|| {
            self.err(
                last,
                format!("file ends early: expected {expected} (truncated file?)"),
            )
        })
    }

    fn expect(&mut self, word: &str) -> Result<usize> {
        let (line, t) = self.token(&format!("'{word}'"))?;
        if t != word {
            return Err(self.err(line, format!("expected '{word}', found '{t}'")));
        }
        Ok(line)
    }

    fn number(&mut self, what: &str) -> Result<f64> {
        let (line, t) = self.token(what)?;
        parse_finite(t).map_err(|why| self.err(line, format!("{what}: '{t}' {why}")))
    }

    fn vec3(&mut self, what: &str) -> Result<DVec3> {
        Ok(DVec3::new(
            self.number(what)?,
            self.number(what)?,
            self.number(what)?,
        ))
    }

    /// Parses `NAME { ... }` after ROOT or JOINT, `depth` levels below the root (0 for it).
    fn joint(&mut self, line: usize, parent: Option<usize>, depth: usize) -> Result<()> {
        if depth >= MAX_DEPTH {
            return Err(self.err(
                line,
                format!("joints nested deeper than {MAX_DEPTH} levels (the limit)"),
            ));
        }
        if self.joints.len() >= MAX_JOINTS {
            return Err(self.err(line, format!("more than {MAX_JOINTS} joints (the limit)")));
        }
        let name_parts = self.lex.rest_of_line();
        if name_parts.is_empty() {
            return Err(self.err(line, "expected a joint name after ROOT/JOINT"));
        }
        let name = name_parts.join("_");
        if let Some(first) = self.joints.iter().position(|j| j.name == name) {
            return Err(self.err(
                line,
                format!("duplicate joint name '{name}' (also joint {first}); joint names must be unique"),
            ));
        }
        self.expect("{")?;
        self.expect("OFFSET")?;
        let offset = self.vec3("OFFSET value")?;
        let index = self.joints.len();
        self.joints.push(RawJoint {
            name,
            parent,
            offset,
            channels: Vec::new(),
            channels_line: line,
            end_site: None,
        });
        let (cline, t) = self.token("CHANNELS")?;
        if t != "CHANNELS" {
            return Err(self.err(cline, format!("expected 'CHANNELS', found '{t}'")));
        }
        let (nline, n) = self.token("the channel count")?;
        let count: usize = n
            .parse()
            .map_err(|_| self.err(nline, format!("channel count '{n}' is not a whole number")))?;
        if count > 6 {
            return Err(self.err(nline, format!("channel count {count} (expected 0 to 6)")));
        }
        let mut channels = Vec::with_capacity(count);
        for _ in 0..count {
            let (l, c) = self.token("a channel name")?;
            let ch = Channel::parse(c).ok_or_else(|| {
                self.err(l, format!("unknown channel '{c}' (expected Xposition, Yposition, Zposition, Xrotation, Yrotation or Zrotation)"))
            })?;
            if channels.contains(&ch) {
                return Err(self.err(l, format!("channel '{c}' is listed twice")));
            }
            channels.push(ch);
        }
        self.joints[index].channels = channels;
        self.joints[index].channels_line = cline;
        loop {
            let (l, t) = self.token("JOINT, End Site or '}'")?;
            match t {
                "JOINT" => self.joint(l, Some(index), depth + 1)?,
                "End" => {
                    let site = self.lex.rest_of_line();
                    if site != ["Site"] {
                        return Err(self.err(l, "expected 'End Site'"));
                    }
                    self.expect("{")?;
                    self.expect("OFFSET")?;
                    let end = self.vec3("End Site OFFSET value")?;
                    self.expect("}")?;
                    self.joints[index].end_site = Some(end);
                }
                "}" => return Ok(()),
                other => {
                    return Err(self.err(
                        l,
                        format!("unknown keyword '{other}' (expected JOINT, End Site or '}}')"),
                    ))
                }
            }
        }
    }
}

/// `v` as a person would write it: scientific notation when very small or very large.
fn short(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e9).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Parses `token` as a finite number.
fn parse_finite(token: &str) -> std::result::Result<f64, &'static str> {
    match token.parse::<f64>() {
        Ok(v) if v.is_finite() && v.abs() <= MAX_MAGNITUDE => Ok(v),
        Ok(v) if v.is_finite() => Err("is out of range (at most 1e9 in magnitude)"),
        Ok(_) => Err("is not a finite number"),
        Err(_) => Err("is not a number"),
    }
}

/// `1 / frame_time`, snapped to the nearest whole number when within 1e-4 relative.
fn fps_of(frame_time: f64) -> f64 {
    let fps = 1.0 / frame_time;
    let whole = fps.round();
    if whole >= 1.0 && (whole * frame_time - 1.0).abs() < 1e-4 {
        whole
    } else {
        fps
    }
}

/// Reads the BVH file at `path`.
pub fn read(path: &Path, options: ReadOptions) -> Result<BvhFile> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let text = std::str::from_utf8(&bytes).map_err(|e| {
        let line = bytes[..e.valid_up_to()]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            + 1;
        Error::parse(path, line, "the file is not UTF-8 text")
    })?;
    parse(text, path, options)
}

/// Parses BVH `text`; `path` names the file in errors.
pub fn parse(text: &str, path: &Path, options: ReadOptions) -> Result<BvhFile> {
    let mut p = Parser {
        lex: Lexer::new(text),
        path,
        joints: Vec::new(),
    };
    let (line, first) = p.token("HIERARCHY")?;
    if first != "HIERARCHY" {
        return Err(p.err(
            line,
            format!("expected 'HIERARCHY' at the start, found '{first}'"),
        ));
    }
    let line = p.expect("ROOT")?;
    p.joint(line, None, 0)?;
    let (line, t) = p.token("MOTION")?;
    match t {
        "MOTION" => {}
        "ROOT" => {
            return Err(p.err(
                line,
                "a second ROOT: only one skeleton per file is supported",
            ))
        }
        other => return Err(p.err(line, format!("unknown keyword '{other}' (expected MOTION)"))),
    }
    p.expect("Frames:")?;
    let (fline, n) = p.token("the frame count")?;
    let frames: usize = n
        .parse()
        .map_err(|_| p.err(fline, format!("frame count '{n}' is not a whole number")))?;
    if frames == 0 {
        return Err(p.err(fline, "Frames: 0 (a clip needs at least one frame)"));
    }
    p.expect("Frame")?;
    p.expect("Time:")?;
    let tline = p.lex.line;
    let frame_time = p.number("Frame Time")?;
    if frame_time <= 0.0 {
        return Err(p.err(
            tline,
            format!("Frame Time {frame_time} (expected a positive number of seconds)"),
        ));
    }
    if !(MIN_FILE_FPS..=MAX_FILE_FPS).contains(&(1.0 / frame_time)) {
        return Err(p.err(
            tline,
            format!(
                "Frame Time {} is {} frames per second (expected {} to {} seconds a frame, \
                 {MIN_FILE_FPS} to {MAX_FILE_FPS} fps)",
                short(frame_time),
                short(1.0 / frame_time),
                1.0 / MAX_FILE_FPS,
                1.0 / MIN_FILE_FPS
            ),
        ));
    }
    let rest = p.lex.rest_of_line();
    if let Some(extra) = rest.first() {
        return Err(p.err(tline, format!("unexpected '{extra}' after Frame Time")));
    }
    let values = frame_values(&mut p, frames, text.len())?;
    build(p.joints, &values, frames, frame_time, path, options)
}

/// The values of the `frames` frame lines after `Frame Time`, one per channel each, checked;
/// `text_len` is the file's length in bytes, which bounds what it can hold.
fn frame_values(p: &mut Parser, frames: usize, text_len: usize) -> Result<Vec<f64>> {
    let width: usize = p.joints.iter().map(|j| j.channels.len()).sum();
    // Room for what the file can hold (a value takes at least two bytes), not for what its
    // header claims.
    let mut values = Vec::with_capacity(frames.saturating_mul(width).min(text_len / 2 + 1));
    let mut read = 0usize;
    let mut last_line = p.lex.line;
    for (line, text) in p.lex.remaining_lines() {
        let mut count = 0usize;
        for token in text.split_ascii_whitespace() {
            if read == frames {
                return Err(p.err(line, format!("more frame lines than 'Frames: {frames}'")));
            }
            count += 1;
            let v = parse_finite(token).map_err(|why| {
                p.err(
                    line,
                    format!("value {count} of frame {} '{token}' {why}", read + 1),
                )
            })?;
            values.push(v);
        }
        if count == 0 {
            continue;
        }
        if count != width {
            return Err(p.err(
                line,
                format!(
                    "frame {} has {count} values (expected {width}, one per channel)",
                    read + 1
                ),
            ));
        }
        read += 1;
        last_line = line;
    }
    if read < frames {
        return Err(p.err(
            last_line,
            format!("file ends after {read} of {frames} frames (truncated file?)"),
        ));
    }
    Ok(values)
}

/// Turns parsed joints and frame values into the data model.
fn build(
    raw: Vec<RawJoint>,
    values: &[f64],
    frames: usize,
    frame_time: f64,
    path: &Path,
    options: ReadOptions,
) -> Result<BvhFile> {
    let n = raw.len();
    let (rotations, root, mut tracks) = channel_values(&raw, values, frames);
    let mut joints: Vec<Joint> = raw
        .iter()
        .map(|r| Joint {
            name: r.name.clone(),
            parent: r.parent.map(JointId),
            offset: r.offset,
            end_site: r.end_site,
        })
        .collect();
    let dummy = !options.keep_translations && is_dummy_root(&raw, &rotations, &tracks);
    let moving = if dummy { Some(1) } else { None };
    let (folded, kept) = fold_tracks(&raw, &mut joints, &mut tracks, path, options, moving)?;
    let name = path
        .file_stem()
        .map_or_else(|| "bvh".to_string(), |s| s.to_string_lossy().into_owned());
    let skeleton = Skeleton::new(name, joints)?;
    let mut clip = Clip::new(fps_of(frame_time), n, root, rotations)?;
    for (j, track) in tracks.into_iter().enumerate() {
        if let Some(track) = track {
            clip.set_animated_offset(JointId(j), track)?;
        }
    }
    let mut file = BvhFile {
        skeleton,
        clip,
        orders: euler_orders(&raw),
        folded,
        kept,
        dropped_root: None,
        file_fps: 1.0 / frame_time,
    };
    if dummy {
        let (skeleton, clip) = drop_root(&file.skeleton, &file.clip)?;
        let shift = |ids: &[JointId]| -> Vec<JointId> {
            ids.iter()
                .filter_map(|j| j.0.checked_sub(1).filter(|&k| k > 0).map(JointId))
                .collect()
        };
        file = BvhFile {
            folded: shift(&file.folded),
            kept: Vec::new(),
            orders: file.orders[1..].to_vec(),
            dropped_root: Some(raw[0].name.clone()),
            skeleton,
            clip,
            ..file
        };
    }
    Ok(file)
}

/// Whether the root is a translation-only dummy over the joint that carries the motion: it never
/// turns, has one child (joint 1) whose position channels move, and no other joint's do.
fn is_dummy_root(raw: &[RawJoint], rotations: &[DQuat], tracks: &[Option<Vec<DVec3>>]) -> bool {
    let n = raw.len();
    let children = raw.iter().filter(|r| r.parent == Some(0)).count();
    let still = rotations
        .chunks(n)
        .all(|pose| pose[0].angle_between(DQuat::IDENTITY) <= 1e-6);
    n >= 2
        && children == 1
        && raw[1].parent == Some(0)
        && still
        && tracks[1]
            .as_deref()
            .is_some_and(|t| spread(t) > CONSTANT_TOLERANCE)
        && tracks[2..]
            .iter()
            .flatten()
            .all(|t| spread(t) <= CONSTANT_TOLERANCE)
}

/// Largest deviation of `track` from its mean, any component, file units.
fn spread(track: &[DVec3]) -> f64 {
    let mean = track.iter().copied().sum::<DVec3>() / track.len() as f64;
    track
        .iter()
        .map(|t| (*t - mean).abs().max_element())
        .fold(0.0, f64::max)
}

/// The channels of every frame as data: local rotations `frames × joints` (row-major), the
/// root's track (its offset when it has no position channels) and the position track of every
/// other joint that has position channels.
type ChannelValues = (Vec<DQuat>, Vec<DVec3>, Vec<Option<Vec<DVec3>>>);

fn channel_values(raw: &[RawJoint], values: &[f64], frames: usize) -> ChannelValues {
    let width: usize = raw.iter().map(|j| j.channels.len()).sum();
    let n = raw.len();
    let mut rotations = vec![DQuat::IDENTITY; frames * n];
    let mut root = vec![raw[0].offset; frames];
    let mut tracks: Vec<Option<Vec<DVec3>>> = vec![None; n];
    let mut start = 0usize;
    for (j, joint) in raw.iter().enumerate() {
        let has_position = joint
            .channels
            .iter()
            .any(|c| matches!(c, Channel::Position(_)));
        let mut track = has_position.then(|| vec![joint.offset; frames]);
        for f in 0..frames {
            let row = &values[f * width + start..f * width + start + joint.channels.len()];
            let mut q = DQuat::IDENTITY;
            for (c, v) in joint.channels.iter().zip(row) {
                match *c {
                    Channel::Rotation(axis) => q *= axis.rotation(v.to_radians()),
                    Channel::Position(axis) => {
                        track.as_mut().expect("has position")[f][axis.index()] = *v;
                    }
                }
            }
            rotations[f * n + j] = q.normalize();
        }
        start += joint.channels.len();
        if j == 0 {
            if let Some(t) = track {
                root = t;
            }
        } else {
            tracks[j] = track;
        }
    }
    (rotations, root, tracks)
}

/// Folds the constant position tracks of non-root joints into their offsets; moving ones are
/// kept as animated offsets with `keep_translations` (or when the joint is `moving`, the child
/// of a dummy root), an error naming the channels otherwise. Returns the (folded, kept) joints.
fn fold_tracks(
    raw: &[RawJoint],
    joints: &mut [Joint],
    tracks: &mut [Option<Vec<DVec3>>],
    path: &Path,
    options: ReadOptions,
    moving: Option<usize>,
) -> Result<(Vec<JointId>, Vec<JointId>)> {
    let (mut folded, mut kept) = (Vec::new(), Vec::new());
    for j in 1..raw.len() {
        let Some(track) = &tracks[j] else { continue };
        let spread = spread(track);
        if spread <= CONSTANT_TOLERANCE {
            joints[j].offset = track.iter().copied().sum::<DVec3>() / track.len() as f64;
            folded.push(JointId(j));
            tracks[j] = None;
        } else if options.keep_translations || moving == Some(j) {
            kept.push(JointId(j));
        } else {
            let channels: Vec<String> = raw[j]
                .channels
                .iter()
                .filter(|c| matches!(c, Channel::Position(_)))
                .map(|c| c.name())
                .collect();
            return Err(Error::parse(
                path,
                raw[j].channels_line,
                format!(
                    "joint '{}' has position channels ({}) that move by up to {spread:.4} over the clip; \
                     only the root may move (pass --keep-translations to keep them as animated offsets)",
                    raw[j].name,
                    channels.join(" ")
                ),
            ));
        }
    }
    Ok((folded, kept))
}

/// The Euler order of each joint's rotation channels (`None` unless it has exactly three).
fn euler_orders(raw: &[RawJoint]) -> Vec<Option<EulerOrder>> {
    raw.iter()
        .map(|r| {
            let axes: Vec<Axis> = r
                .channels
                .iter()
                .filter_map(|c| match c {
                    Channel::Rotation(a) => Some(*a),
                    Channel::Position(_) => None,
                })
                .collect();
            <[Axis; 3]>::try_from(axes)
                .ok()
                .and_then(EulerOrder::from_axes)
        })
        .collect()
}
