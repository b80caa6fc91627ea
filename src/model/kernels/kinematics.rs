//! Forward kinematics of 6D joint rotations, per frame, and its gradient (the end-effector loss
//! of [`crate::model::network`]; the composed reference is [`crate::model::kinematics`]).

use rayon::prelude::*;

/// Added to a squared norm before its square root (as in the composed `normalise`).
const EPS: f32 = 1e-8;

type V3 = [f32; 3];
type M3 = [[f32; 3]; 3];

fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dot(a: V3, b: V3) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn scale(a: V3, s: f32) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `v / √(|v|² + EPS)` and that denominator.
fn normalise(v: V3) -> (V3, f32) {
    let s = (dot(v, v) + EPS).sqrt();
    (scale(v, 1.0 / s), s)
}

/// Gradient of [`normalise`] at `v` (norm `s`) for the output gradient `g`.
fn normalise_back(v: V3, s: f32, g: V3) -> V3 {
    sub(scale(g, 1.0 / s), scale(v, dot(v, g) / (s * s * s)))
}

/// Columns x, y, z of the rotation of the 6D vector `r` (Gram–Schmidt on its two halves).
fn matrix(r: &[f32]) -> M3 {
    let (x, _) = normalise([r[0], r[1], r[2]]);
    let (z, _) = normalise(cross(x, [r[3], r[4], r[5]]));
    let y = cross(z, x);
    [[x[0], y[0], z[0]], [x[1], y[1], z[1]], [x[2], y[2], z[2]]]
}

/// Gradient of [`matrix`] at `r` for the matrix gradient `g` (row r, column c), into `dr`.
fn matrix_back(r: &[f32], g: &M3, dr: &mut [f32]) {
    let a = [r[0], r[1], r[2]];
    let b = [r[3], r[4], r[5]];
    let (x, sa) = normalise(a);
    let zr = cross(x, b);
    let (z, sz) = normalise(zr);
    let col = |c: usize| [g[0][c], g[1][c], g[2][c]];
    let (mut dx, dy, mut dz) = (col(0), col(1), col(2));
    // y = z × x
    dz = add(dz, cross(x, dy));
    dx = add(dx, cross(dy, z));
    let dzr = normalise_back(zr, sz, dz);
    // zr = x × b
    dx = add(dx, cross(b, dzr));
    let db = cross(dzr, x);
    let da = normalise_back(a, sa, dx);
    dr[..3].copy_from_slice(&da);
    dr[3..6].copy_from_slice(&db);
}

fn matmul(a: &M3, b: &M3) -> M3 {
    let mut m = [[0f32; 3]; 3];
    for (r, row) in m.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = a[r][0] * b[0][c] + a[r][1] * b[1][c] + a[r][2] * b[2][c];
        }
    }
    m
}

fn apply(a: &M3, v: V3) -> V3 {
    [dot(a[0], v), dot(a[1], v), dot(a[2], v)]
}

/// A skeleton for [`positions`]: each joint's parent (parents first) and offset, metres.
#[derive(Clone, Debug)]
pub struct Chain {
    /// Parent of each joint.
    pub parents: Vec<Option<usize>>,
    /// Offset of each joint from its parent `(J × 3)`.
    pub offsets: Vec<f32>,
}

impl Chain {
    fn joints(&self) -> usize {
        self.parents.len()
    }

    /// Joint `i`'s offset from its parent.
    fn offset(&self, i: usize) -> V3 {
        [
            self.offsets[i * 3],
            self.offsets[i * 3 + 1],
            self.offsets[i * 3 + 2],
        ]
    }

    /// Local rotations, world rotations and positions of one frame's features `(J+1 × 6)`.
    fn frame(&self, f: &[f32]) -> (Vec<M3>, Vec<M3>, Vec<V3>) {
        let j = self.joints();
        let local: Vec<M3> = (0..j).map(|i| matrix(&f[i * 6..][..6])).collect();
        let mut world: Vec<M3> = Vec::with_capacity(j);
        let mut pos: Vec<V3> = Vec::with_capacity(j);
        for (i, parent) in self.parents.iter().enumerate() {
            match *parent {
                None => {
                    world.push(local[i]);
                    pos.push([0.0, f[j * 6 + 1], 0.0]);
                }
                Some(p) => {
                    pos.push(add(pos[p], apply(&world[p], self.offset(i))));
                    world.push(matmul(&world[p], &local[i]));
                }
            }
        }
        (local, world, pos)
    }
}

/// Joint positions `(n × J × 3)` of features `(n × (J+1) × 6)` (6D local rotations, then the
/// root slot whose second number is the root height), each frame's root at `(0, y, 0)`.
pub fn positions(features: &[f32], chain: &Chain, out: &mut [f32]) {
    let j = chain.joints();
    out.par_chunks_mut(j * 3)
        .zip(features.par_chunks((j + 1) * 6))
        .for_each(|(o, f)| {
            let (_, _, pos) = chain.frame(f);
            for (dst, p) in o.chunks_mut(3).zip(pos) {
                dst.copy_from_slice(&p);
            }
        });
}

/// Gradient of [`positions`]: `dfeatures` `(n × (J+1) × 6)` overwritten from the gradient of
/// the positions `g` `(n × J × 3)`.
pub fn positions_backward(features: &[f32], chain: &Chain, g: &[f32], dfeatures: &mut [f32]) {
    let j = chain.joints();
    dfeatures
        .par_chunks_mut((j + 1) * 6)
        .zip(features.par_chunks((j + 1) * 6))
        .zip(g.par_chunks(j * 3))
        .for_each(|((df, f), g)| {
            df.fill(0.0);
            let (locals, world, _) = chain.frame(f);
            let mut dpos: Vec<V3> = g.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
            let mut dworld = vec![[[0f32; 3]; 3]; j];
            for i in (0..j).rev() {
                let local = locals[i];
                let dlocal = match chain.parents[i] {
                    None => {
                        df[j * 6 + 1] += dpos[i][1];
                        dworld[i]
                    }
                    Some(p) => {
                        let off = chain.offset(i);
                        dpos[p] = add(dpos[p], dpos[i]);
                        let (dw, wp) = (dworld[i], world[p]);
                        let mut dl = [[0f32; 3]; 3];
                        for r in 0..3 {
                            for c in 0..3 {
                                // pos_i = pos_p + W_p·off; W_i = W_p·L_i
                                dworld[p][r][c] += dpos[i][r] * off[c]
                                    + dw[r][0] * local[c][0]
                                    + dw[r][1] * local[c][1]
                                    + dw[r][2] * local[c][2];
                                dl[r][c] =
                                    wp[0][r] * dw[0][c] + wp[1][r] * dw[1][c] + wp[2][r] * dw[2][c];
                            }
                        }
                        dl
                    }
                };
                matrix_back(&f[i * 6..][..6], &dlocal, &mut df[i * 6..][..6]);
            }
        });
}
