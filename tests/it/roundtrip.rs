//! BVH write → read keeps the motion within 1e-5, in every rotation order.

use glam::DVec3;
use proptest::prelude::*;

use omg::io::bvh::{parse, write, ReadOptions, WriteOptions};
use omg::motion::{fk, Clip, EulerOrder, Joint, JointId, Skeleton};

fn chain(n: usize, offsets: &[(f64, f64, f64)]) -> Skeleton {
    let joints = (0..n)
        .map(|i| Joint {
            name: format!("joint {i}"),
            parent: (i > 0).then_some(JointId(i / 2)),
            offset: DVec3::new(offsets[i].0, offsets[i].1, offsets[i].2),
            end_site: None,
        })
        .collect();
    Skeleton::new("rt", joints).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn bvh_round_trip_keeps_motion(
        n in 1usize..7,
        offsets in proptest::collection::vec((-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0), 7),
        angles in proptest::collection::vec((-3.1f64..3.1, -1.5f64..1.5, -3.1f64..3.1), 7 * 5),
        o in 0usize..6,
    ) {
        let order = EulerOrder::ALL[o];
        let s = chain(n, &offsets);
        let frames = 5;
        let mut rots = Vec::new();
        for f in 0..frames {
            for j in 0..n {
                let (a, b, c) = angles[f * 7 + j];
                rots.push(omg::motion::rotation::euler_to_quat(DVec3::new(a, b, c), EulerOrder::Yxz));
            }
        }
        let root = (0..frames).map(|f| DVec3::new(f as f64 * 0.1, 1.0, -0.2)).collect();
        let clip = Clip::new(24.0, n, root, rots).unwrap();
        let text = write(&s, &clip, WriteOptions { order });
        let back = parse(&text, std::path::Path::new("rt.bvh"), ReadOptions::default()).unwrap();
        prop_assert_eq!(back.clip.frames(), frames);
        prop_assert_eq!(back.clip.fps(), 24.0);
        prop_assert_eq!(back.skeleton.joint(JointId(0)).name.as_str(), "joint_0");
        // The file lists joints depth-first, so match them by name.
        let map: Vec<usize> = s
            .joints()
            .iter()
            .map(|j| back.skeleton.find(&j.name.replace(' ', "_")).unwrap().0)
            .collect();
        let a = fk::positions(&s, &clip);
        let b = fk::positions(&back.skeleton, &back.clip);
        for f in 0..frames {
            for j in 0..n {
                let (p, q) = (a[f * n + j], b[f * n + map[j]]);
                prop_assert!(p.distance(q) < 1e-5, "{} vs {}", p, q);
                let (qa, qb) = (clip.pose(f)[j], back.clip.pose(f)[map[j]]);
                prop_assert!(qa.dot(qb).abs() > 1.0 - 1e-9);
            }
        }
    }
}

#[test]
fn writer_unwraps_angles_between_frames() {
    let s = chain(1, &[(0.0, 0.0, 0.0)]);
    // A steady spin about Y past ±180°: the written Y angle keeps growing.
    let rots = (0..8)
        .map(|f| glam::DQuat::from_rotation_y(f as f64 * 0.8))
        .collect();
    let clip = Clip::new(30.0, 1, vec![DVec3::ZERO; 8], rots).unwrap();
    let text = write(&s, &clip, WriteOptions::default());
    let last: Vec<f64> = text
        .lines()
        .last()
        .unwrap()
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect();
    assert!(
        (last[5] - (7.0f64 * 0.8).to_degrees()).abs() < 1e-4,
        "{last:?}"
    );
}
