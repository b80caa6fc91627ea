//! What a quadruped does in a window, read from the motion itself (canonical clips, 20 fps).
//!
//! Per frame: posture from hip and neck height over the local ground (lying, sitting, begging,
//! rearing, upright), locomotion class from root speed (standing < 0.15 m/s, walking < 1.3,
//! trotting < 2.5, running above; thresholds for a dog with 0.45 m hips), heading change (turns),
//! airborne frames (all four paws moving faster than 0.6 m/s: jumps) and shoulder roll oscillation
//! (shaking). Thresholds scale with the skeleton's rest hip height.

use glam::DVec3;

use crate::motion::fk;
use crate::motion::skeleton::JointId;
use crate::motion::{Clip, Skeleton};

use super::canonical::{contact_points, frame_heading};

/// One thing a quadruped does in a window; the order of [`ALL`] is the order of the statistics.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Action {
    /// Standing still.
    Stand,
    /// Walking.
    Walk,
    /// Trotting.
    Trot,
    /// Running.
    Run,
    /// Moving backward.
    Backward,
    /// Moving sideways.
    Sideways,
    /// Turning left by more than 45°.
    TurnLeft,
    /// Turning right by more than 45°.
    TurnRight,
    /// Sitting.
    Sit,
    /// Going from upright to sitting.
    SitDown,
    /// Going from sitting or lying to upright.
    StandUp,
    /// Lying.
    Lie,
    /// Going from upright or sitting to lying.
    LieDown,
    /// All four feet off the ground.
    Jump,
    /// Sitting up with the front paws raised.
    Beg,
    /// Standing on the hind legs.
    Rear,
    /// Shaking the body.
    Shake,
}

/// Every action, in statistics order.
pub const ALL: [Action; 17] = [
    Action::Stand,
    Action::Walk,
    Action::Trot,
    Action::Run,
    Action::Backward,
    Action::Sideways,
    Action::TurnLeft,
    Action::TurnRight,
    Action::Sit,
    Action::SitDown,
    Action::StandUp,
    Action::Lie,
    Action::LieDown,
    Action::Jump,
    Action::Beg,
    Action::Rear,
    Action::Shake,
];

impl Action {
    /// Short name used in statistics and the dataset index.
    pub fn name(self) -> &'static str {
        match self {
            Action::Stand => "stand",
            Action::Walk => "walk",
            Action::Trot => "trot",
            Action::Run => "run",
            Action::Backward => "backward",
            Action::Sideways => "sideways",
            Action::TurnLeft => "turn-left",
            Action::TurnRight => "turn-right",
            Action::Sit => "sit",
            Action::SitDown => "sit-down",
            Action::StandUp => "stand-up",
            Action::Lie => "lie",
            Action::LieDown => "lie-down",
            Action::Jump => "jump",
            Action::Beg => "beg",
            Action::Rear => "rear",
            Action::Shake => "shake",
        }
    }
}

/// Per-frame posture.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Posture {
    Upright,
    Sitting,
    Lying,
    Begging,
    Rearing,
}

/// Per-frame measurements of a window.
struct Frames {
    hip: Vec<f64>,
    neck: Vec<f64>,
    front: Vec<f64>,
    speed: Vec<DVec3>,
    heading: Vec<f64>,
    airborne: Vec<bool>,
    roll: Vec<f64>,
}

fn measure(skeleton: &Skeleton, clip: &Clip) -> Option<Frames> {
    let roles = skeleton.roles()?;
    let across = roles.across?;
    let [root, lh, rh, head, lf, rf, _chest] = roles.primal;
    let neck = skeleton.joint(head).parent.unwrap_or(head);
    let paws = [lh, rh, lf, rf];
    let n = clip.frames();
    let mut pose = Vec::new();
    let mut tips: Vec<Vec<DVec3>> = Vec::with_capacity(n);
    let (mut hip, mut neck_y, mut roots, mut roll) = (vec![], vec![], vec![], vec![]);
    for f in 0..n {
        fk::pose_world(skeleton, clip, f, &mut pose);
        tips.push(contact_points(skeleton, &pose, &paws));
        hip.push(pose[root.0].translation.y);
        neck_y.push(pose[neck.0].translation.y);
        roots.push(pose[root.0].translation);
        let side = pose[across[2].0].translation - pose[across[3].0].translation;
        roll.push(
            (side.y / side.length().max(1e-9))
                .clamp(-1.0, 1.0)
                .asin()
                .to_degrees(),
        );
    }
    // Local ground: the lowest paw within ±0.5 s.
    let low: Vec<f64> = tips
        .iter()
        .map(|t| t.iter().map(|p| p.y).fold(f64::INFINITY, f64::min))
        .collect();
    let ground: Vec<f64> = (0..n)
        .map(|f| {
            low[f.saturating_sub(10)..(f + 11).min(n)]
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let fps = clip.fps();
    let d = |f: usize| (f.saturating_sub(1), (f + 1).min(n - 1));
    let speed = (0..n)
        .map(|f| {
            let (a, b) = d(f);
            let span = (b - a).max(1) as f64 / fps;
            let v = (roots[b] - roots[a]) / span;
            DVec3::new(v.x, 0.0, v.z)
        })
        .collect();
    let airborne = (0..n)
        .map(|f| {
            let (a, b) = d(f);
            let span = (b - a).max(1) as f64 / fps;
            (0..4).all(|k| tips[b][k].distance(tips[a][k]) / span > 0.6)
                && tips[f].iter().all(|p| p.y - ground[f] > 0.02)
        })
        .collect();
    let mut heading: Vec<f64> = (0..n)
        .map(|f| frame_heading(skeleton, clip, f).unwrap_or(0.0))
        .collect();
    for f in 1..n {
        let tau = std::f64::consts::TAU;
        heading[f] += tau * ((heading[f - 1] - heading[f]) / tau).round();
    }
    Some(Frames {
        hip: hip.iter().zip(&ground).map(|(h, g)| h - g).collect(),
        neck: neck_y.iter().zip(&ground).map(|(h, g)| h - g).collect(),
        front: (0..n)
            .map(|f| tips[f][2].y.min(tips[f][3].y) - ground[f])
            .collect(),
        speed,
        heading,
        airborne,
        roll,
    })
}

/// Rest heights of the root and the neck (the head's parent) above the lowest paw (standing).
fn rest_heights(skeleton: &Skeleton) -> Option<(f64, f64)> {
    let roles = skeleton.roles()?;
    let rest = fk::rest_world(skeleton);
    let paws = [
        roles.primal[1],
        roles.primal[2],
        roles.primal[4],
        roles.primal[5],
    ];
    let floor = contact_points(skeleton, &rest, &paws)
        .iter()
        .map(|p| p.y)
        .fold(f64::INFINITY, f64::min);
    let y = |j: JointId| rest[j.0].translation.y - floor;
    let head = roles.primal[3];
    Some((
        y(roles.primal[0]),
        y(skeleton.joint(head).parent.unwrap_or(head)),
    ))
}

/// Posture from hip and neck heights over the ground (as fractions of standing) and the height of
/// the lower front paw: a sitting dog keeps its neck high, a lying one does not.
fn posture(hip: f64, neck: f64, front: f64, hip0: f64, neck0: f64) -> Posture {
    let (h, n) = (hip / hip0, neck / neck0);
    if front > 0.45 * neck0 && n > 0.7 {
        return if h < 0.6 {
            Posture::Begging
        } else {
            Posture::Rearing
        };
    }
    if h >= 0.6 {
        Posture::Upright
    } else if n >= 0.7 {
        Posture::Sitting
    } else {
        Posture::Lying
    }
}

/// Majority filter over ±`r` frames.
fn smooth<T: Copy + PartialEq>(v: &[T], r: usize) -> Vec<T> {
    (0..v.len())
        .map(|i| {
            let w = &v[i.saturating_sub(r)..(i + r + 1).min(v.len())];
            *w.iter()
                .max_by_key(|x| w.iter().filter(|y| y == x).count())
                .expect("non-empty")
        })
        .collect()
}

/// Runs of equal values: (value, start, length).
fn runs<T: Copy + PartialEq>(v: &[T]) -> Vec<(T, usize, usize)> {
    let mut out: Vec<(T, usize, usize)> = Vec::new();
    for (i, x) in v.iter().enumerate() {
        match out.last_mut() {
            Some((y, _, len)) if y == x => *len += 1,
            _ => out.push((*x, i, 1)),
        }
    }
    out
}

/// The actions of a canonical window, in the order they happen (at most one of each), or an empty
/// list when the skeleton lacks the roles the detectors need.
pub fn detect(skeleton: &Skeleton, clip: &Clip) -> Vec<Action> {
    let (Some(m), Some((hip0, neck0))) = (measure(skeleton, clip), rest_heights(skeleton)) else {
        return Vec::new();
    };
    let n = clip.frames();
    let scale = hip0 / 0.45;
    let postures: Vec<Posture> = (0..n)
        .map(|f| posture(m.hip[f], m.neck[f], m.front[f], hip0, neck0))
        .collect();
    let postures = smooth(&postures, 4);
    let gait = smooth(&gaits(&m, &postures, scale), 4);
    let mut timeline = posture_timeline(&postures, &gait);
    timeline.extend(travel(&m, &gait));
    let turn = m.heading[n - 1] - m.heading[0];
    if turn.to_degrees() > 45.0 {
        timeline.push((0, Action::TurnLeft));
    } else if turn.to_degrees() < -45.0 {
        timeline.push((0, Action::TurnRight));
    }
    timeline.extend(jump(&m, scale));
    timeline.extend(shake(&m, scale));
    timeline.sort_by_key(|&(start, a)| (start, a));
    let mut out = Vec::new();
    for (_, a) in timeline {
        if !out.contains(&a) {
            out.push(a);
        }
    }
    out
}

/// Shortest posture or gait segment that counts, frames.
const MIN_SEGMENT: usize = 8;

/// The locomotion class of each upright frame (`None` for the others), from the speed
/// smoothed over ±0.25 s; `scale` is the body's size relative to a 0.45 m hip.
fn gaits(m: &Frames, postures: &[Posture], scale: f64) -> Vec<Option<Action>> {
    let n = postures.len();
    (0..n)
        .map(|f| {
            if postures[f] != Posture::Upright {
                return None;
            }
            let w = &m.speed[f.saturating_sub(5)..(f + 6).min(n)];
            let v = w.iter().copied().sum::<DVec3>() / w.len() as f64;
            let s = v.length() / scale;
            Some(if s < 0.15 {
                Action::Stand
            } else if s < 1.3 {
                Action::Walk
            } else if s < 2.5 {
                Action::Trot
            } else {
                Action::Run
            })
        })
        .collect()
}

/// (start frame, action) of every long enough posture segment, the transitions between them
/// (sit down, stand up, lie down) and the gaits within upright ones.
fn posture_timeline(postures: &[Posture], gait: &[Option<Action>]) -> Vec<(usize, Action)> {
    let mut timeline = Vec::new();
    let segments = runs(postures);
    for (k, &(p, start, len)) in segments.iter().enumerate() {
        if len < MIN_SEGMENT {
            continue;
        }
        let prev = segments[..k]
            .iter()
            .rev()
            .find(|s| s.2 >= MIN_SEGMENT)
            .map(|s| s.0);
        let transition = match (prev, p) {
            (Some(Posture::Upright), Posture::Sitting) => Some(Action::SitDown),
            (Some(Posture::Sitting | Posture::Lying), Posture::Upright) => Some(Action::StandUp),
            (Some(Posture::Upright | Posture::Sitting), Posture::Lying) => Some(Action::LieDown),
            _ => None,
        };
        if let Some(t) = transition {
            timeline.push((start, t));
        }
        match p {
            Posture::Sitting => timeline.push((start, Action::Sit)),
            Posture::Lying => timeline.push((start, Action::Lie)),
            Posture::Begging => timeline.push((start, Action::Beg)),
            Posture::Rearing => timeline.push((start, Action::Rear)),
            Posture::Upright => {
                for (g, gs, gl) in runs(&gait[start..start + len]) {
                    if let (Some(g), true) = (g, gl >= MIN_SEGMENT) {
                        timeline.push((start + gs, g));
                    }
                }
            }
        }
    }
    timeline
}

/// Backward or sideways travel: the direction of travel relative to the body over the moving
/// upright frames, when most of them go that way.
fn travel(m: &Frames, gait: &[Option<Action>]) -> Option<(usize, Action)> {
    let moving: Vec<usize> = (0..gait.len())
        .filter(|&f| matches!(gait[f], Some(Action::Walk | Action::Trot | Action::Run)))
        .collect();
    if moving.len() < MIN_SEGMENT {
        return None;
    }
    let (mut fwd, mut back, mut side) = (0, 0, 0);
    for &f in &moving {
        let h = m.heading[f];
        let forward = DVec3::new(h.sin(), 0.0, h.cos());
        let v = m.speed[f];
        let along = v.dot(forward) / v.length().max(1e-9);
        if along > 0.7 {
            fwd += 1;
        } else if along < -0.7 {
            back += 1;
        } else {
            side += 1;
        }
    }
    if back > fwd && back > side {
        Some((moving[0], Action::Backward))
    } else if side > fwd && side > back {
        Some((moving[0], Action::Sideways))
    } else {
        None
    }
}

/// The first jump: at least 3 airborne frames in a row, not part of a fast run.
fn jump(m: &Frames, scale: f64) -> Option<(usize, Action)> {
    runs(&m.airborne).into_iter().find_map(|(air, start, len)| {
        let fast = m.speed[start].length() / scale > 2.5;
        (air && len >= 3 && !fast).then_some((start, Action::Jump))
    })
}

/// The first shake: within 1 s, the shoulder roll swings by more than 65° and turns back 8
/// times while the body is nearly still.
fn shake(m: &Frames, scale: f64) -> Option<(usize, Action)> {
    let n = m.roll.len();
    (0..n.saturating_sub(21)).step_by(5).find_map(|s| {
        let w = &m.roll[s..s + 21];
        let amp =
            w.iter().copied().fold(f64::MIN, f64::max) - w.iter().copied().fold(f64::MAX, f64::min);
        let d: Vec<f64> = w.windows(2).map(|p| p[1] - p[0]).collect();
        let flips = d
            .windows(2)
            .filter(|p| p[0].signum() != p[1].signum())
            .count();
        let slow = m.speed[s + 10].length() / scale < 0.6;
        (amp > 65.0 && flips >= 8 && slow).then_some((s, Action::Shake))
    })
}
