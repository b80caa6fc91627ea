//! A motion moved onto another quadruped rig: the source's body parts drive the rig's, whatever
//! either's joint count, proportions or rest pose.
//!
//! Per frame, in the rig's world (Y up, the source's heading and path):
//! - **Body**: the hips turn as the source's body frame (hips → chest forward, the legs' upper
//!   joints across) turns from its standing pose, after a turn about Y that faces the rig the
//!   source's way; they move along the source's hips path scaled by the ratio of standing hip
//!   heights (stride and root height by leg length).
//! - **Spine, neck, tail**: each rig bone turns as the source bone at the same fraction of the
//!   chain's rest arc length turns from its rest direction, so two spine joints drive four and
//!   the rig keeps its own rest curve (a fox's spine rising to the chest where a dog's falls).
//! - **Legs**: each rig joint takes the source leg's point at the same fraction of its rest arc
//!   length, the source shape scaled to the rig leg's length (a leg with an extra toe joint
//!   follows a shorter one); bones aim by the shortest rotation from where they point now.
//! - **Paws**: the rig's paw height over its rest clearance follows the source paw's over its
//!   floor contact (scaled), never under it; while the source paw is planted the rig's paw target
//!   is held where the contact began, and leg IK ([`chain::reach`]) puts the paw there.
//! - Joints the source does not drive (ears, jaw, anything unmapped) keep their rest pose
//!   relative to their parent; joints above the hips stay at rest.

use std::path::Path;

use glam::{DMat3, DMat4, DQuat, DVec3};

use super::chain;
use super::map::Mapping;
use super::Rig;
use crate::error::{Error, Result};

/// Fraction of the source's standing hip height under which a paw over its floor contact counts
/// as touching.
pub const CONTACT_HEIGHT: f64 = 0.04;
/// Paw speed, in source standing hip heights per second, under which a touching paw is planted.
pub const CONTACT_SPEED: f64 = 0.1;
/// Seconds over which a paw released from a plant blends back onto its free path.
pub const RELEASE: f64 = 0.1;
/// The fraction of a leg's length a planted paw may be from its upper joint: the hips come
/// down as far as needed (smoothly) so that planted paws reach the floor with the knee bent a
/// little.
pub const REACH: f64 = 0.97;
/// Seconds of the running windows that smooth the hips' drop.
pub const DROP_SMOOTHING: f64 = 0.15;

/// A source motion: its skeleton as a rig (rest pose = standing), its map and its frames.
#[derive(Clone, Debug)]
pub struct Source<'a> {
    /// The source skeleton in its standing pose.
    pub rig: &'a Rig,
    /// Its body parts.
    pub map: &'a Mapping,
    /// World positions, `frames × joints`, frame-major, in the source's units.
    pub positions: &'a [DVec3],
    /// Frames per second.
    pub fps: f64,
}

/// A motion on a rig: per frame, each joint's world rotation relative to its rest orientation
/// and its world position.
#[derive(Clone, Debug, PartialEq)]
pub struct Moved {
    /// Frames per second.
    pub fps: f64,
    /// Joints per frame (the rig's).
    pub joints: usize,
    /// `frames × joints` world rotations relative to rest: the joint's world orientation is
    /// `delta · rest_rotation`.
    pub delta: Vec<DQuat>,
    /// `frames × joints` world positions, the rig's units.
    pub position: Vec<DVec3>,
    /// Per frame and leg (the map's order), whether the source paw was planted.
    pub planted: Vec<[bool; 4]>,
    /// The turn about Y that faced the rig's rest pose the source's way.
    pub face: DQuat,
}

impl Moved {
    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.position.len() / self.joints.max(1)
    }

    /// Joint `j`'s world-space change at frame `t`, from its rest world position `rest` to where
    /// it is now: `T(position) · R(delta) · T(−rest)`. A joint's world matrix now is this times
    /// its rest world matrix.
    pub fn change(&self, t: usize, j: usize, rest: DVec3) -> DMat4 {
        let k = t * self.joints + j;
        DMat4::from_translation(self.position[k])
            * DMat4::from_quat(self.delta[k])
            * DMat4::from_translation(-rest)
    }

    /// The runs of frames (first, last; inclusive) in which leg `k`'s paw was planted.
    pub fn contacts(&self, k: usize) -> Vec<(usize, usize)> {
        let mut out: Vec<(usize, usize)> = Vec::new();
        for (t, p) in self.planted.iter().enumerate() {
            if !p[k] {
                continue;
            }
            match out.last_mut() {
                Some(run) if run.1 + 1 == t => run.1 = t,
                _ => out.push((t, t)),
            }
        }
        out
    }
}

/// One chain of corresponding joints: the rig's and the source's, each from a common start.
/// Legs take the source's shape ([`Pair::wanted`]); the others its bones' turns
/// ([`Pair::source_bone`]).
struct Pair {
    rig: Vec<usize>,
    src: Vec<usize>,
    /// The rig joints' arc-length parameters at rest.
    u_rig: Vec<f64>,
    /// The source joints' arc-length parameters at rest.
    u_src: Vec<f64>,
    /// Rig chain length ÷ source chain length.
    scale: f64,
}

impl Pair {
    fn new(rig: &Rig, rig_joints: Vec<usize>, src: &Rig, src_joints: Vec<usize>) -> Pair {
        let rest = |r: &Rig, js: &[usize]| js.iter().map(|&j| r.joints[j].rest).collect::<Vec<_>>();
        let (pr, ps) = (rest(rig, &rig_joints), rest(src, &src_joints));
        let (lr, ls) = (chain::length(&pr), chain::length(&ps));
        Pair {
            u_rig: chain::params(&pr),
            u_src: chain::params(&ps),
            scale: if ls > 1e-12 { lr / ls } else { 1.0 },
            rig: rig_joints,
            src: src_joints,
        }
    }

    /// The source bone (index of its first point) that drives rig bone `k` (from point `k` to
    /// `k + 1`): the one holding the middle of the rig bone's arc-length span.
    fn source_bone(&self, k: usize) -> usize {
        let mid = 0.5 * (self.u_rig[k] + self.u_rig[k + 1]);
        (0..self.src.len() - 1)
            .find(|&i| mid <= self.u_src[i + 1] && self.u_src[i + 1] > self.u_src[i])
            .unwrap_or(self.src.len().saturating_sub(2))
    }

    /// The rig chain's wanted points this frame: the source shape from `start` (the rig chain's
    /// first joint's position now), scaled to the rig chain's length.
    fn wanted(&self, src_now: &[DVec3], start: DVec3) -> Vec<DVec3> {
        let pts: Vec<DVec3> = self.src.iter().map(|&j| src_now[j]).collect();
        let origin = pts[0];
        self.u_rig
            .iter()
            .map(|&u| start + (chain::at(&pts, &self.u_src, u) - origin) * self.scale)
            .collect()
    }
}

/// The body frame (left, up, forward as columns: a rotation, identity for a body facing +Z)
/// from hips, chest and the four legs' upper
/// joints (map order: left front, right front, left hind, right hind).
fn body_frame(p: &[DVec3], m: &Mapping) -> DQuat {
    let upper = |k: usize| p[m.legs[k].joints[0]];
    let forward = (p[m.spine.last().copied().unwrap_or(m.head)] - p[m.hips])
        .try_normalize()
        .unwrap_or(DVec3::Z);
    let across = (upper(0) - upper(1)) + (upper(2) - upper(3));
    let left = (across - forward * across.dot(forward))
        .try_normalize()
        .unwrap_or_else(|| DVec3::Y.cross(forward).normalize_or(DVec3::X));
    let up = forward.cross(left);
    DQuat::from_mat3(&DMat3::from_cols(left, up, forward)).normalize()
}

/// What drives a rig joint.
#[derive(Clone, Copy, PartialEq)]
enum Drive {
    /// Above the hips: stays at rest.
    Still,
    /// The hips.
    Hips,
    /// Follows its parent (unmapped joints, chain ends).
    Parent,
    /// Aims at the wanted position of point `point` of chain `chain` (legs).
    Aim { chain: usize, point: usize },
    /// Turns as the source bone from `from` to `to` turns from its rest direction (spine, neck,
    /// tail).
    Turn { from: usize, to: usize },
    /// A paw: its rest orientation, turned only with the body's heading (soles stay flat).
    Paw,
}

/// The source motion moved onto `rig` (mapped by `map`); `path` names the rig in errors.
pub fn transfer(source: &Source, rig: &Rig, map: &Mapping, path: &Path) -> Result<Moved> {
    let (sr, sm) = (source.rig, source.map);
    let sn = sr.joints.len();
    if sn == 0 || source.positions.len() % sn != 0 || source.positions.is_empty() {
        return Err(Error::invalid(path, "the source motion has no frames"));
    }
    let frames = source.positions.len() / sn;
    let n = rig.joints.len();
    let rest: Vec<DVec3> = rig.joints.iter().map(|j| j.rest).collect();
    let src_rest: Vec<DVec3> = sr.joints.iter().map(|j| j.rest).collect();
    let src_at = |t: usize| &source.positions[t * sn..(t + 1) * sn];

    // Chains: spine from the hips to the chest, neck from the chest to the head, tail from
    // the hips, legs from their upper joints.
    let chest = |m: &Mapping| m.spine.last().copied().unwrap_or(m.hips);
    let mut pairs = Vec::new();
    let mut starts = vec![None; n];
    let with = |first: usize, rest: &[usize]| {
        [first]
            .into_iter()
            .chain(rest.iter().copied())
            .collect::<Vec<_>>()
    };
    pairs.push(Pair::new(
        rig,
        with(map.hips, &map.spine),
        sr,
        with(sm.hips, &sm.spine),
    ));
    let neck_rig: Vec<usize> = map.neck.iter().copied().chain([map.head]).collect();
    let neck_src: Vec<usize> = sm.neck.iter().copied().chain([sm.head]).collect();
    pairs.push(Pair::new(
        rig,
        with(chest(map), &neck_rig),
        sr,
        with(chest(sm), &neck_src),
    ));
    if !map.tail.is_empty() && !sm.tail.is_empty() {
        pairs.push(Pair::new(
            rig,
            with(map.hips, &map.tail),
            sr,
            with(sm.hips, &sm.tail),
        ));
    }
    let first_leg = pairs.len();
    for (leg, src_leg) in map.legs.iter().zip(&sm.legs) {
        pairs.push(Pair::new(
            rig,
            leg.joints.clone(),
            sr,
            src_leg.joints.clone(),
        ));
        starts[leg.joints[0]]
            .get_or_insert_with(Vec::new)
            .push(pairs.len() - 1);
    }
    let mut drive = vec![Drive::Parent; n];
    for &j in &rig.ancestry(map.hips)[1..] {
        drive[j] = Drive::Still;
    }
    drive[map.hips] = Drive::Hips;
    for (c, pair) in pairs.iter().enumerate() {
        for (k, &j) in pair.rig.iter().enumerate().take(pair.rig.len() - 1) {
            if j == map.hips {
                continue;
            }
            drive[j] = if c >= first_leg {
                Drive::Aim {
                    chain: c,
                    point: k + 1,
                }
            } else {
                let i = pair.source_bone(k);
                Drive::Turn {
                    from: pair.src[i],
                    to: pair.src[i + 1],
                }
            };
        }
    }
    for leg in &map.legs {
        drive[*leg.joints.last().expect("leg")] = Drive::Paw;
    }
    // Which rig joint each aiming joint aims along (its successor in the chain).
    let mut next = vec![usize::MAX; n];
    for pair in &pairs {
        for w in pair.rig.windows(2) {
            next[w[0]] = w[1];
        }
    }

    // Scale: standing hip heights over the paws.
    let mean_y = |ps: &[DVec3], m: &Mapping| {
        m.legs
            .iter()
            .map(|l| ps[*l.joints.last().expect("leg")].y)
            .sum::<f64>()
            / 4.0
    };
    let src_stand = src_rest[sm.hips].y - mean_y(&src_rest, sm);
    let rig_stand = rest[map.hips].y - mean_y(&rest, map);
    if src_stand <= 0.0 || rig_stand <= 0.0 {
        return Err(Error::invalid(
            path,
            "the hips are not above the paws in the rest pose: a rig to animate stands on its legs",
        ));
    }
    let scale = rig_stand / src_stand;
    let paw = |m: &Mapping, k: usize| *m.legs[k].joints.last().expect("leg");
    // Each source paw's floor: its lowest height in the clip.
    let src_floor: Vec<f64> = (0..4)
        .map(|k| {
            (0..frames)
                .map(|t| src_at(t)[paw(sm, k)].y)
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let floor_mean = src_floor.iter().sum::<f64>() / 4.0;
    let rig_clear: Vec<f64> = (0..4).map(|k| rest[paw(map, k)].y).collect();
    let planted: Vec<[bool; 4]> = (0..frames)
        .map(|t| {
            std::array::from_fn(|k| {
                let p = src_at(t)[paw(sm, k)];
                let q = src_at(if t > 0 {
                    t - 1
                } else {
                    (t + 1).min(frames - 1)
                })[paw(sm, k)];
                let speed = DVec3::new(p.x - q.x, 0.0, p.z - q.z).length() * source.fps;
                p.y - src_floor[k] < CONTACT_HEIGHT * src_stand && speed < CONTACT_SPEED * src_stand
            })
        })
        .collect();
    // The rig turned about Y to face the source's way at rest, then as the source's body turns.
    let flat = |q: DQuat| {
        let f = q * DVec3::Z;
        DVec3::new(f.x, 0.0, f.z)
            .try_normalize()
            .unwrap_or(DVec3::Z)
    };
    let body_src = body_frame(&src_rest, sm);
    let face = chain::swing(flat(body_frame(&rest, map)), flat(body_src));
    let src_body_rest_inv = body_src.inverse();
    let hips0 = src_at(0)[sm.hips];
    let release = (RELEASE * source.fps).round().max(1.0) as usize;
    let order = rig.order();
    let leg_lengths: Vec<Vec<f64>> = pairs[first_leg..]
        .iter()
        .map(|p| {
            p.rig
                .windows(2)
                .map(|w| rest[w[0]].distance(rest[w[1]]))
                .collect()
        })
        .collect();

    // One pass over the frames with the hips lowered by `drop[t]`; also returns, per frame, how
    // far the hips would have to come down for every planted paw to reach its target.
    let pass = |drop: &[f64]| {
        // Per leg: the held target of the current plant, and the frames since its release.
        let mut held: [Option<DVec3>; 4] = [None; 4];
        let mut since: [(usize, DVec3); 4] = [(usize::MAX, DVec3::ZERO); 4];
        let mut delta = Vec::with_capacity(frames * n);
        let mut position = Vec::with_capacity(frames * n);
        let mut short = vec![0.0f64; frames];
        let mut d = vec![DQuat::IDENTITY; n];
        let mut x = rest.clone();
        let mut wanted: Vec<Vec<DVec3>> = vec![Vec::new(); pairs.len()];
        for t in 0..frames {
            let now = src_at(t);
            for &j in &order {
                match drive[j] {
                    Drive::Still => {
                        d[j] = DQuat::IDENTITY;
                        x[j] = rest[j];
                    }
                    Drive::Hips => {
                        d[j] = (body_frame(now, sm) * src_body_rest_inv * face).normalize();
                        let h = now[sm.hips];
                        x[j] = DVec3::new(
                            rest[j].x + scale * (h.x - hips0.x),
                            rest[j].y + scale * (h.y - floor_mean - src_stand) - drop[t],
                            rest[j].z + scale * (h.z - hips0.z),
                        );
                    }
                    _ => {
                        let p = rig.joints[j].parent.expect("roots are still");
                        d[j] = if drive[j] == Drive::Paw {
                            chain::swing(DVec3::Z, flat(d[map.hips]))
                        } else {
                            d[p]
                        };
                        x[j] = x[p] + d[p] * (rest[j] - rest[p]);
                    }
                }
                for &c in starts[j].iter().flatten() {
                    let mut w = pairs[c].wanted(now, x[j]);
                    if c >= first_leg {
                        let k = c - first_leg;
                        let last = w.len() - 1;
                        let y = rig_clear[k] + scale * (now[paw(sm, k)].y - src_floor[k]);
                        let free = DVec3::new(w[last].x, y.max(rig_clear[k]), w[last].z);
                        let target = if planted[t][k] {
                            let h =
                                *held[k].get_or_insert(DVec3::new(free.x, rig_clear[k], free.z));
                            since[k] = (0, h);
                            let reach = REACH * leg_lengths[k].iter().sum::<f64>();
                            let (dy, dh) = (x[j].y - h.y, (x[j] - h).with_y(0.0).length());
                            let need = dy - (reach * reach - dh * dh).max(0.0).sqrt();
                            short[t] = short[t].max(need);
                            h
                        } else {
                            held[k] = None;
                            let (frames_since, from) = &mut since[k];
                            if *frames_since < release {
                                *frames_since += 1;
                                from.lerp(free, *frames_since as f64 / (release + 1) as f64)
                            } else {
                                free
                            }
                        };
                        w[0] = x[j];
                        chain::reach(&mut w, &leg_lengths[k], target, 16);
                    }
                    wanted[c] = w;
                }
                let aim = match drive[j] {
                    Drive::Aim { chain: c, point } => Some(wanted[c][point] - x[j]),
                    Drive::Turn { from, to } => {
                        let turn = chain::swing(src_rest[to] - src_rest[from], now[to] - now[from]);
                        Some(turn * (face * (rest[next[j]] - rest[j])))
                    }
                    _ => None,
                };
                if let Some(aim) = aim {
                    let bone = d[j] * (rest[next[j]] - rest[j]);
                    d[j] = (chain::swing(bone, aim) * d[j]).normalize();
                }
            }
            delta.extend_from_slice(&d);
            position.extend_from_slice(&x);
        }
        (delta, position, short)
    };
    let (_, _, short) = pass(&vec![0.0; frames]);
    let drop = smooth_drop(&short, (DROP_SMOOTHING * source.fps).round() as usize);
    let (delta, position, _) = pass(&drop);
    Ok(Moved {
        fps: source.fps,
        joints: n,
        delta,
        position,
        planted,
        face,
    })
}

/// The hips' drop per frame from the shortfalls `short`: each frame's at least as low as any
/// frame within `w` needs (a running maximum), then a running mean over `w` each side, so the
/// body settles onto a planted paw instead of jumping down to it.
fn smooth_drop(short: &[f64], w: usize) -> Vec<f64> {
    let n = short.len();
    let window = |t: usize, w: usize| t.saturating_sub(w)..(t + w + 1).min(n);
    let peak: Vec<f64> = (0..n)
        .map(|t| short[window(t, 2 * w)].iter().copied().fold(0.0, f64::max))
        .collect();
    (0..n)
        .map(|t| {
            let r = window(t, w);
            let len = r.len() as f64;
            peak[r].iter().sum::<f64>() / len
        })
        .collect()
}
