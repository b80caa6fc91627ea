//! Property tests: rotation conversions round-trip; FK keeps rest pose, bone lengths and is
//! equivariant under rigid root motion; resampling keeps the source frames.

use glam::{DMat3, DQuat, DVec3};
use proptest::prelude::*;

use omg::motion::rotation::*;
use omg::motion::{fk, resample::resample, Clip, Joint, JointId, Skeleton};

fn quat() -> impl Strategy<Value = DQuat> {
    (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0)
        .prop_filter("non-zero", |(a, b, c, d)| {
            a * a + b * b + c * c + d * d > 1e-3
        })
        .prop_map(|(x, y, z, w)| DQuat::from_xyzw(x, y, z, w).normalize())
}

fn same_rotation(a: DQuat, b: DQuat) -> bool {
    a.dot(b).abs() > 1.0 - 1e-9
}

/// A random tree of 1–8 joints with random offsets, and `frames` random poses.
fn skeleton_and_clip(frames: usize) -> impl Strategy<Value = (Skeleton, Clip)> {
    (1usize..8).prop_flat_map(move |n| {
        let parents = proptest::collection::vec(0usize..100, n);
        let offsets = proptest::collection::vec((-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0), n);
        let rots = proptest::collection::vec(quat(), n * frames);
        let roots = proptest::collection::vec((-5.0f64..5.0, -5.0f64..5.0, -5.0f64..5.0), frames);
        (parents, offsets, rots, roots).prop_map(move |(parents, offsets, rots, roots)| {
            let joints = (0..n)
                .map(|i| Joint {
                    name: format!("j{i}"),
                    parent: (i > 0).then(|| JointId(parents[i] % i)),
                    offset: DVec3::new(offsets[i].0, offsets[i].1, offsets[i].2),
                    end_site: None,
                })
                .collect();
            let skeleton = Skeleton::new("p", joints).unwrap();
            let root = roots.iter().map(|r| DVec3::new(r.0, r.1, r.2)).collect();
            let clip = Clip::new(30.0, n, root, rots).unwrap();
            (skeleton, clip)
        })
    })
}

proptest! {
    #[test]
    fn euler_round_trips_in_every_order(q in quat(), o in 0usize..6) {
        let order = EulerOrder::ALL[o];
        let e = quat_to_euler(q, order, None);
        prop_assert!(same_rotation(euler_to_quat(e, order), q));
        // With a previous value, the unwrapped angles are the same rotation, within π of it.
        let prev = e + DVec3::new(6.0, -7.0, 13.0);
        let u = quat_to_euler(q, order, Some(prev));
        prop_assert!(same_rotation(euler_to_quat(u, order), q));
    }

    #[test]
    fn sixd_and_matrix_round_trip(q in quat()) {
        prop_assert!(same_rotation(sixd_to_quat(quat_to_6d(q)), q));
        let m = DMat3::from_quat(q);
        prop_assert!(same_rotation(DQuat::from_mat3(&sixd_to_matrix(matrix_to_6d(&m))), q));
    }

    #[test]
    fn sixd_decoding_gives_a_rotation(v in proptest::array::uniform6(-2.0f64..2.0)) {
        let a = DVec3::new(v[0], v[1], v[2]);
        let b = DVec3::new(v[3], v[4], v[5]);
        prop_assume!(a.length() > 1e-2 && a.cross(b).length() > 1e-2);
        let m = sixd_to_matrix(v);
        prop_assert!((m.determinant() - 1.0).abs() < 1e-9);
        prop_assert!((m.transpose() * m - DMat3::IDENTITY).abs().to_cols_array().iter().all(|d| *d < 1e-9));
    }

    #[test]
    fn identity_pose_is_rest_pose((s, _c) in skeleton_and_clip(1)) {
        let root = s.joints()[0].offset;
        let clip = Clip::rest(&s, 30.0, 2, root).unwrap();
        let got = fk::positions(&s, &clip);
        for (f, chunk) in got.chunks(s.len()).enumerate() {
            for (p, r) in chunk.iter().zip(s.rest_positions()) {
                prop_assert!(p.distance(r) < 1e-12, "frame {}", f);
            }
        }
    }

    #[test]
    fn bone_lengths_are_kept((s, c) in skeleton_and_clip(3)) {
        let pos = fk::positions(&s, &c);
        for f in 0..c.frames() {
            for (j, joint) in s.joints().iter().enumerate().skip(1) {
                let p = joint.parent.unwrap().0;
                let d = pos[f * s.len() + j].distance(pos[f * s.len() + p]);
                prop_assert!((d - joint.offset.length()).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn root_motion_is_equivariant((s, c) in skeleton_and_clip(2), r in quat(), d in proptest::array::uniform3(-3.0f64..3.0)) {
        let d = DVec3::from_array(d);
        let n = s.len();
        let mut rots = c.rotations().to_vec();
        for f in 0..c.frames() { rots[f * n] = r * rots[f * n]; }
        let root: Vec<DVec3> = c.root_translation().iter().map(|t| r * *t + d).collect();
        let moved = Clip::new(c.fps(), n, root, rots).unwrap();
        let a = fk::positions(&s, &c);
        let b = fk::positions(&s, &moved);
        for (p, q) in a.iter().zip(&b) {
            prop_assert!((r * *p + d).distance(*q) < 1e-9);
        }
    }

    #[test]
    fn resampling_up_keeps_source_frames((s, c) in skeleton_and_clip(4), k in 2usize..4) {
        let up = resample(&c, c.fps() * k as f64).unwrap();
        prop_assert_eq!(up.frames(), (c.frames() - 1) * k + 1);
        let n = s.len();
        for f in 0..c.frames() {
            for j in 0..n {
                prop_assert!(same_rotation(up.pose(f * k)[j], c.pose(f)[j]));
            }
        }
        let back = resample(&up, c.fps()).unwrap();
        let (a, b) = (fk::positions(&s, &c), fk::positions(&s, &back));
        for (p, q) in a.iter().zip(&b) { prop_assert!(p.distance(*q) < 1e-9); }
    }
}

#[test]
fn slerp_halfway_between_axis_rotations() {
    let a = DQuat::from_rotation_y(0.0);
    let b = DQuat::from_rotation_y(1.0);
    assert!(same_rotation(slerp(a, b, 0.5), DQuat::from_rotation_y(0.5)));
    // The shorter arc is taken even when the signs disagree.
    assert!(same_rotation(
        slerp(a, -b, 0.5),
        DQuat::from_rotation_y(0.5)
    ));
}
