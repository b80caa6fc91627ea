//! Joint chains as polylines: where a chain of one length falls along a chain of another (by
//! arc length), the shortest rotation between two directions, and FABRIK, the position-based
//! IK that reaches a target with any number of joints while keeping every bone's length.

use glam::{DQuat, DVec3};

/// The arc-length parameter of each point of the polyline `points`: 0 at the first, 1 at the
/// last. A polyline of no length gets evenly spaced parameters.
pub fn params(points: &[DVec3]) -> Vec<f64> {
    let mut out = Vec::with_capacity(points.len());
    let mut total = 0.0;
    out.push(0.0);
    for w in points.windows(2) {
        total += w[0].distance(w[1]);
        out.push(total);
    }
    let n = points.len();
    if total < 1e-12 {
        return (0..n)
            .map(|i| {
                if n > 1 {
                    i as f64 / (n - 1) as f64
                } else {
                    0.0
                }
            })
            .collect();
    }
    out.iter().map(|d| d / total).collect()
}

/// The point at parameter `u` (0 to 1) of the polyline `points`, whose points sit at `params`
/// ([`params`] of the polyline's rest shape): linear between the two points around `u`.
pub fn at(points: &[DVec3], params: &[f64], u: f64) -> DVec3 {
    let last = points.len() - 1;
    if u <= params[0] || last == 0 {
        return points[0];
    }
    for i in 0..last {
        if u <= params[i + 1] {
            let span = params[i + 1] - params[i];
            let f = if span > 1e-12 {
                (u - params[i]) / span
            } else {
                1.0
            };
            return points[i].lerp(points[i + 1], f);
        }
    }
    points[last]
}

/// The total length of a polyline.
pub fn length(points: &[DVec3]) -> f64 {
    points.windows(2).map(|w| w[0].distance(w[1])).sum()
}

/// The shortest rotation that turns direction `from` onto direction `to` (identity when either
/// has no length).
pub fn swing(from: DVec3, to: DVec3) -> DQuat {
    match (from.try_normalize(), to.try_normalize()) {
        (Some(a), Some(b)) => DQuat::from_rotation_arc(a, b),
        _ => DQuat::IDENTITY,
    }
}

/// Moves `points` (a chain: `points[0]` fixed, bone `i` of length `lengths[i]` from point `i` to
/// `i + 1`) so that its last point reaches `target`, or points at it when it is out of reach, or
/// comes as near as it can when one bone is longer than the rest together and the target lies
/// inside the circle that bone keeps the end out of.
/// The start shape decides the bend (FABRIK keeps it); a few passes are enough for a leg.
pub fn reach(points: &mut [DVec3], lengths: &[f64], target: DVec3, passes: usize) {
    let n = points.len();
    debug_assert_eq!(lengths.len() + 1, n);
    if n < 2 {
        return;
    }
    let base = points[0];
    let total: f64 = lengths.iter().sum();
    if base.distance(target) >= total {
        let dir = (target - base).try_normalize().unwrap_or(DVec3::NEG_Y);
        for i in 1..n {
            points[i] = points[i - 1] + dir * lengths[i - 1];
        }
        return;
    }
    let toward = |from: DVec3, to: DVec3, len: f64| {
        from + (to - from).try_normalize().unwrap_or(DVec3::NEG_Y) * len
    };
    for _ in 0..passes {
        points[n - 1] = target;
        for i in (0..n - 1).rev() {
            points[i] = toward(points[i + 1], points[i], lengths[i]);
        }
        points[0] = base;
        for i in 1..n {
            points[i] = toward(points[i - 1], points[i], lengths[i - 1]);
        }
        if points[n - 1].distance(target) < 1e-6 * total {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn a_chain_is_sampled_by_its_rest_arc_length() {
        let rest = [
            DVec3::ZERO,
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(0.0, 1.0, 3.0),
        ];
        let p = params(&rest);
        assert_eq!(p, vec![0.0, 0.25, 1.0]);
        // Bent another way, the point a quarter along is still the middle joint.
        let now = [DVec3::ZERO, DVec3::X, DVec3::new(1.0, -3.0, 0.0)];
        assert!(at(&now, &p, 0.25).distance(DVec3::X) < 1e-12);
        assert!(at(&now, &p, 0.625).distance(DVec3::new(1.0, -1.5, 0.0)) < 1e-12);
        assert_eq!(at(&now, &p, 1.0), now[2]);
    }

    #[test]
    fn zero_length_bones_do_not_divide_by_zero() {
        let rest = [DVec3::ZERO, DVec3::ZERO, DVec3::Y];
        let p = params(&rest);
        assert_eq!(p, vec![0.0, 0.0, 1.0]);
        assert_eq!(at(&rest, &p, 0.5), DVec3::new(0.0, 0.5, 0.0));
        assert_eq!(params(&[DVec3::ZERO, DVec3::ZERO]), vec![0.0, 1.0]);
    }

    proptest! {
        /// Reachable targets are reached, every bone keeps its length, the base stays put. From a
        /// nearly straight start FABRIK folds slowly (a few hundred passes for the worst folds).
        #[test]
        fn reach_keeps_bones_and_reaches(
            a in 0.2f64..1.0, b in 0.2f64..1.0, c in 0.1f64..0.5,
            tx in -0.8f64..0.8, ty in -1.5f64..-0.3, tz in -0.5f64..0.5,
        ) {
            let mut pts = vec![
                DVec3::ZERO,
                DVec3::new(0.0, -a, 0.1),
                DVec3::new(0.0, -a - b, 0.0),
                DVec3::new(0.0, -a - b - c, 0.0),
            ];
            let lengths: Vec<f64> = pts.windows(2).map(|w| w[0].distance(w[1])).collect();
            let target = DVec3::new(tx, ty, tz);
            reach(&mut pts, &lengths, target, 256);
            prop_assert_eq!(pts[0], DVec3::ZERO);
            for (w, l) in pts.windows(2).zip(&lengths) {
                prop_assert!((w[0].distance(w[1]) - l).abs() < 1e-9);
            }
            let total: f64 = lengths.iter().sum();
            // A bone longer than all the others together keeps the end this far from the base.
            let longest = lengths.iter().cloned().fold(0.0, f64::max);
            let inner = (2.0 * longest - total).max(0.0);
            let d = target.length();
            if d >= total {
                // Out of reach: straight toward it.
                let dir = target.normalize();
                prop_assert!((pts[3].normalize() - dir).length() < 1e-3);
            } else if d > inner + 0.02 * total && d < total * 0.98 {
                prop_assert!(pts[3].distance(target) < 1e-3 * total, "{:?}", pts[3]);
            } else if d < inner {
                // Too near the base to reach: the end gets about as near as it can (FABRIK
                // converges slowly there, hence the looser bound).
                prop_assert!(
                    pts[3].distance(target) < inner - d + 0.02 * total,
                    "{:?} inner {}", pts[3], inner
                );
            }
        }

        #[test]
        fn swing_turns_from_onto_to(
            x in -1.0f64..1.0, y in -1.0f64..1.0, z in -1.0f64..1.0,
            u in -1.0f64..1.0, v in -1.0f64..1.0, w in -1.0f64..1.0,
        ) {
            let from = DVec3::new(x, y, z);
            let to = DVec3::new(u, v, w);
            prop_assume!(from.length() > 0.1 && to.length() > 0.1);
            prop_assume!((from.normalize() + to.normalize()).length() > 1e-3);
            let q = swing(from, to);
            prop_assert!((q * from.normalize() - to.normalize()).length() < 1e-9);
        }
    }
}
