//! The proxy mesh: one box per bone, in the rest pose, rigidly skinned to the bone's joint.
//!
//! Shared by the glTF and USD writers so that any viewer shows a body. A bone runs from a joint to
//! each child (skinned to the joint) and from each leaf to its end site (skinned to the leaf).
//! Each box has 24 vertices (4 per face, so faces get flat normals) and 6 quads.

use glam::DVec3;

use crate::motion::skeleton::{JointId, Skeleton};

/// A quad mesh in rest world space, metres.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ProxyMesh {
    /// Vertex positions.
    pub positions: Vec<[f32; 3]>,
    /// Unit vertex normals (flat per face).
    pub normals: Vec<[f32; 3]>,
    /// The joint each vertex follows (weight 1).
    pub joints: Vec<u16>,
    /// Quads as four vertex indices, counter-clockwise seen from outside.
    pub quads: Vec<[u32; 4]>,
}

impl ProxyMesh {
    /// The proxy mesh of `skeleton` at rest. Bones shorter than 0.1 mm get no box.
    pub fn of(skeleton: &Skeleton) -> ProxyMesh {
        let rest = skeleton.rest_positions();
        let mut mesh = ProxyMesh::default();
        for (j, joint) in skeleton.joints().iter().enumerate() {
            if let Some(p) = joint.parent {
                mesh.add_box(rest[p.0], rest[j], p.0 as u16);
            }
            if skeleton.is_leaf(JointId(j)) {
                let tip = rest[j] + skeleton.end_site_or_default(JointId(j));
                mesh.add_box(rest[j], tip, j as u16);
            }
        }
        mesh
    }

    /// Triangle indices (two per quad).
    pub fn triangles(&self) -> Vec<u32> {
        self.quads
            .iter()
            .flat_map(|q| [q[0], q[1], q[2], q[0], q[2], q[3]])
            .collect()
    }

    fn add_box(&mut self, from: DVec3, to: DVec3, joint: u16) {
        let axis = to - from;
        let length = axis.length();
        if length < 1e-4 {
            return;
        }
        let d = axis / length;
        let half = (0.12 * length).clamp(0.004, 0.04);
        let u = d.any_orthonormal_vector() * half;
        let v = d.cross(u);
        // Corner c: bit 0 → +u, bit 1 → +v, bit 2 → at `to`.
        let corner = |c: usize| {
            let base = if c & 4 != 0 { to } else { from };
            let su = if c & 1 != 0 { 1.0 } else { -1.0 };
            let sv = if c & 2 != 0 { 1.0 } else { -1.0 };
            base + u * su + v * sv
        };
        // Faces as corner lists, counter-clockwise seen from outside, with outward normals.
        let faces: [([usize; 4], DVec3); 6] = [
            ([0, 2, 3, 1], -d),
            ([4, 5, 7, 6], d),
            ([0, 1, 5, 4], -v),
            ([2, 6, 7, 3], v),
            ([0, 4, 6, 2], -u),
            ([1, 3, 7, 5], u),
        ];
        for (corners, normal) in faces {
            let start = self.positions.len() as u32;
            let n = normal.normalize().as_vec3().to_array();
            for c in corners {
                self.positions.push(corner(c).as_vec3().to_array());
                self.normals.push(n);
                self.joints.push(joint);
            }
            self.quads.push([start, start + 1, start + 2, start + 3]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::skeleton::Joint;

    #[test]
    fn faces_wind_outward() {
        let s = Skeleton::new(
            "s",
            vec![Joint {
                name: "a".into(),
                parent: None,
                offset: DVec3::ZERO,
                end_site: Some(DVec3::Y),
            }],
        )
        .unwrap();
        let m = ProxyMesh::of(&s);
        assert_eq!(m.quads.len(), 6);
        for q in &m.quads {
            let p = |i: u32| glam::Vec3::from_array(m.positions[i as usize]);
            let n = (p(q[1]) - p(q[0])).cross(p(q[2]) - p(q[0])).normalize();
            let given = glam::Vec3::from_array(m.normals[q[0] as usize]);
            assert!(n.dot(given) > 0.99, "face normal {n} vs {given}");
        }
    }
}
