//! How closely a retargeted motion follows its source: the primal joints' trajectories (root,
//! four paws, head) of both, each normalised by its own standing hip height, compared frame by
//! frame; plus floor contact and sides. `omg retarget` prints it, the tests bound it.

use glam::{DQuat, DVec3};
use serde::Serialize;

use super::map::Mapping;
use super::transfer::{Moved, Source};
use super::Rig;

/// How far (standing hip heights) a paw must be across the body's midline from its own side to
/// count as having swapped sides.
pub const SIDE_MARGIN: f64 = 0.05;

/// Errors in standing hip heights (mean over frames, and the worst frame) and contact facts.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Fidelity {
    /// The root's path (displacement from the first frame).
    pub root: (f64, f64),
    /// Each paw's motion relative to the root in the body's heading frame (displacement from
    /// the first frame), map order:
    /// left front, right front, left hind, right hind.
    pub paws: [(f64, f64); 4],
    /// The head's motion relative to the root, in the body's heading frame.
    pub head: (f64, f64),
    /// The highest a rig paw stood over its rest clearance while its source paw was planted,
    /// in the rig's units.
    pub planted_lift: f64,
    /// The deepest a rig paw went under its rest clearance (rig units; 0 when never).
    pub under_floor: f64,
    /// Frames in which a rig paw was clearly across the body's midline from its own side while
    /// the source's was not.
    pub side_swaps: usize,
}

/// The standing hip height of a rig mapped by `m`: hips over the paws' mean height.
pub fn standing_height(rig: &Rig, m: &Mapping) -> f64 {
    let paws: f64 = m
        .legs
        .iter()
        .map(|l| rig.joints[*l.joints.last().expect("leg")].rest.y)
        .sum::<f64>()
        / m.legs.len() as f64;
    rig.joints[m.hips].rest.y - paws
}

/// The fidelity of `moved` (on `rig`, mapped by `map`) to `source`.
pub fn measure(source: &Source, moved: &Moved, rig: &Rig, map: &Mapping) -> Fidelity {
    let (sn, n) = (source.rig.joints.len(), moved.joints);
    let frames = moved.frames();
    let (hs, hr) = (
        standing_height(source.rig, source.map),
        standing_height(rig, map),
    );
    let src = |t: usize, j: usize| source.positions[t * sn + j];
    let dst = |t: usize, j: usize| moved.position[t * n + j];
    let heading = |a: DVec3, b: DVec3| {
        let f = DVec3::new(b.x - a.x, 0.0, b.z - a.z);
        f.try_normalize().unwrap_or(DVec3::Z)
    };
    // The body's left, level: from its right legs' upper joints to its left ones.
    let across = |p: &dyn Fn(usize) -> DVec3, m: &Mapping| {
        let up = |k: usize| p(m.legs[k].joints[0]);
        heading(up(1) + up(3), up(0) + up(2))
    };
    // Each body's heading per frame (a turn about Y from facing +Z), so that paws and head are
    // compared in the body's own frame: a long fox turning swings its paws farther in the world
    // than a short dog, and that is proportion, not error.
    let yaw = |p: &dyn Fn(usize) -> DVec3, m: &Mapping| {
        super::chain::swing(DVec3::Z, across(p, m).cross(DVec3::Y))
    };
    let src_yaw: Vec<DQuat> = (0..frames)
        .map(|t| yaw(&|j| src(t, j), source.map).inverse())
        .collect();
    let rig_yaw: Vec<DQuat> = (0..frames)
        .map(|t| yaw(&|j| dst(t, j), map).inverse())
        .collect();
    let track = |f: &dyn Fn(usize) -> (DVec3, DVec3)| {
        let (s0, r0) = f(0);
        let errs: Vec<f64> = (0..frames)
            .map(|t| {
                let (s, r) = f(t);
                ((s - s0) / hs - (r - r0) / hr).length()
            })
            .collect();
        let mean = errs.iter().sum::<f64>() / frames as f64;
        (mean, errs.iter().copied().fold(0.0, f64::max))
    };
    let relative = |sj: usize, rj: usize| {
        let (src_yaw, rig_yaw) = (&src_yaw, &rig_yaw);
        move |t: usize| {
            (
                src_yaw[t] * (src(t, sj) - src(t, source.map.hips)),
                rig_yaw[t] * (dst(t, rj) - dst(t, map.hips)),
            )
        }
    };
    let root = track(&|t| (src(t, source.map.hips), dst(t, map.hips)));
    let paw = |m: &Mapping, k: usize| *m.legs[k].joints.last().expect("leg");
    let paws = std::array::from_fn(|k| track(&relative(paw(source.map, k), paw(map, k))));
    let head = track(&relative(source.map.head, map.head));
    let mut planted_lift: f64 = 0.0;
    let mut under_floor: f64 = 0.0;
    let mut side_swaps = 0;
    for t in 0..frames {
        let (sa, ra) = (
            across(&|j| src(t, j), source.map),
            across(&|j| dst(t, j), map),
        );
        let mut swapped = false;
        for k in 0..map.legs.len() {
            let (sj, rj) = (paw(source.map, k), paw(map, k));
            let lift = dst(t, rj).y - rig.joints[rj].rest.y;
            if moved.planted[t][k] {
                planted_lift = planted_lift.max(lift);
            }
            under_floor = under_floor.max(-lift);
            // Sideways from the body's midline toward the leg's own side, in standing hip
            // heights: the rig's paw clearly across the midline where the source's is not is a
            // swap (where the source paw crosses under the body the rig need not follow).
            let own = if map.legs[k].side == super::map::Side::Left {
                1.0
            } else {
                -1.0
            };
            let s_side = own * (src(t, sj) - src(t, source.map.hips)).dot(sa) / hs;
            let r_side = own * (dst(t, rj) - dst(t, map.hips)).dot(ra) / hr;
            if r_side < -SIDE_MARGIN && s_side > SIDE_MARGIN {
                swapped = true;
            }
        }
        side_swaps += usize::from(swapped);
    }
    Fidelity {
        root,
        paws,
        head,
        planted_lift,
        under_floor,
        side_swaps,
    }
}
