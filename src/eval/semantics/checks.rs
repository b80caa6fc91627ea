//! The kinematic checks of the semantic suite: what a person looking at the clip would agree
//! the prompt asked for, as numbers measured on the clip after forward kinematics.
//!
//! Lengths are relative to the skeleton's own size (standing height `h` = rest root height above
//! the floor, shoulder height `s` = rest chest height above the floor), so one threshold fits a
//! cat and a horse. Left is the animal's left: +X when it faces +Z, and a left turn raises the
//! heading (radians about +Y).

use glam::DVec3;
use serde::Serialize;

use crate::data::canonical;
use crate::motion::repose::heading;
use crate::motion::{fk, Clip, Skeleton};
use crate::species::shoulder_height;

/// A side of the body.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Side {
    /// The animal's left.
    Left,
    /// The animal's right.
    Right,
}

/// What a prompt asks for, as something measurable.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case", tag = "kind", content = "side")]
pub enum Expect {
    /// Hips end at most 80 % of standing height; the head stays up (not lying).
    Sit,
    /// Hips end at most 55 % of standing height and the head at most 75 % of its rest height.
    LieDown,
    /// Heading changes at least 45° to that side.
    Turn(Side),
    /// Ends at least half a standing height behind where it started (along its first heading).
    Backwards,
    /// Ends at least half a standing height to that side of its first heading.
    Sideways(Side),
    /// Root moves under 0.1 m/s (half-second displacements).
    StandStill,
    /// Moves forward at least 0.3 standing heights per second.
    Walk,
    /// At least 1.3 × the speed of the same species' walk with the same seed.
    Run,
    /// Root rises 15 % of standing height above its median and all four paws leave the floor
    /// (5 % of standing height) for two frames.
    Jump,
    /// Both front paws at least 40 % of shoulder height up for 0.3 s.
    RearUp,
    /// That front paw at least 25 % of shoulder height up for 0.2 s while the other stays down.
    RaisePaw(Side),
    /// That hind paw at least 25 % of standing height up for 0.1 s while the other stays down.
    Kick(Side),
    /// The head drops to at most 75 % of its rest height, and 15 % below where it started.
    LowerHead,
    /// Starts standing (hips at least 85 % of standing height over the first tenth) and ends
    /// as [`Expect::Sit`] asks.
    SitDown,
    /// Starts standing as [`Expect::SitDown`] does and ends as [`Expect::LieDown`] asks.
    LieDownFromStanding,
    /// Starts low (hips at most 60 % of standing height) and ends standing (at least 85 %).
    StandUp,
    /// Travels (at least 0.3 standing heights per second) along a path whose direction turns
    /// through at least 270° to one side and that ends within 40 % of its widest reach from
    /// where it started (three quarters of a circle end 71 % of it away).
    Circle,
}

/// Hips over the first tenth (÷ standing height) at or above which a clip starts standing.
pub const STARTS_STANDING: f64 = 0.85;

/// Hips over the first tenth at or below which a clip starts seated or lying.
pub const STARTS_LOW: f64 = 0.6;

impl Expect {
    /// A short name for tables.
    pub fn name(&self) -> String {
        let side = |s: &Side| match s {
            Side::Left => "left",
            Side::Right => "right",
        };
        match self {
            Expect::Sit => "sit".into(),
            Expect::LieDown => "lie down".into(),
            Expect::Turn(s) => format!("turn {}", side(s)),
            Expect::Backwards => "backwards".into(),
            Expect::Sideways(s) => format!("to the {}", side(s)),
            Expect::StandStill => "stand still".into(),
            Expect::Walk => "walk".into(),
            Expect::Run => "run".into(),
            Expect::Jump => "jump".into(),
            Expect::RearUp => "rear up".into(),
            Expect::RaisePaw(s) => format!("raise {} front paw", side(s)),
            Expect::Kick(s) => format!("kick {} hind leg", side(s)),
            Expect::LowerHead => "lower head".into(),
            Expect::SitDown => "sit down".into(),
            Expect::LieDownFromStanding => "lie down from standing".into(),
            Expect::StandUp => "stand up".into(),
            Expect::Circle => "circle".into(),
        }
    }
}

/// What was measured on one clip.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Measures {
    /// Hips (root) height at the start (first 10 % of frames), ÷ standing height.
    pub hips_start: f64,
    /// Hips height at the end (last 25 %), ÷ standing height.
    pub hips_end: f64,
    /// Head height at the start, ÷ its rest height.
    pub head_start: f64,
    /// Head height at the end (last 25 %), ÷ its rest height.
    pub head_end: f64,
    /// Lowest head height in the second half, ÷ its rest height.
    pub head_min: f64,
    /// Heading change from the first to the last frames, degrees (left positive).
    pub turn_deg: f64,
    /// Displacement along the first heading, ÷ standing height.
    pub forward: f64,
    /// Displacement to the first heading's left, ÷ standing height.
    pub leftward: f64,
    /// Mean horizontal root speed over half-second spans, m/s.
    pub speed: f64,
    /// Turn of the root's direction of travel (quarter-second steps, unwrapped), degrees (left
    /// positive).
    pub path_turn_deg: f64,
    /// Distance from the root's start to its end ÷ its farthest distance from the start (0
    /// when it never moves).
    pub closure: f64,
    /// The same, standing heights per second.
    pub speed_h: f64,
    /// Highest root rise above its median, ÷ standing height.
    pub rise: f64,
    /// Frames with all four paws at least 5 % of standing height above the clip's floor (the
    /// 5th percentile of the lowest paw).
    pub airborne: usize,
    /// Longest run of seconds with both front paws up ≥ 40 % of shoulder height.
    pub both_front_up_s: f64,
    /// Longest run of seconds with the left front paw up ≥ 25 % of shoulder height and the
    /// right one under 10 %.
    pub left_front_up_s: f64,
    /// The same for the right front paw.
    pub right_front_up_s: f64,
    /// Longest run of seconds with the left hind paw up ≥ 25 % of standing height and the
    /// right one under 10 %.
    pub left_hind_up_s: f64,
    /// The same for the right hind paw.
    pub right_hind_up_s: f64,
}

/// Mean of `v` over the index range `a..b` (clamped, at least one value).
fn mean(v: &[f64], a: usize, b: usize) -> f64 {
    let b = b.min(v.len()).max(1);
    let a = a.min(b - 1);
    v[a..b].iter().sum::<f64>() / (b - a) as f64
}

/// Longest run of frames where `f` holds, in seconds at `fps`.
fn longest(frames: usize, fps: f64, f: impl Fn(usize) -> bool) -> f64 {
    let (mut best, mut run) = (0usize, 0usize);
    for i in 0..frames {
        run = if f(i) { run + 1 } else { 0 };
        best = best.max(run);
    }
    best as f64 / fps
}

/// The measures of `clip` on `skeleton` (which must have roles with `across`).
pub fn measure(skeleton: &Skeleton, clip: &Clip) -> Measures {
    let Some(roles) = skeleton.roles() else {
        return Measures::default();
    };
    let Some(across) = roles.across else {
        return Measures::default();
    };
    let frames = clip.frames().max(1);
    let fps = clip.fps();
    let h = canonical::standing_height(skeleton);
    let s = shoulder_height(skeleton).max(1e-3);
    // Paws in the order left front, right front, left hind, right hind.
    let paws = [
        roles.primal[4],
        roles.primal[5],
        roles.primal[1],
        roles.primal[2],
    ];
    let head = roles.primal[3];
    let rest = fk::rest_world(skeleton);
    let rest_paw = canonical::contact_points(skeleton, &rest, &paws);
    let floor = rest_paw.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
    let head_rest = (rest[head.0].translation.y - floor).max(1e-3);
    let (mut hips, mut heads, mut yaw, mut root) = (vec![], vec![], vec![], vec![]);
    let mut lift: Vec<[f64; 4]> = Vec::with_capacity(frames);
    let mut pose = Vec::new();
    for f in 0..clip.frames() {
        fk::pose_world(skeleton, clip, f, &mut pose);
        let p: Vec<DVec3> = pose.iter().map(|t| t.translation).collect();
        hips.push(p[0].y / h);
        heads.push(p[head.0].y / head_rest);
        yaw.push(heading(&p, across));
        root.push(p[0]);
        let pts = canonical::contact_points(skeleton, &pose, &paws);
        lift.push([0, 1, 2, 3].map(|i| pts[i].y - (rest_paw[i].y - floor)));
    }
    if root.is_empty() {
        return Measures::default();
    }
    // Paw lifts above the clip's own floor: the 5th percentile of the lowest paw per frame.
    let mut lowest: Vec<f64> = lift
        .iter()
        .map(|l| l.iter().copied().fold(f64::INFINITY, f64::min))
        .collect();
    lowest.sort_by(f64::total_cmp);
    let ground = lowest[lowest.len() / 20];
    for l in &mut lift {
        l.iter_mut().for_each(|v| *v -= ground);
    }
    // Unwrapped heading.
    for i in 1..yaw.len() {
        let mut d = yaw[i] - yaw[i - 1];
        while d > std::f64::consts::PI {
            d -= std::f64::consts::TAU;
        }
        while d < -std::f64::consts::PI {
            d += std::f64::consts::TAU;
        }
        yaw[i] = yaw[i - 1] + d;
    }
    let n = root.len();
    let (q, tenth) = ((n / 4).max(1), (n / 10).max(1));
    let y0 = mean(&yaw, 0, tenth);
    let turn = mean(&yaw, n - tenth, n) - y0;
    let d = root[n - 1] - root[0];
    let (fwd, left) = (
        DVec3::new(y0.sin(), 0.0, y0.cos()),
        DVec3::new(y0.cos(), 0.0, -y0.sin()),
    );
    let span = ((fps * 0.5).round() as usize).clamp(1, n.max(2) - 1);
    let mut speeds = Vec::new();
    let mut i = 0;
    while i + span < n {
        let v = root[i + span] - root[i];
        speeds.push(DVec3::new(v.x, 0.0, v.z).length() * fps / span as f64);
        i += span;
    }
    // The direction of travel of quarter-second steps that move, turned step to step.
    let mut path_turn = 0.0;
    let mut last: Option<DVec3> = None;
    let quarter = (span / 2).max(1);
    for w in root.windows(quarter + 1).step_by(quarter) {
        let v = w[quarter] - w[0];
        let v = DVec3::new(v.x, 0.0, v.z);
        if v.length() * fps / (quarter as f64) < 0.05 * h {
            continue;
        }
        if let Some(u) = last {
            // Left positive: +Z forward turning towards +X.
            path_turn += u.cross(v).y.atan2(u.dot(v));
        }
        last = Some(v);
    }
    let reach = root
        .iter()
        .map(|p| DVec3::new(p.x - root[0].x, 0.0, p.z - root[0].z).length())
        .fold(0.0, f64::max);
    let closure = match reach > 1e-6 {
        true => DVec3::new(d.x, 0.0, d.z).length() / reach,
        false => 0.0,
    };
    let speed = if speeds.is_empty() {
        0.0
    } else {
        speeds.iter().sum::<f64>() / speeds.len() as f64
    };
    let mut sorted = hips.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[n / 2];
    let up = |i: usize, paw: usize, frac: f64, of: f64| lift[i][paw] >= frac * of;
    let down = |i: usize, paw: usize, of: f64| lift[i][paw] < 0.1 * of;
    Measures {
        hips_start: mean(&hips, 0, tenth),
        hips_end: mean(&hips, n - q, n),
        head_start: mean(&heads, 0, tenth),
        head_end: mean(&heads, n - q, n),
        head_min: heads[n / 2..].iter().copied().fold(f64::INFINITY, f64::min),
        turn_deg: turn.to_degrees(),
        forward: d.dot(fwd) / h,
        leftward: d.dot(left) / h,
        speed,
        path_turn_deg: path_turn.to_degrees(),
        closure,
        speed_h: speed / h,
        rise: sorted[n - 1] - median,
        airborne: lift
            .iter()
            .filter(|l| l.iter().all(|&v| v >= 0.05 * h))
            .count(),
        both_front_up_s: longest(n, fps, |i| up(i, 0, 0.4, s) && up(i, 1, 0.4, s)),
        left_front_up_s: longest(n, fps, |i| up(i, 0, 0.25, s) && down(i, 1, s)),
        right_front_up_s: longest(n, fps, |i| up(i, 1, 0.25, s) && down(i, 0, s)),
        left_hind_up_s: longest(n, fps, |i| up(i, 2, 0.25, h) && down(i, 3, h)),
        right_hind_up_s: longest(n, fps, |i| up(i, 3, 0.25, h) && down(i, 2, h)),
    }
}

/// Whether `m` shows `expect`, and the numbers that decided it. `walk_speed` is the speed (m/s)
/// of the same species' walk with the same seed, for [`Expect::Run`].
pub fn judge(expect: Expect, m: &Measures, walk_speed: Option<f64>) -> (bool, String) {
    match expect {
        Expect::Sit => (
            m.hips_end <= 0.8 && m.head_end >= 0.6,
            format!(
                "hips end {:.2} h (≤ 0.80), head end {:.2} (≥ 0.60)",
                m.hips_end, m.head_end
            ),
        ),
        Expect::LieDown => (
            m.hips_end <= 0.55 && m.head_end <= 0.75,
            format!(
                "hips end {:.2} h (≤ 0.55), head end {:.2} (≤ 0.75)",
                m.hips_end, m.head_end
            ),
        ),
        Expect::Turn(side) => {
            let signed = if side == Side::Left {
                m.turn_deg
            } else {
                -m.turn_deg
            };
            (
                signed >= 45.0,
                format!("heading {:+.0}° (≥ 45° {})", m.turn_deg, expect.name()),
            )
        }
        Expect::Backwards => (
            m.forward <= -0.5,
            format!("forward {:+.2} h (≤ −0.50)", m.forward),
        ),
        Expect::Sideways(side) => {
            let signed = if side == Side::Left {
                m.leftward
            } else {
                -m.leftward
            };
            (
                signed >= 0.5,
                format!("leftward {:+.2} h (≥ 0.50 to that side)", m.leftward),
            )
        }
        Expect::StandStill => (m.speed < 0.1, format!("speed {:.2} m/s (< 0.10)", m.speed)),
        Expect::Walk => (
            m.speed_h >= 0.3 && m.forward > 0.0,
            format!(
                "speed {:.2} h/s (≥ 0.30), forward {:+.2} h (> 0)",
                m.speed_h, m.forward
            ),
        ),
        Expect::Run => {
            let walk = walk_speed.unwrap_or(f64::INFINITY);
            (
                m.speed >= 1.3 * walk,
                format!("speed {:.2} m/s (≥ 1.3 × walk {:.2})", m.speed, walk),
            )
        }
        Expect::Jump => (
            m.rise >= 0.15 && m.airborne > 0,
            format!(
                "rise {:.2} h (≥ 0.15), frames airborne {} (≥ 1)",
                m.rise, m.airborne
            ),
        ),
        Expect::RearUp => (
            m.both_front_up_s >= 0.3,
            format!("both front paws up {:.2} s (≥ 0.30)", m.both_front_up_s),
        ),
        Expect::RaisePaw(side) => {
            let t = if side == Side::Left {
                m.left_front_up_s
            } else {
                m.right_front_up_s
            };
            (t >= 0.2, format!("that paw alone up {t:.2} s (≥ 0.20)"))
        }
        Expect::Kick(side) => {
            let t = if side == Side::Left {
                m.left_hind_up_s
            } else {
                m.right_hind_up_s
            };
            (
                t >= 0.1,
                format!("that hind paw alone up {t:.2} s (≥ 0.10)"),
            )
        }
        Expect::LowerHead => (
            m.head_min <= 0.75 && m.head_min <= 0.85 * m.head_start,
            format!(
                "head low {:.2} (≤ 0.75 and ≤ 0.85 × start {:.2})",
                m.head_min, m.head_start
            ),
        ),
        Expect::SitDown | Expect::LieDownFromStanding => {
            let end = match expect {
                Expect::SitDown => Expect::Sit,
                _ => Expect::LieDown,
            };
            let (ends, detail) = judge(end, m, walk_speed);
            (
                m.hips_start >= STARTS_STANDING && ends,
                format!(
                    "hips start {:.2} h (≥ {STARTS_STANDING:.2}), {detail}",
                    m.hips_start
                ),
            )
        }
        Expect::StandUp => (
            m.hips_start <= STARTS_LOW && m.hips_end >= STARTS_STANDING,
            format!(
                "hips start {:.2} h (≤ {STARTS_LOW:.2}), end {:.2} h (≥ {STARTS_STANDING:.2})",
                m.hips_start, m.hips_end
            ),
        ),
        Expect::Circle => (
            m.speed_h >= 0.3 && m.path_turn_deg.abs() >= 270.0 && m.closure <= 0.4,
            format!(
                "speed {:.2} h/s (≥ 0.30), path turns {:+.0}° (≥ 270° either way), ends {:.2} \
                 of its reach from the start (≤ 0.40)",
                m.speed_h, m.path_turn_deg, m.closure
            ),
        ),
    }
}

#[cfg(test)]
mod tests {
    use glam::{DQuat, DVec3};

    use super::*;
    use crate::species;

    /// The dog standing for 4 s at 30 fps, its root moved by `path` and turned by `yaw` (radians
    /// about +Y) as functions of the time in seconds, its height scaled by `lower`.
    fn dog_clip(
        path: impl Fn(f64) -> DVec3,
        yaw: impl Fn(f64) -> f64,
        lower: impl Fn(f64) -> f64,
    ) -> (Skeleton, Clip) {
        let skeleton = species::find("dog").unwrap().skeleton().unwrap();
        let rest = skeleton.joints()[0].offset;
        let (fps, frames, n) = (30.0, 120, skeleton.len());
        let mut root = Vec::new();
        let mut rotations = vec![DQuat::IDENTITY; frames * n];
        for f in 0..frames {
            let t = f as f64 / fps;
            root.push(DVec3::new(0.0, rest.y * lower(t), 0.0) + path(t));
            rotations[f * n] = DQuat::from_rotation_y(yaw(t));
        }
        let clip = Clip::new(fps, n, root, rotations).unwrap();
        (skeleton, clip)
    }

    fn passes(expect: Expect, (skeleton, clip): &(Skeleton, Clip)) -> bool {
        judge(expect, &measure(skeleton, clip), Some(0.5)).0
    }

    #[test]
    fn a_standing_dog_stands_still_and_does_not_walk_turn_or_sit() {
        let still = dog_clip(|_| DVec3::ZERO, |_| 0.0, |_| 1.0);
        assert!(passes(Expect::StandStill, &still));
        for e in [
            Expect::Walk,
            Expect::Turn(Side::Left),
            Expect::Sit,
            Expect::LieDown,
            Expect::Jump,
            Expect::RearUp,
            Expect::RaisePaw(Side::Right),
            Expect::LowerHead,
        ] {
            assert!(!passes(e, &still), "{e:?}");
        }
    }

    #[test]
    fn walking_forward_backwards_and_sideways_are_told_apart() {
        let forward = dog_clip(|t| DVec3::new(0.0, 0.0, 0.8 * t), |_| 0.0, |_| 1.0);
        assert!(passes(Expect::Walk, &forward));
        assert!(passes(Expect::Run, &forward), "0.8 m/s ≥ 1.3 × 0.5");
        assert!(!passes(Expect::StandStill, &forward));
        assert!(!passes(Expect::Backwards, &forward));
        let back = dog_clip(|t| DVec3::new(0.0, 0.0, -0.4 * t), |_| 0.0, |_| 1.0);
        assert!(passes(Expect::Backwards, &back));
        assert!(!passes(Expect::Walk, &back));
        // Facing +Z, the dog's left is +X.
        let left = dog_clip(|t| DVec3::new(0.4 * t, 0.0, 0.0), |_| 0.0, |_| 1.0);
        assert!(passes(Expect::Sideways(Side::Left), &left));
        assert!(!passes(Expect::Sideways(Side::Right), &left));
    }

    #[test]
    fn a_left_turn_is_left_and_lowering_is_lying() {
        let turn = dog_clip(|_| DVec3::ZERO, |t| t / 4.0 * 1.6, |_| 1.0);
        let m = measure(&turn.0, &turn.1);
        assert!(m.turn_deg > 60.0, "{m:?}");
        assert!(passes(Expect::Turn(Side::Left), &turn));
        assert!(!passes(Expect::Turn(Side::Right), &turn));
        let down = dog_clip(|_| DVec3::ZERO, |_| 0.0, |t| 1.0 - 0.6 * (t / 4.0));
        assert!(passes(Expect::LieDown, &down));
        assert!(passes(Expect::LowerHead, &down));
        assert!(!passes(Expect::Sit, &down), "the head went down too");
    }

    #[test]
    fn a_circle_turns_and_closes_and_a_straight_walk_or_a_spin_is_none() {
        // 4 s round a circle of radius 0.6 m to the right (clockwise seen from above).
        let w = std::f64::consts::TAU / 4.0;
        let round = |t: f64| DVec3::new(0.6 * ((w * t).cos() - 1.0), 0.0, 0.6 * (w * t).sin());
        let circle = dog_clip(round, |t| -w * t, |_| 1.0);
        let m = measure(&circle.0, &circle.1);
        assert!(m.path_turn_deg < -270.0, "{m:?}");
        assert!(passes(Expect::Circle, &circle));
        let forward = dog_clip(|t| DVec3::new(0.0, 0.0, 0.8 * t), |_| 0.0, |_| 1.0);
        assert!(!passes(Expect::Circle, &forward));
        // Turning on the spot is no circle: the root does not travel.
        let spin = dog_clip(|_| DVec3::ZERO, |t| w * t, |_| 1.0);
        assert!(!passes(Expect::Circle, &spin));
        // Half a circle turns too little and ends across it.
        let half = dog_clip(|t| round(t / 2.0), |t| -w * t / 2.0, |_| 1.0);
        assert!(!passes(Expect::Circle, &half));
    }

    #[test]
    fn changes_of_posture_compare_the_start_with_the_end() {
        let sinking = dog_clip(|_| DVec3::ZERO, |_| 0.0, |t| 1.0 - 0.6 * (t / 4.0));
        assert!(passes(Expect::LieDownFromStanding, &sinking));
        assert!(!passes(Expect::StandUp, &sinking));
        let low = dog_clip(|_| DVec3::ZERO, |_| 0.0, |_| 0.4);
        assert!(
            !passes(Expect::LieDownFromStanding, &low),
            "lying throughout"
        );
        let rising = dog_clip(|_| DVec3::ZERO, |_| 0.0, |t| 0.4 + 0.6 * (t / 4.0));
        assert!(passes(Expect::StandUp, &rising));
        assert!(!passes(Expect::SitDown, &rising));
    }
}
