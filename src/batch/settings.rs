//! Task settings: everything a task needs besides its prompt, species and seed, resolved once
//! from omg's defaults, then a job file's `[defaults]`, then its `[[job]]`, then the command line
//! (each [`Layer`] overriding the ones before it). `omg generate`, `omg batch` and the Blender
//! add-on (`omg settings --json`) all read the defaults and limits from here.

use std::collections::BTreeSet;
use std::path::PathBuf;

use serde::Serialize;

use crate::error::{Error, Result};
use crate::io::Format;

/// Default clip length, seconds.
pub const DEFAULT_SECONDS: f64 = 6.0;
/// Default frame rate of the output, frames per second.
pub const DEFAULT_FPS: f64 = 30.0;
pub use crate::generate::{MAX_FPS, MAX_SECONDS, MIN_FPS, MIN_SECONDS};

/// Where a task's human motion comes from.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum MotionSpec {
    /// The checkpoint's library.
    Library,
    /// The text-only rollout.
    TextOnly,
    /// A human motion file.
    File(PathBuf),
}

/// The resolved settings of a job's tasks.
#[derive(Clone, Debug, PartialEq)]
pub struct TaskSettings {
    /// Duration, seconds ([`MIN_SECONDS`] to [`MAX_SECONDS`]).
    pub seconds: f64,
    /// Frames per second ([`MIN_FPS`] to [`MAX_FPS`]).
    pub fps: f64,
    /// Output formats, in the order given, each once.
    pub formats: Vec<Format>,
    /// Seeds, each once, in the order given.
    pub seeds: Vec<u64>,
    /// Root motion removed.
    pub in_place: bool,
    /// Foot-skate cleanup.
    pub clean_feet: bool,
    /// Write a contact sheet and a moving thumbnail beside each task's files.
    pub previews: bool,
    /// A checkpoint folder; `None` for the compiled-in one.
    pub checkpoint: Option<PathBuf>,
    /// The human motion source.
    pub motion: MotionSpec,
    /// The user's character to animate instead of the species' own skeleton.
    pub rig: Option<RigSpec>,
}

/// A user's character and its joint map, as a job or the command line names them.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct RigSpec {
    /// The character file (`.glb` or `.bvh`).
    pub path: PathBuf,
    /// A TOML joint map overriding the automatic one.
    pub map: Option<PathBuf>,
}

impl Default for TaskSettings {
    fn default() -> TaskSettings {
        TaskSettings {
            seconds: DEFAULT_SECONDS,
            fps: DEFAULT_FPS,
            formats: Format::ALL.to_vec(),
            seeds: vec![0],
            in_place: false,
            clean_feet: true,
            previews: false,
            checkpoint: None,
            motion: MotionSpec::Library,
            rig: None,
        }
    }
}

impl TaskSettings {
    /// Frames of a clip: `round(seconds × fps)`, at least 1.
    pub fn frames(&self) -> usize {
        crate::generate::frames(self.seconds, self.fps)
    }
}

/// Where a setting was given, so an error can point at it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Origin {
    /// A byte offset in the job file.
    Offset(usize),
    /// A command-line flag (named after the setting: `in_place` → `--in-place`).
    Flag,
}

/// A value and where it was given.
#[derive(Clone, Debug)]
pub struct Given<T> {
    /// The value.
    pub value: T,
    /// Where.
    pub at: Origin,
}

impl<T> Given<T> {
    /// `value` given at `at`.
    pub fn new(value: T, at: Origin) -> Given<T> {
        Given { value, at }
    }

    /// `value` given on the command line.
    pub fn flag(value: T) -> Given<T> {
        Given::new(value, Origin::Flag)
    }
}

/// One layer of settings, every field optional: a job file's table or the command line. Paths
/// are already resolved (against the job file's folder, or the working directory).
#[derive(Clone, Debug, Default)]
pub struct Layer {
    /// Duration, seconds.
    pub seconds: Option<Given<f64>>,
    /// Frames per second.
    pub fps: Option<Given<f64>>,
    /// Output format names as written (`"bvh"`, `"glb"`, `"usda"`).
    pub formats: Option<Given<Vec<Given<String>>>>,
    /// Seeds.
    pub seeds: Option<Given<Vec<Given<u64>>>>,
    /// Root motion removed.
    pub in_place: Option<Given<bool>>,
    /// Foot-skate cleanup.
    pub clean_feet: Option<Given<bool>>,
    /// Previews.
    pub previews: Option<Given<bool>>,
    /// A checkpoint folder, `None` for the built-in one (`"default"` in a job file).
    pub checkpoint: Option<Given<Option<PathBuf>>>,
    /// A human motion file.
    pub human_motion: Option<Given<PathBuf>>,
    /// The text-only rollout.
    pub text_only: Option<Given<bool>>,
    /// A character to animate (`.glb` or `.bvh`).
    pub rig: Option<Given<PathBuf>>,
    /// Its joint map (TOML).
    pub rig_map: Option<Given<PathBuf>>,
}

/// The name of setting `key` where it was given: `seconds = 0` in a job file, `--seconds 0` on
/// the command line.
fn named(key: &str, value: &str, at: Origin) -> String {
    match at {
        Origin::Offset(_) => format!("{key} = {value}"),
        Origin::Flag => format!("--{} {value}", key.replace('_', "-")),
    }
}

impl TaskSettings {
    /// The settings of `layers` applied in order over the defaults, each value checked. `fail`
    /// turns a message and the place it concerns into the caller's error (a job file's line and
    /// column, or a plain argument error).
    pub fn resolve(
        layers: &[&Layer],
        fail: &dyn Fn(Origin, String) -> Error,
    ) -> Result<TaskSettings> {
        fn last<'a, T>(
            layers: &[&'a Layer],
            field: impl Fn(&'a Layer) -> &'a Option<Given<T>>,
        ) -> Option<&'a Given<T>> {
            layers.iter().rev().find_map(|l| field(l).as_ref())
        }
        let mut s = TaskSettings::default();
        if let Some(g) = last(layers, |l| &l.seconds) {
            if !(g.value.is_finite() && (MIN_SECONDS..=MAX_SECONDS).contains(&g.value)) {
                let what = named("seconds", &g.value.to_string(), g.at);
                let msg = format!("{what} (expected {MIN_SECONDS} to {MAX_SECONDS})");
                return Err(fail(g.at, msg));
            }
            s.seconds = g.value;
        }
        if let Some(g) = last(layers, |l| &l.fps) {
            if !(g.value.is_finite() && (MIN_FPS..=MAX_FPS).contains(&g.value)) {
                let what = named("fps", &g.value.to_string(), g.at);
                return Err(fail(
                    g.at,
                    format!("{what} (expected {MIN_FPS} to {MAX_FPS})"),
                ));
            }
            s.fps = g.value;
        }
        if let Some(g) = last(layers, |l| &l.formats) {
            s.formats = formats(g, fail)?;
        }
        if let Some(g) = last(layers, |l| &l.seeds) {
            s.seeds = seeds(g, fail)?;
        }
        let flag = |field: fn(&Layer) -> &Option<Given<bool>>, default: bool| {
            last(layers, field).map_or(default, |g| g.value)
        };
        s.in_place = flag(|l| &l.in_place, s.in_place);
        s.clean_feet = flag(|l| &l.clean_feet, s.clean_feet);
        s.previews = flag(|l| &l.previews, s.previews);
        if let Some(g) = last(layers, |l| &l.checkpoint) {
            if let Some(dir) = &g.value {
                if !dir.join("model.safetensors").is_file() {
                    let what = named("checkpoint", &format!("{:?}", dir.display()), g.at);
                    return Err(fail(
                        g.at,
                        format!(
                            "{what}: no model.safetensors there (expected \"default\" or a folder \
                             `omg train` wrote)"
                        ),
                    ));
                }
            }
            s.checkpoint = g.value.clone();
        }
        let text_only = last(layers, |l| &l.text_only).filter(|g| g.value);
        s.motion = match (last(layers, |l| &l.human_motion), text_only) {
            (Some(m), Some(_)) => {
                return Err(fail(
                    m.at,
                    "human_motion and text_only = true exclude each other".into(),
                ))
            }
            (Some(m), None) => {
                if !m.value.is_file() {
                    let what = named("human_motion", &format!("{:?}", m.value.display()), m.at);
                    return Err(fail(
                        m.at,
                        format!("{what}: no such file (expected a .bvh or .npy file)"),
                    ));
                }
                MotionSpec::File(m.value.clone())
            }
            (None, Some(_)) => MotionSpec::TextOnly,
            (None, None) => MotionSpec::Library,
        };
        let given = last(layers, |l| &l.formats).is_some();
        s.rig = rig(
            last(layers, |l| &l.rig),
            last(layers, |l| &l.rig_map),
            &mut s,
            given,
            fail,
        )?;
        Ok(s)
    }
}

/// The character setting, checked: the file exists and is a .glb or .bvh, a map comes with a
/// character, and the formats are ones a character is written in (USD on a user's rig is not
/// a BVH character has no mesh for a .glb or .usda). Unless formats were `given`, a character's
/// are all three (bvh alone for a BVH character).
fn rig(
    rig: Option<&Given<PathBuf>>,
    map: Option<&Given<PathBuf>>,
    s: &mut TaskSettings,
    given: bool,
    fail: &dyn Fn(Origin, String) -> Error,
) -> Result<Option<RigSpec>> {
    let Some(r) = rig else {
        return match map {
            Some(m) => Err(fail(
                m.at,
                format!(
                    "{}: a joint map needs a character (rig) to apply to",
                    named("rig_map", &format!("{:?}", m.value.display()), m.at)
                ),
            )),
            None => Ok(None),
        };
    };
    let what = named("rig", &format!("{:?}", r.value.display()), r.at);
    let ext = r
        .value
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let usd = matches!(ext.as_str(), "usda" | "usd" | "usdc");
    if !usd && !matches!(ext.as_str(), "glb" | "gltf" | "bvh") {
        return Err(fail(
            r.at,
            format!(
                "{what}: expected a skinned character (.glb, .gltf, .usda, .usd, .usdc) or a .bvh"
            ),
        ));
    }
    if !r.value.is_file() {
        return Err(fail(r.at, format!("{what}: no such file")));
    }
    if let Some(m) = map.filter(|m| !m.value.is_file()) {
        let what = named("rig_map", &format!("{:?}", m.value.display()), m.at);
        return Err(fail(m.at, format!("{what}: no such file")));
    }
    if !given {
        s.formats = match ext.as_str() {
            "bvh" => vec![Format::Bvh],
            _ if usd => vec![Format::Bvh, Format::Usda],
            _ => vec![Format::Bvh, Format::Glb, Format::Usda],
        };
    }
    if usd && s.formats.contains(&Format::Glb) {
        return Err(fail(
            r.at,
            format!("{what}: a USD character is written as USD and BVH; ask for usda and bvh"),
        ));
    }
    if ext == "bvh" && s.formats.iter().any(|&f| f != Format::Bvh) {
        return Err(fail(
            r.at,
            format!(
                "{what}: a BVH character has no mesh to write .glb or .usda of; ask for bvh only"
            ),
        ));
    }
    Ok(Some(RigSpec {
        path: r.value.clone(),
        map: map.map(|m| m.value.clone()),
    }))
}

fn formats(
    g: &Given<Vec<Given<String>>>,
    fail: &dyn Fn(Origin, String) -> Error,
) -> Result<Vec<Format>> {
    if g.value.is_empty() {
        let what = named("formats", "[]", g.at);
        return Err(fail(
            g.at,
            format!("{what} (expected some of \"bvh\", \"glb\", \"usda\")"),
        ));
    }
    let mut out = Vec::new();
    for f in &g.value {
        let format = Format::of_name(f.value.trim()).ok_or_else(|| {
            let what = named("formats", &format!("[{:?}]", f.value), f.at);
            fail(
                f.at,
                format!("{what}: unknown format (expected \"bvh\", \"glb\" or \"usda\")"),
            )
        })?;
        if !out.contains(&format) {
            out.push(format);
        }
    }
    Ok(out)
}

fn seeds(g: &Given<Vec<Given<u64>>>, fail: &dyn Fn(Origin, String) -> Error) -> Result<Vec<u64>> {
    if g.value.is_empty() {
        let what = named("seeds", "[]", g.at);
        return Err(fail(
            g.at,
            format!("{what} (expected a list of whole numbers ≥ 0)"),
        ));
    }
    let mut seen = BTreeSet::new();
    for s in &g.value {
        if !seen.insert(s.value) {
            return Err(fail(s.at, format!("seed {} is listed twice", s.value)));
        }
    }
    Ok(g.value.iter().map(|s| s.value).collect())
}

/// omg's defaults and limits, as `omg settings --json` prints them for front ends.
#[derive(Debug, Serialize)]
pub struct Defaults {
    /// Default duration, seconds.
    pub seconds: f64,
    /// Shortest and longest duration, seconds.
    pub seconds_range: [f64; 2],
    /// Default frame rate.
    pub fps: f64,
    /// Lowest and highest frame rate.
    pub fps_range: [f64; 2],
    /// Default output formats.
    pub formats: Vec<&'static str>,
    /// Default seeds.
    pub seeds: Vec<u64>,
    /// Root motion removed by default.
    pub in_place: bool,
    /// Foot-skate cleanup by default.
    pub clean_feet: bool,
    /// Previews by default.
    pub previews: bool,
}

impl Defaults {
    /// The defaults of [`TaskSettings::default`] and the limits above.
    pub fn get() -> Defaults {
        let d = TaskSettings::default();
        Defaults {
            seconds: d.seconds,
            seconds_range: [MIN_SECONDS, MAX_SECONDS],
            fps: d.fps,
            fps_range: [MIN_FPS, MAX_FPS],
            formats: d.formats.iter().map(|f| f.extension()).collect(),
            seeds: d.seeds,
            in_place: d.in_place,
            clean_feet: d.clean_feet,
            previews: d.previews,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plain(at: Origin, msg: String) -> Error {
        Error::Argument(format!("{at:?}: {msg}"))
    }

    #[test]
    fn later_layers_override_earlier_ones() {
        let defaults = Layer {
            seconds: Some(Given::new(4.0, Origin::Offset(3))),
            previews: Some(Given::new(true, Origin::Offset(9))),
            ..Layer::default()
        };
        let job = Layer {
            seconds: Some(Given::new(2.0, Origin::Offset(30))),
            ..Layer::default()
        };
        let cli = Layer {
            fps: Some(Given::new(60.0, Origin::Flag)),
            ..Layer::default()
        };
        let s = TaskSettings::resolve(&[&defaults, &job, &cli], &plain).unwrap();
        assert_eq!(
            (s.seconds, s.fps, s.previews, s.clean_feet),
            (2.0, 60.0, true, true)
        );
        assert_eq!(s.frames(), 120);
        assert_eq!(
            TaskSettings::resolve(&[], &plain).unwrap(),
            TaskSettings::default()
        );
    }

    #[test]
    fn bad_values_name_the_setting_where_it_was_given() {
        let at = |layer: Layer| {
            TaskSettings::resolve(&[&layer], &plain)
                .unwrap_err()
                .to_string()
        };
        let e = at(Layer {
            seconds: Some(Given::new(0.05, Origin::Flag)),
            ..Layer::default()
        });
        assert!(
            e.contains("Flag: --seconds 0.05 (expected 0.1 to 600)"),
            "{e}"
        );
        let e = at(Layer {
            formats: Some(Given::new(
                vec![Given::new("fbx".into(), Origin::Offset(7))],
                Origin::Offset(5),
            )),
            ..Layer::default()
        });
        assert!(
            e.contains("Offset(7): formats = [\"fbx\"]: unknown format"),
            "{e}"
        );
        let e = at(Layer {
            seeds: Some(Given::new(
                vec![
                    Given::new(1, Origin::Offset(2)),
                    Given::new(1, Origin::Offset(4)),
                ],
                Origin::Offset(1),
            )),
            ..Layer::default()
        });
        assert!(e.contains("Offset(4): seed 1 is listed twice"), "{e}");
        let e = at(Layer {
            human_motion: Some(Given::new("x.bvh".into(), Origin::Flag)),
            text_only: Some(Given::new(true, Origin::Flag)),
            ..Layer::default()
        });
        assert!(e.contains("exclude each other"), "{e}");
    }
}
