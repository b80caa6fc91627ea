//! Inverse kinematics: world joint positions → a [`Clip`] of local rotations on a given skeleton.
//!
//! Per frame, in joint order (parents first), each joint gets a world rotation `W_j`:
//! - two or more children whose rest offsets are not collinear: the rotation that best maps the rest
//!   child directions onto the observed ones (weighted by rest bone length), by Horn's closed-form
//!   quaternion method (the top eigenvector of a symmetric 4×4 matrix, found by Jacobi sweeps);
//! - one child (or collinear children, then the longest): the shortest arc from the parent-rotated
//!   rest direction `W_parent · d` to the observed direction, composed with `W_parent`, so the bone
//!   adds no twist of its own and the parent's twist carries on down the chain;
//! - leaves, and joints whose child bones have zero length (at rest or observed): `W_parent`.
//!
//! Then `q_j = W_parent⁻¹ · W_j`, and each joint's quaternions are kept sign-continuous across frames.
//! Bone *directions* are reproduced exactly wherever the observed child layout of a joint is a rigid
//! rotation of its rest layout; twist about a single-child bone is not observable and is left minimal.

use glam::{DQuat, DVec3};

use crate::error::{Error, Result};
use crate::motion::clip::Clip;
use crate::motion::skeleton::{JointId, Skeleton};

/// Shorter bones than this (metres) count as zero-length.
const ZERO_LENGTH: f64 = 1e-9;

/// Rest directions whose pairwise cross products all stay below this (sine of the angle) are
/// treated as collinear.
const COLLINEAR_SINE: f64 = 1e-6;

/// How a joint's world rotation is found.
#[derive(Clone, Debug)]
enum Fit {
    /// Same world rotation as the parent.
    Inherit,
    /// Shortest arc onto the direction of this child.
    Arc(JointId),
    /// Best-fit rotation of these (non-collinear, non-zero) children.
    Best(Vec<JointId>),
}

/// A clip on `skeleton` whose forward kinematics follow `positions` at `fps` frames per second.
///
/// `positions` holds `frames × joints` world positions in metres, frame-major, joints in the
/// skeleton's order. The root translation of each frame is the observed root position (the root's
/// rest offset is ignored). Errors if the slice is empty, not a multiple of the joint count, or
/// holds non-finite values.
pub fn clip_from_positions(skeleton: &Skeleton, positions: &[DVec3], fps: f64) -> Result<Clip> {
    let n = skeleton.len();
    if positions.is_empty() || positions.len() % n != 0 {
        return Err(Error::Clip(format!(
            "inverse kinematics needs frames × {n} positions for skeleton '{}', got {}",
            skeleton.name(),
            positions.len()
        )));
    }
    if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
        return Err(Error::Clip(format!(
            "inverse kinematics: position of joint {} at frame {} is not finite",
            i % n,
            i / n
        )));
    }
    let fits = plan(skeleton);
    let frames = positions.len() / n;
    let mut root = Vec::with_capacity(frames);
    let mut rotations: Vec<DQuat> = Vec::with_capacity(frames * n);
    let mut world = vec![DQuat::IDENTITY; n];
    for f in 0..frames {
        let pose = &positions[f * n..(f + 1) * n];
        root.push(pose[0]);
        for (j, joint) in skeleton.joints().iter().enumerate() {
            let parent = joint.parent.map_or(DQuat::IDENTITY, |p| world[p.0]);
            world[j] = world_rotation(skeleton, &fits[j], JointId(j), pose, parent);
            let mut local = (parent.inverse() * world[j]).normalize();
            let flip = match f {
                0 => local.w < 0.0,
                _ => local.dot(rotations[(f - 1) * n + j]) < 0.0,
            };
            if flip {
                local = -local;
            }
            rotations.push(local);
        }
    }
    Clip::new(fps, n, root, rotations)
}

/// The fit of every joint, from the rest offsets of its children.
fn plan(skeleton: &Skeleton) -> Vec<Fit> {
    (0..skeleton.len())
        .map(|j| {
            let children: Vec<JointId> = skeleton
                .children(JointId(j))
                .iter()
                .copied()
                .filter(|&c| skeleton.joint(c).offset.length() > ZERO_LENGTH)
                .collect();
            fit_of(skeleton, children)
        })
        .collect()
}

/// The fit for a joint whose usable (non-zero) children are `children`.
fn fit_of(skeleton: &Skeleton, children: Vec<JointId>) -> Fit {
    let rest = |c: &JointId| skeleton.joint(*c).offset;
    let dirs: Vec<DVec3> = children.iter().map(|c| rest(c).normalize()).collect();
    if non_collinear(&dirs) {
        return Fit::Best(children);
    }
    let longest = children
        .iter()
        .max_by(|a, b| rest(a).length().total_cmp(&rest(b).length()));
    longest.map_or(Fit::Inherit, |&c| Fit::Arc(c))
}

/// Whether some two of the unit directions `dirs` are not parallel (or anti-parallel).
fn non_collinear(dirs: &[DVec3]) -> bool {
    dirs.iter().enumerate().any(|(i, a)| {
        dirs[i + 1..]
            .iter()
            .any(|b| a.cross(*b).length() > COLLINEAR_SINE)
    })
}

/// World rotation of joint `j` in the frame `pose`, given its parent's world rotation.
fn world_rotation(
    skeleton: &Skeleton,
    fit: &Fit,
    j: JointId,
    pose: &[DVec3],
    parent: DQuat,
) -> DQuat {
    let observed = |c: JointId| pose[c.0] - pose[j.0];
    match fit {
        Fit::Inherit => parent,
        Fit::Arc(c) => {
            let seen = observed(*c);
            if seen.length() <= ZERO_LENGTH {
                return parent;
            }
            let from = (parent * skeleton.joint(*c).offset).normalize();
            (DQuat::from_rotation_arc(from, seen.normalize()) * parent).normalize()
        }
        Fit::Best(children) => {
            let usable: Vec<JointId> = children
                .iter()
                .copied()
                .filter(|&c| observed(c).length() > ZERO_LENGTH)
                .collect();
            if usable.len() < children.len() {
                // Some child collapsed onto this joint in this frame: fit the rest.
                return match fit_of(skeleton, usable) {
                    Fit::Best(c) => best_fit(skeleton, &c, observed),
                    other => world_rotation(skeleton, &other, j, pose, parent),
                };
            }
            best_fit(skeleton, children, observed)
        }
    }
}

/// Horn's best-fit rotation taking the rest offsets of `children` onto their observed vectors.
fn best_fit(
    skeleton: &Skeleton,
    children: &[JointId],
    observed: impl Fn(JointId) -> DVec3,
) -> DQuat {
    let pairs: Vec<(DVec3, DVec3, f64)> = children
        .iter()
        .map(|&c| {
            let rest = skeleton.joint(c).offset;
            (rest.normalize(), observed(c).normalize(), rest.length())
        })
        .collect();
    best_rotation(&pairs)
}

/// The unit quaternion `q` maximising `Σ w · (q·a)·b` over `(a, b, w)` triples of unit vectors and
/// weights (Horn 1987, "Closed-form solution of absolute orientation using unit quaternions").
pub(crate) fn best_rotation(pairs: &[(DVec3, DVec3, f64)]) -> DQuat {
    // S[r][c] = Σ w · a_r · b_c.
    let mut s = [[0.0f64; 3]; 3];
    for (a, b, w) in pairs {
        let (a, b) = (a.to_array(), b.to_array());
        for r in 0..3 {
            for c in 0..3 {
                s[r][c] += w * a[r] * b[c];
            }
        }
    }
    let [[xx, xy, xz], [yx, yy, yz], [zx, zy, zz]] = s;
    let n = [
        [xx + yy + zz, yz - zy, zx - xz, xy - yx],
        [yz - zy, xx - yy - zz, xy + yx, zx + xz],
        [zx - xz, xy + yx, -xx + yy - zz, yz + zy],
        [xy - yx, zx + xz, yz + zy, -xx - yy + zz],
    ];
    let [w, x, y, z] = top_eigenvector(n);
    DQuat::from_xyzw(x, y, z, w).normalize()
}

/// The eigenvector of the largest eigenvalue of symmetric `a`, by cyclic Jacobi rotations.
fn top_eigenvector(mut a: [[f64; 4]; 4]) -> [f64; 4] {
    let mut v = [[0.0f64; 4]; 4];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    let scale: f64 = a.iter().flatten().map(|x| x * x).sum();
    for _sweep in 0..64 {
        let off: f64 = (0..4)
            .flat_map(|p| (p + 1..4).map(move |q| (p, q)))
            .map(|(p, q)| a[p][q] * a[p][q])
            .sum();
        if off <= 1e-32 * scale || off == 0.0 {
            break;
        }
        for p in 0..3 {
            for q in p + 1..4 {
                if a[p][q] == 0.0 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for row in a.iter_mut().chain(v.iter_mut()) {
                    let (kp, kq) = (row[p], row[q]);
                    row[p] = c * kp - s * kq;
                    row[q] = s * kp + c * kq;
                }
                let (rp, rq) = (a[p], a[q]);
                a[p] = std::array::from_fn(|k| c * rp[k] - s * rq[k]);
                a[q] = std::array::from_fn(|k| s * rp[k] + c * rq[k]);
            }
        }
    }
    let k = (0..4)
        .max_by(|&i, &j| a[i][i].total_cmp(&a[j][j]))
        .expect("four eigenvalues");
    [v[0][k], v[1][k], v[2][k], v[3][k]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::fk;
    use crate::motion::skeleton::Joint;
    use proptest::prelude::*;

    fn skeleton(parts: &[(usize, DVec3)]) -> Skeleton {
        let mut joints = vec![Joint {
            name: "j0".into(),
            parent: None,
            offset: DVec3::new(0.0, 1.0, 0.0),
            end_site: None,
        }];
        for (i, (parent, offset)) in parts.iter().enumerate() {
            joints.push(Joint {
                name: format!("j{}", i + 1),
                parent: Some(JointId(*parent)),
                offset: *offset,
                end_site: None,
            });
        }
        Skeleton::new("random", joints).unwrap()
    }

    /// Whether every joint with two or more children has a clearly non-collinear layout.
    fn well_conditioned(s: &Skeleton) -> bool {
        (0..s.len()).all(|j| {
            let dirs: Vec<DVec3> = s
                .children(JointId(j))
                .iter()
                .map(|&c| s.joint(c).offset.normalize())
                .collect();
            dirs.len() < 2
                || dirs
                    .iter()
                    .enumerate()
                    .any(|(i, a)| dirs[i + 1..].iter().any(|b| a.cross(*b).length() > 0.2))
        })
    }

    fn max_error(a: &[DVec3], b: &[DVec3]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| x.distance(*y))
            .fold(0.0, f64::max)
    }

    fn vec3() -> impl Strategy<Value = DVec3> {
        (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64).prop_map(|(x, y, z)| DVec3::new(x, y, z))
    }

    proptest! {
        #[test]
        fn fk_of_ik_reproduces_positions(
            parts in prop::collection::vec((0.0..1.0f64, vec3()), 1..14),
            poses in prop::collection::vec((vec3(), prop::collection::vec(vec3(), 14)), 1..4),
        ) {
            let parts: Vec<(usize, DVec3)> = parts
                .iter()
                .enumerate()
                .map(|(i, (u, o))| (((*u * (i + 1) as f64) as usize).min(i), *o))
                .collect();
            prop_assume!(parts.iter().all(|(_, o)| o.length() > 0.05));
            let s = skeleton(&parts);
            prop_assume!(well_conditioned(&s));
            let n = s.len();
            let root: Vec<DVec3> = poses.iter().map(|(t, _)| *t).collect();
            let rotations: Vec<DQuat> = poses
                .iter()
                .flat_map(|(_, r)| r[..n].iter().map(|v| DQuat::from_scaled_axis(*v * 3.0)))
                .collect();
            let clip = Clip::new(30.0, n, root, rotations).unwrap();
            let positions = fk::positions(&s, &clip);
            let back = clip_from_positions(&s, &positions, 30.0).unwrap();
            prop_assert_eq!(back.frames(), clip.frames());
            let err = max_error(&fk::positions(&s, &back), &positions);
            prop_assert!(err < 1e-6, "max error {} m", err);
        }
    }

    #[test]
    fn horn_recovers_a_rotation() {
        let q = DQuat::from_scaled_axis(DVec3::new(0.4, -2.1, 1.3));
        let dirs = [DVec3::X, DVec3::new(0.3, 0.9, 0.1).normalize(), DVec3::Z];
        let pairs: Vec<_> = dirs.iter().map(|&a| (a, q * a, 1.0)).collect();
        let got = best_rotation(&pairs);
        assert!(got.dot(q).abs() > 1.0 - 1e-12, "{got} vs {q}");
    }

    #[test]
    fn zero_length_bones_and_leaves_inherit() {
        // j1 is a zero-length bone on j0; j2 hangs off j1; j3 is a leaf.
        let s = skeleton(&[
            (0, DVec3::ZERO),
            (1, DVec3::new(0.0, 0.5, 0.0)),
            (2, DVec3::new(0.2, 0.0, 0.0)),
        ]);
        let rotations = vec![
            DQuat::from_rotation_z(0.7),
            DQuat::from_rotation_x(0.3),
            DQuat::from_rotation_y(1.1),
            DQuat::from_rotation_x(-0.4),
        ];
        let clip = Clip::new(20.0, 4, vec![DVec3::ONE], rotations).unwrap();
        let positions = fk::positions(&s, &clip);
        let back = clip_from_positions(&s, &positions, 20.0).unwrap();
        assert!(max_error(&fk::positions(&s, &back), &positions) < 1e-12);
        assert_eq!(back.pose(0)[3], DQuat::IDENTITY);
        assert!(back.pose(0)[0].angle_between(DQuat::IDENTITY) < 1e-12);
    }

    #[test]
    fn rotations_stay_sign_continuous() {
        let s = skeleton(&[
            (0, DVec3::new(0.0, 0.0, 0.5)),
            (0, DVec3::new(0.4, 0.0, 0.0)),
        ]);
        let frames = 40;
        let rotations: Vec<DQuat> = (0..frames)
            .flat_map(|f| {
                let yaw = DQuat::from_rotation_y(f as f64 * 0.3);
                [yaw, DQuat::IDENTITY, DQuat::IDENTITY]
            })
            .collect();
        let clip = Clip::new(20.0, 3, vec![DVec3::ZERO; frames], rotations).unwrap();
        let back = clip_from_positions(&s, &fk::positions(&s, &clip), 20.0).unwrap();
        for f in 1..frames {
            assert!(back.pose(f)[0].dot(back.pose(f - 1)[0]) > 0.0, "frame {f}");
        }
        assert!(clip_from_positions(&s, &[DVec3::ZERO; 4], 20.0).is_err());
    }
}
