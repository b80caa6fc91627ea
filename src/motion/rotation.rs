//! Rotation representations and the conversions between them.
//!
//! Representations: unit quaternions ([`DQuat`]), 3×3 matrices ([`DMat3`], column-major, acting on
//! column vectors), the 6D representation of Zhou et al. 2019 (the first two *columns* of the matrix,
//! `[c0.x, c0.y, c0.z, c1.x, c1.y, c1.z]`) and Euler angles in any of the six Tait–Bryan orders.
//!
//! Euler orders are named the way BVH lists its channels: [`EulerOrder::Zxy`] means
//! `R = Rz(a) · Rx(b) · Ry(c)`, so Y is applied to a vector first. Angles are radians here; the
//! BVH module converts degrees at the file boundary.

use std::fmt;
use std::str::FromStr;

use glam::{DMat3, DQuat, DVec3};

/// A coordinate axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Axis {
    /// The X axis.
    X,
    /// The Y axis (up).
    Y,
    /// The Z axis.
    Z,
}

impl Axis {
    /// Index of the axis: X 0, Y 1, Z 2.
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }

    /// The unit vector along the axis.
    pub fn unit(self) -> DVec3 {
        match self {
            Axis::X => DVec3::X,
            Axis::Y => DVec3::Y,
            Axis::Z => DVec3::Z,
        }
    }

    /// The rotation by `angle` radians about this axis.
    pub fn rotation(self, angle: f64) -> DQuat {
        match self {
            Axis::X => DQuat::from_rotation_x(angle),
            Axis::Y => DQuat::from_rotation_y(angle),
            Axis::Z => DQuat::from_rotation_z(angle),
        }
    }

    /// The axis' letter, upper case.
    pub fn letter(self) -> char {
        match self {
            Axis::X => 'X',
            Axis::Y => 'Y',
            Axis::Z => 'Z',
        }
    }
}

/// One of the six Tait–Bryan Euler orders, named in BVH channel order (`Zxy`: `R = Rz·Rx·Ry`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum EulerOrder {
    /// `R = Rx·Ry·Rz`.
    Xyz,
    /// `R = Rx·Rz·Ry`.
    Xzy,
    /// `R = Ry·Rx·Rz`.
    Yxz,
    /// `R = Ry·Rz·Rx`.
    Yzx,
    /// `R = Rz·Rx·Ry`, the BVH default.
    #[default]
    Zxy,
    /// `R = Rz·Ry·Rx`.
    Zyx,
}

impl EulerOrder {
    /// All six orders.
    pub const ALL: [EulerOrder; 6] = [
        EulerOrder::Xyz,
        EulerOrder::Xzy,
        EulerOrder::Yxz,
        EulerOrder::Yzx,
        EulerOrder::Zxy,
        EulerOrder::Zyx,
    ];

    /// The three axes in listed (multiplication) order.
    pub fn axes(self) -> [Axis; 3] {
        use Axis::*;
        match self {
            EulerOrder::Xyz => [X, Y, Z],
            EulerOrder::Xzy => [X, Z, Y],
            EulerOrder::Yxz => [Y, X, Z],
            EulerOrder::Yzx => [Y, Z, X],
            EulerOrder::Zxy => [Z, X, Y],
            EulerOrder::Zyx => [Z, Y, X],
        }
    }

    /// The order whose listed axes are `axes`, if they are a permutation of X, Y, Z.
    pub fn from_axes(axes: [Axis; 3]) -> Option<EulerOrder> {
        EulerOrder::ALL.into_iter().find(|o| o.axes() == axes)
    }

    /// The upper-case name, e.g. `"ZXY"`.
    pub fn name(self) -> &'static str {
        match self {
            EulerOrder::Xyz => "XYZ",
            EulerOrder::Xzy => "XZY",
            EulerOrder::Yxz => "YXZ",
            EulerOrder::Yzx => "YZX",
            EulerOrder::Zxy => "ZXY",
            EulerOrder::Zyx => "ZYX",
        }
    }
}

impl fmt::Display for EulerOrder {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for EulerOrder {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        EulerOrder::ALL
            .into_iter()
            .find(|o| o.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| {
                format!(
                    "unknown rotation order '{s}' (expected one of XYZ, XZY, YXZ, YZX, ZXY, ZYX)"
                )
            })
    }
}

/// Quaternion of Euler `angles` (radians, in the order's listed sequence).
pub fn euler_to_quat(angles: DVec3, order: EulerOrder) -> DQuat {
    let [a, b, c] = order.axes();
    a.rotation(angles.x) * b.rotation(angles.y) * c.rotation(angles.z)
}

/// Matrix of Euler `angles` (radians, in the order's listed sequence).
pub fn euler_to_matrix(angles: DVec3, order: EulerOrder) -> DMat3 {
    DMat3::from_quat(euler_to_quat(angles, order))
}

/// Element at row `r`, column `c` of a column-major matrix.
fn el(m: &DMat3, r: usize, c: usize) -> f64 {
    m.col(c)[r]
}

/// Euler angles (radians, listed order) of rotation matrix `m`.
///
/// Of the two equivalent angle triples, and of all their 2π shifts, this returns the one nearest
/// to `previous` (angle unwrapping between frames). At gimbal lock (middle angle ±90°) the third
/// angle keeps its previous value, or 0.
pub fn matrix_to_euler(m: &DMat3, order: EulerOrder, previous: Option<DVec3>) -> DVec3 {
    let [ai, aj, ak] = order.axes();
    let (i, j, k) = (ai.index(), aj.index(), ak.index());
    let e = if j == (i + 1) % 3 { 1.0 } else { -1.0 };
    let cos_b = el(m, i, i).hypot(el(m, i, j));
    let b = (e * el(m, i, k)).atan2(cos_b);
    let c = if cos_b > 1e-9 {
        (-e * el(m, i, j)).atan2(el(m, i, i))
    } else {
        previous.map_or(0.0, |p| p.z)
    };
    // M = R·Rk(c)ᵀ = Ri(a)·Rj(b); its column j is Ri(a)·e_j.
    let mk = m.mul_mat3(&DMat3::from_quat(ak.rotation(-c)));
    let a = (e * el(&mk, k, j)).atan2(el(&mk, j, j));
    let first = DVec3::new(a, b, c);
    let Some(prev) = previous else {
        return first;
    };
    let pi = std::f64::consts::PI;
    let second = DVec3::new(a + pi, pi - b, c + pi);
    let near = |v: DVec3| {
        let w = DVec3::new(
            unwrap(v.x, prev.x),
            unwrap(v.y, prev.y),
            unwrap(v.z, prev.z),
        );
        let d = (w - prev).abs();
        (w, d.x + d.y + d.z)
    };
    let (w1, d1) = near(first);
    let (w2, d2) = near(second);
    if d2 + 1e-12 < d1 {
        w2
    } else {
        w1
    }
}

/// `angle` shifted by a multiple of 2π to lie within π of `reference`.
fn unwrap(angle: f64, reference: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    angle + tau * ((reference - angle) / tau).round()
}

/// Euler angles (radians, listed order) of unit quaternion `q`; see [`matrix_to_euler`].
pub fn quat_to_euler(q: DQuat, order: EulerOrder, previous: Option<DVec3>) -> DVec3 {
    matrix_to_euler(&DMat3::from_quat(q), order, previous)
}

/// The 6D representation of `m`: its first two columns, `[c0.x, c0.y, c0.z, c1.x, c1.y, c1.z]`.
pub fn matrix_to_6d(m: &DMat3) -> [f64; 6] {
    [
        m.x_axis.x, m.x_axis.y, m.x_axis.z, m.y_axis.x, m.y_axis.y, m.y_axis.z,
    ]
}

/// The rotation matrix of a 6D vector, by Gram–Schmidt: `x = |a|`, `z = |x × b|`, `y = z × x`.
///
/// Any 6D vector whose two halves are not parallel gives a proper rotation.
pub fn sixd_to_matrix(v: [f64; 6]) -> DMat3 {
    let a = DVec3::new(v[0], v[1], v[2]);
    let b = DVec3::new(v[3], v[4], v[5]);
    let x = a.normalize();
    let z = x.cross(b).normalize();
    let y = z.cross(x);
    DMat3::from_cols(x, y, z)
}

/// The 6D representation of unit quaternion `q`.
pub fn quat_to_6d(q: DQuat) -> [f64; 6] {
    matrix_to_6d(&DMat3::from_quat(q))
}

/// The unit quaternion of a 6D vector.
pub fn sixd_to_quat(v: [f64; 6]) -> DQuat {
    DQuat::from_mat3(&sixd_to_matrix(v)).normalize()
}

/// Spherical interpolation from `a` to `b` at `t` in [0, 1], along the shorter arc.
pub fn slerp(a: DQuat, b: DQuat, t: f64) -> DQuat {
    let b = if a.dot(b) < 0.0 { -b } else { b };
    let dot = a.dot(b).min(1.0);
    if dot > 1.0 - 1e-12 {
        return a.lerp(b, t).normalize();
    }
    let theta = dot.acos();
    let s = theta.sin();
    let wa = ((1.0 - t) * theta).sin() / s;
    let wb = (t * theta).sin() / s;
    (a * wa + b * wb).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn zxy_applies_y_first() {
        // Rz(90°)·Rx(0)·Ry(90°) applied to +Z: Ry turns +Z into +X, Rz turns +X into +Y.
        let q = euler_to_quat(DVec3::new(FRAC_PI_2, 0.0, FRAC_PI_2), EulerOrder::Zxy);
        let v = q * DVec3::Z;
        assert!((v - DVec3::Y).length() < 1e-12, "{v}");
    }

    #[test]
    fn gimbal_lock_keeps_third_angle() {
        let angles = DVec3::new(0.3, FRAC_PI_2, 0.7);
        let m = euler_to_matrix(angles, EulerOrder::Zxy);
        let back = matrix_to_euler(&m, EulerOrder::Zxy, Some(DVec3::new(0.0, 1.5, 0.7)));
        let m2 = euler_to_matrix(back, EulerOrder::Zxy);
        assert!((m2 - m).abs().to_cols_array().iter().all(|d| *d < 1e-9));
        assert!((back.z - 0.7).abs() < 1e-9, "{back}");
    }

    #[test]
    fn unwrap_follows_previous() {
        let m = euler_to_matrix(DVec3::new(0.0, 0.0, 3.1), EulerOrder::Xyz);
        let prev = DVec3::new(0.0, 0.0, -3.1);
        let e = matrix_to_euler(&m, EulerOrder::Xyz, Some(prev));
        assert!((e.z - (3.1 - std::f64::consts::TAU)).abs() < 1e-9, "{e}");
    }

    #[test]
    fn sixd_of_identity() {
        assert_eq!(
            matrix_to_6d(&DMat3::IDENTITY),
            [1.0, 0.0, 0.0, 0.0, 1.0, 0.0]
        );
    }

    #[test]
    fn order_names_parse() {
        for o in EulerOrder::ALL {
            assert_eq!(o.name().to_lowercase().parse::<EulerOrder>().unwrap(), o);
        }
        assert!("ZZX".parse::<EulerOrder>().is_err());
    }
}
