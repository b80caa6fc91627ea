//! The species registry: quadrupeds that share one skeleton topology and differ by proportions,
//! as in the paper (one topology, per-species offsets). Each `species/*.toml` names a skeleton,
//! per-part length factors and a real shoulder height, and the words prompts use for it.
//!
//! Parts are found from the skeleton's roles: front legs (chest → front feet), hind legs
//! (root → hind feet), spine (root → chest), neck (chest → head), head (below the head and the
//! head's end site) and tail (everything else). The shoulder height is the rest height of the
//! chest joint over the lowest paw.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::motion::skeleton::{Joint, JointId};
use crate::motion::skeleton_file;
use crate::motion::{fk, Skeleton};

/// The species files compiled into the binary: (name, TOML text).
pub const BUILTIN: [(&str, &str); 17] = [
    ("bear", include_str!("../species/bear.toml")),
    ("cat", include_str!("../species/cat.toml")),
    ("cheetah", include_str!("../species/cheetah.toml")),
    ("cow", include_str!("../species/cow.toml")),
    ("coyote", include_str!("../species/coyote.toml")),
    ("deer", include_str!("../species/deer.toml")),
    ("dog", include_str!("../species/dog.toml")),
    ("fox", include_str!("../species/fox.toml")),
    ("goat", include_str!("../species/goat.toml")),
    ("horse", include_str!("../species/horse.toml")),
    ("leopard", include_str!("../species/leopard.toml")),
    ("lion", include_str!("../species/lion.toml")),
    ("pig", include_str!("../species/pig.toml")),
    ("sheep", include_str!("../species/sheep.toml")),
    ("tiger", include_str!("../species/tiger.toml")),
    ("wolf", include_str!("../species/wolf.toml")),
    ("zebra", include_str!("../species/zebra.toml")),
];

/// Length factors per body part (1 = the skeleton's own proportions).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartScale {
    /// Front legs, chest to front paws.
    pub front_legs: f64,
    /// Hind legs, hips to hind paws.
    pub hind_legs: f64,
    /// Spine, hips to chest.
    pub spine: f64,
    /// Neck, chest to head.
    pub neck: f64,
    /// Head (skull, ears, mouth).
    pub head: f64,
    /// Tail.
    pub tail: f64,
}

/// One species.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Species {
    /// Registry name (the file stem).
    pub name: String,
    /// One sentence.
    pub description: String,
    /// The built-in skeleton whose topology the species uses.
    pub skeleton: String,
    /// Standing height at the withers, metres; `None` keeps the skeleton's own size.
    #[serde(default)]
    pub shoulder_height: Option<f64>,
    /// Words and phrases prompts use for this species, lowercase ("puppy", "stallion").
    pub synonyms: Vec<String>,
    /// Length factors per body part.
    pub scale: PartScale,
}

/// Which part a bone (parent → joint) belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Part {
    Root,
    FrontLeg,
    HindLeg,
    Spine,
    Neck,
    Head,
    Tail,
}

/// Joints on the path from `from` (exclusive) down to `to` (inclusive); empty if `from` is not
/// an ancestor of `to`.
fn path(skeleton: &Skeleton, from: JointId, to: JointId) -> Vec<JointId> {
    let mut out = Vec::new();
    let mut j = to;
    while j != from {
        out.push(j);
        match skeleton.joint(j).parent {
            Some(p) => j = p,
            None => return Vec::new(),
        }
    }
    out
}

fn parts(skeleton: &Skeleton) -> Result<Vec<Part>> {
    let roles = skeleton.roles().ok_or_else(|| Error::Skeleton {
        skeleton: skeleton.name().to_string(),
        message: "species need a skeleton with roles (primal joints)".into(),
    })?;
    let [root, lh, rh, head, lf, rf, chest] = roles.primal;
    let mut out = vec![Part::Tail; skeleton.len()];
    out[root.0] = Part::Root;
    let mut mark = |ids: Vec<JointId>, part: Part| ids.into_iter().for_each(|j| out[j.0] = part);
    mark(path(skeleton, root, chest), Part::Spine);
    mark(path(skeleton, chest, head), Part::Neck);
    for f in [lf, rf] {
        mark(path(skeleton, chest, f), Part::FrontLeg);
    }
    for f in [lh, rh] {
        mark(path(skeleton, root, f), Part::HindLeg);
    }
    for (j, part) in out.iter_mut().enumerate() {
        if !path(skeleton, head, JointId(j)).is_empty() {
            *part = Part::Head;
        }
    }
    Ok(out)
}

/// Smallest and largest length factor of a body part in a species file.
pub const SCALE_RANGE: (f64, f64) = (0.05, 20.0);

/// Smallest and largest `shoulder_height` of a species, metres (a shrew to past a giraffe).
pub const SHOULDER_RANGE: (f64, f64) = (0.01, 20.0);

impl Species {
    /// Parses a species file; `origin` names it in errors.
    pub fn parse(text: &str, origin: &Path) -> Result<Species> {
        let s: Species = toml::from_str(text).map_err(|e| {
            let line = e.span().map_or(1, |sp| {
                text[..sp.start.min(text.len())].matches('\n').count() + 1
            });
            Error::parse(origin, line, e.message().to_lowercase())
        })?;
        let factors = [
            s.scale.front_legs,
            s.scale.hind_legs,
            s.scale.spine,
            s.scale.neck,
            s.scale.head,
            s.scale.tail,
        ];
        let (lo, hi) = SCALE_RANGE;
        if let Some(f) = factors.iter().find(|f| !(lo..=hi).contains(*f)) {
            return Err(Error::invalid(
                origin,
                format!("[scale] factor {f} is out of range (every factor must be {lo} to {hi})"),
            ));
        }
        let (lo, hi) = SHOULDER_RANGE;
        if let Some(h) = s.shoulder_height.filter(|h| !(lo..=hi).contains(h)) {
            return Err(Error::invalid(
                origin,
                format!("shoulder_height = {h} is out of range (expected {lo} to {hi} metres)"),
            ));
        }
        if s.synonyms.is_empty() {
            return Err(Error::invalid(
                origin,
                "synonyms must list at least the species' own name",
            ));
        }
        Ok(s)
    }

    /// The species' skeleton: the base skeleton with each bone scaled by its part's factor, then
    /// the whole body scaled to `shoulder_height`. Roles are kept.
    pub fn skeleton(&self) -> Result<Skeleton> {
        let base = skeleton_file::builtin(&self.skeleton)?.skeleton;
        let parts = parts(&base)?;
        let factor = |p: Part| match p {
            Part::Root => 1.0,
            Part::FrontLeg => self.scale.front_legs,
            Part::HindLeg => self.scale.hind_legs,
            Part::Spine => self.scale.spine,
            Part::Neck => self.scale.neck,
            Part::Head => self.scale.head,
            Part::Tail => self.scale.tail,
        };
        let head = base.roles().expect("checked by parts").primal[3];
        let joints: Vec<Joint> = base
            .joints()
            .iter()
            .enumerate()
            .map(|(j, joint)| {
                let end_part = if JointId(j) == head {
                    Part::Head
                } else {
                    parts[j]
                };
                Joint {
                    offset: joint.offset * factor(parts[j]),
                    end_site: joint.end_site.map(|e| e * factor(end_part)),
                    ..joint.clone()
                }
            })
            .collect();
        let roles = base.roles().cloned().expect("checked by parts");
        let mut joints = joints;
        level_front_legs(&base, &mut joints, &roles)?;
        let scaled = Skeleton::new(self.name.clone(), joints)?.with_roles(roles)?;
        let grounded = ground(&scaled);
        match self.shoulder_height {
            None => Ok(grounded),
            Some(h) => Ok(ground(&grounded.scaled(h / shoulder_height(&grounded)))),
        }
    }
}

/// Moves the front legs' top joints up or down so the front paws rest as low as the hind paws:
/// scaling the spine or legs unevenly would otherwise leave one pair of paws in the air.
fn level_front_legs(
    base: &Skeleton,
    joints: &mut [Joint],
    roles: &crate::motion::Roles,
) -> Result<()> {
    let probe = Skeleton::new(base.name(), joints.to_vec())?.with_roles(roles.clone())?;
    let rest = fk::rest_world(&probe);
    let [_, lh, rh, _, lf, rf, chest] = roles.primal;
    let low = |ids: [JointId; 2]| {
        crate::data::canonical::contact_points(&probe, &rest, &ids)
            .iter()
            .map(|p| p.y)
            .fold(f64::INFINITY, f64::min)
    };
    let lift = low([lh, rh]) - low([lf, rf]);
    for f in [lf, rf] {
        if let Some(&top) = path(base, chest, f).last() {
            joints[top.0].offset.y += lift;
        }
    }
    Ok(())
}

/// Lowest paw tip at rest (metres).
fn rest_floor(skeleton: &Skeleton) -> f64 {
    let rest = fk::rest_world(skeleton);
    let contacts = crate::data::canonical::contacts_of(skeleton);
    crate::data::canonical::contact_points(skeleton, &rest, &contacts)
        .iter()
        .map(|p| p.y)
        .fold(f64::INFINITY, f64::min)
}

/// The skeleton with its root raised or lowered so the lowest paw rests on y = 0.
fn ground(skeleton: &Skeleton) -> Skeleton {
    let root = skeleton.joints()[0].offset;
    let floor = rest_floor(skeleton);
    skeleton
        .clone()
        .with_root_offset(root - glam::DVec3::Y * floor)
}

/// Rest height of the chest joint (primal slot 6) over the lowest paw, metres.
pub fn shoulder_height(skeleton: &Skeleton) -> f64 {
    let chest = skeleton.roles().map_or(JointId(0), |r| r.primal[6]);
    fk::rest_world(skeleton)[chest.0].translation.y - rest_floor(skeleton)
}

/// All built-in species, by name.
pub fn builtin() -> Result<Vec<Species>> {
    BUILTIN
        .iter()
        .map(|(name, text)| Species::parse(text, Path::new(&format!("species/{name}.toml"))))
        .collect()
}

/// The built-in species called `name` (or with `name` among its synonyms).
pub fn find(name: &str) -> Result<Species> {
    lookup(name, &builtin()?).map_err(Error::Argument)
}

/// The species called `name` (or with `name` among its synonyms, any case) in `registry`, or a
/// message naming the nearest name and every known one.
pub fn lookup(name: &str, registry: &[Species]) -> std::result::Result<Species, String> {
    let lower = name.trim().to_lowercase();
    if let Some(s) = registry
        .iter()
        .find(|s| s.name == lower || s.synonyms.contains(&lower))
    {
        return Ok(s.clone());
    }
    let names: Vec<&str> = registry.iter().map(|s| s.name.as_str()).collect();
    let near = names
        .iter()
        .min_by_key(|n| edit_distance(n, &lower))
        .copied()
        .unwrap_or_default();
    Err(format!(
        "unknown species '{name}' (did you mean '{near}'? known: {})",
        names.join(", ")
    ))
}

/// Levenshtein distance between `a` and `b`.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != *cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

/// `clip` of a skeleton `from` played on `to` (same topology, other proportions): rotations kept,
/// root translation scaled by the ratio of rest root heights, then moved up or down so the floor
/// is at y = 0 (the grounding step). The floor is the 10th percentile of the per-frame lowest paw:
/// robust to the few frames where captured paws dip or the animal is in the air.
pub fn retarget(
    clip: &crate::motion::Clip,
    from: &Skeleton,
    to: &Skeleton,
) -> Result<crate::motion::Clip> {
    clip.check_fits(to)?;
    let height = |s: &Skeleton| fk::rest_world(s)[0].translation.y - rest_floor(s);
    let ratio = height(to) / height(from);
    let moved = clip.scaled(ratio);
    let mut lows = crate::data::canonical::lowest_contacts(to, &moved);
    lows.sort_by(f64::total_cmp);
    let floor = lows[lows.len() / 10];
    Ok(crate::data::canonical::move_clip(
        &moved,
        0.0,
        -glam::DVec3::Y * floor,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_species_builds_at_its_height() {
        for s in builtin().unwrap() {
            let skel = s.skeleton().unwrap();
            let h = shoulder_height(&skel);
            if let Some(want) = s.shoulder_height {
                assert!((h - want).abs() < 1e-9, "{}: {h} vs {want}", s.name);
            }
            assert!(rest_floor(&skel).abs() < 1e-9);
            assert!(s.synonyms.contains(&s.name), "{} lists itself", s.name);
        }
    }

    #[test]
    fn factors_and_heights_out_of_range_are_refused() {
        // Found by the fuzzer: `shoulder_height = 1e9` made offsets no BVH reader takes back.
        let cat = include_str!("../species/cat.toml");
        let origin = Path::new("cat.toml");
        assert!(Species::parse(cat, origin).is_ok());
        for (from, to, expect) in [
            (
                "shoulder_height = 0.25",
                "shoulder_height = 1e9",
                "shoulder_height = 1000000000 is out of range (expected 0.01 to 20 metres)",
            ),
            (
                "shoulder_height = 0.25",
                "shoulder_height = nan",
                "shoulder_height = NaN is out of range",
            ),
            (
                "tail = 2.2",
                "tail = 4294967296",
                "[scale] factor 4294967296 is out of range (every factor must be 0.05 to 20)",
            ),
            ("tail = 2.2", "tail = 0", "[scale] factor 0 is out of range"),
        ] {
            let err = Species::parse(&cat.replace(from, to), origin)
                .unwrap_err()
                .to_string();
            assert!(err.contains(expect), "{to}: {err}");
        }
    }

    #[test]
    fn unknown_species_suggests_the_nearest() {
        let err = find("dgo").unwrap_err().to_string();
        assert!(err.contains("did you mean 'dog'"), "{err}");
        assert_eq!(find("Puppy").unwrap().name, "dog");
        assert_eq!(edit_distance("kitten", "sitting"), 3);
    }
}
