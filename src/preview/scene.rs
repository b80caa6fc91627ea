//! What a preview shows of a clip: its poses seen from the side (the animal's right, forward to
//! the right of the picture) or from above (forward to the right, its left up), framed so the
//! whole motion fits, on a floor grid, with the root's path and the paws' trails, left limbs and
//! right limbs in two colours, as a stick figure or the proxy body shaded by a fixed light.

use glam::{DQuat, DVec3};

use crate::io::mesh::ProxyMesh;
use crate::motion::fk::{self, Transform};
use crate::motion::mirror;
use crate::motion::{Clip, Skeleton};

use super::canvas::{Canvas, Rgb};

/// Background.
pub const BACKGROUND: Rgb = [236, 236, 232];
/// Floor grid lines.
pub const GRID: Rgb = [208, 208, 202];
/// The floor line of the side view.
pub const FLOOR: Rgb = [150, 150, 142];
/// Left limbs.
pub const LEFT: Rgb = [40, 100, 200];
/// Right limbs.
pub const RIGHT: Rgb = [220, 110, 30];
/// Spine, neck, head and tail.
pub const MIDDLE: Rgb = [90, 90, 90];
/// The root's path.
pub const PATH: Rgb = [60, 160, 80];
/// The paws' trails.
pub const TRAIL: Rgb = [180, 180, 200];
/// Caption text.
pub const INK: Rgb = [30, 30, 30];

/// How many body lengths of travel make the side view follow the animal.
pub const FOLLOW: f64 = 3.0;

/// Shading levels of the proxy body (a small fixed palette keeps GIFs exact).
const SHADES: usize = 12;

/// Which way a view looks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum View {
    /// From the animal's right side: forward to the right, up up.
    Side,
    /// From above: forward to the right, the animal's left up.
    Top,
}

/// How the body is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// Bones as lines, joints as dots.
    Stick,
    /// The proxy mesh's boxes (the glTF and USD files' body), flat shaded.
    Body,
}

/// A clip's world poses and what is drawn with them.
pub struct Scene {
    /// World transforms, `frames × joints`.
    world: Vec<Transform>,
    joints: usize,
    /// Each joint's end-site tip in world space, `frames × joints` (leaves only; others hold
    /// the joint's own position).
    tips: Vec<DVec3>,
    parents: Vec<Option<usize>>,
    leaves: Vec<bool>,
    /// Colour of the bone ending at each joint.
    colours: Vec<Rgb>,
    /// Paws (limb ends) whose trails are drawn.
    paws: Vec<usize>,
    /// The head joint, drawn as a larger dot.
    head: Option<usize>,
    mesh: ProxyMesh,
    rest: Vec<DVec3>,
    /// The first frame's forward and left directions.
    forward: DVec3,
    left: DVec3,
}

impl Scene {
    /// The scene of `clip` on `skeleton`.
    pub fn new(skeleton: &Skeleton, clip: &Clip) -> Scene {
        let world = fk::world_transforms(skeleton, clip);
        let n = skeleton.len();
        let leaves: Vec<bool> = (0..n)
            .map(|j| skeleton.is_leaf(crate::motion::JointId(j)))
            .collect();
        let ends: Vec<DVec3> = (0..n)
            .map(|j| skeleton.end_site_or_default(crate::motion::JointId(j)))
            .collect();
        let tips = world
            .chunks(n.max(1))
            .flat_map(|pose| {
                pose.iter().enumerate().map(|(j, t)| match leaves[j] {
                    true => t.translation + t.rotation * ends[j],
                    false => t.translation,
                })
            })
            .collect();
        let colours = skeleton
            .joints()
            .iter()
            .map(|j| match mirror::side_of(&j.name) {
                Some(mirror::NameSide::Left) => LEFT,
                Some(mirror::NameSide::Right) => RIGHT,
                None => MIDDLE,
            })
            .collect();
        let paws = skeleton.roles().map_or(Vec::new(), |r| {
            [1, 2, 4, 5].iter().map(|&s| r.primal[s].0).collect()
        });
        let heading = skeleton
            .roles()
            .and_then(|r| r.across)
            .filter(|_| clip.frames() > 0)
            .map_or(0.0, |across| {
                let p: Vec<DVec3> = world[..n].iter().map(|t| t.translation).collect();
                crate::motion::repose::heading(&p, across)
            });
        Scene {
            world,
            joints: n,
            tips,
            parents: skeleton
                .joints()
                .iter()
                .map(|j| j.parent.map(|p| p.0))
                .collect(),
            leaves,
            colours,
            paws,
            head: skeleton.roles().map(|r| r.primal[3].0),
            mesh: ProxyMesh::of(skeleton),
            rest: skeleton.rest_positions(),
            forward: DVec3::new(heading.sin(), 0.0, heading.cos()),
            left: DVec3::new(heading.cos(), 0.0, -heading.sin()),
        }
    }

    /// Frames of the clip.
    pub fn frames(&self) -> usize {
        self.world.len() / self.joints.max(1)
    }

    /// `p` in `view`: (across, up the picture, depth; smaller depth is nearer), metres.
    fn project(&self, view: View, p: DVec3) -> [f64; 3] {
        match view {
            View::Side => [p.dot(self.forward), p.y, p.dot(self.left)],
            View::Top => [p.dot(self.forward), p.dot(self.left), -p.y],
        }
    }

    /// The framing of `view` that fits every frame (and the floor under it) into a `w × h`
    /// picture with a margin: metres → pixels.
    pub fn frame(&self, view: View, w: usize, h: usize) -> Framing {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in self
            .tips
            .iter()
            .chain(self.world.iter().map(|t| &t.translation))
        {
            let q = self.project(view, *p);
            for k in 0..2 {
                lo[k] = lo[k].min(q[k]);
                hi[k] = hi[k].max(q[k]);
            }
        }
        if view == View::Side {
            lo[1] = lo[1].min(0.0);
        }
        if !lo[0].is_finite() {
            (lo, hi) = ([-1.0; 2], [1.0; 2]);
        }
        let size = [(hi[0] - lo[0]).max(0.2), (hi[1] - lo[1]).max(0.2)];
        let margin = 0.08;
        let scale = ((w as f64) * (1.0 - 2.0 * margin) / size[0])
            .min((h as f64) * (1.0 - 2.0 * margin) / size[1]);
        Framing {
            view,
            scale,
            centre: [(lo[0] + hi[0]) * 0.5, (lo[1] + hi[1]) * 0.5],
            size: [w as f64, h as f64],
        }
    }

    /// Whether the side view follows the animal: its travel along the view is more than
    /// [`FOLLOW`] times the body's own length, so a framing of the whole path would draw it a
    /// few pixels tall.
    pub fn follows(&self) -> bool {
        let (whole, body) = self.extents();
        whole > FOLLOW * body
    }

    /// (the whole clip's extent along the side view, the body's largest extent in one frame),
    /// metres.
    fn extents(&self) -> (f64, f64) {
        let (mut lo, mut hi, mut body) = (f64::INFINITY, f64::NEG_INFINITY, 0.0_f64);
        for f in 0..self.frames() {
            let (mut a, mut b) = (f64::INFINITY, f64::NEG_INFINITY);
            for j in 0..self.joints {
                for p in [self.at(f, j), self.tip(f, j)] {
                    let x = self.project(View::Side, p)[0];
                    (a, b) = (a.min(x), b.max(x));
                }
            }
            (lo, hi, body) = (lo.min(a), hi.max(b), body.max(b - a));
        }
        (hi - lo, body)
    }

    /// The side view's framing at `frame` when it follows the animal ([`Scene::follows`]): the
    /// scale that fits the body's largest extent and the clip's height, centred on the root's
    /// place at that frame.
    pub fn follow(&self, w: usize, h: usize, frame: usize) -> Framing {
        let whole = self.frame(View::Side, w, h);
        let (_, body) = self.extents();
        let (mut lo, mut hi) = (0.0_f64, f64::NEG_INFINITY);
        for p in self
            .tips
            .iter()
            .chain(self.world.iter().map(|t| &t.translation))
        {
            (lo, hi) = (lo.min(p.y), hi.max(p.y));
        }
        let margin = 0.08;
        let across = 2.0 * body;
        let scale = ((w as f64) * (1.0 - 2.0 * margin) / across.max(0.2))
            .min((h as f64) * (1.0 - 2.0 * margin) / (hi - lo).max(0.2));
        let root = self.project(View::Side, self.at(frame.min(self.frames() - 1), 0));
        Framing {
            scale,
            centre: [root[0], (lo + hi) * 0.5],
            ..whole
        }
    }

    /// The picture of `framing`'s view without a pose: the floor grid and the trails of the
    /// whole clip (the paws' in both views, the root's path from above). Drawn once, then a
    /// copy per frame takes the pose ([`Scene::draw_pose`]).
    pub fn backdrop(&self, framing: &Framing) -> Canvas {
        let mut canvas = Canvas::new(
            framing.size[0] as usize,
            framing.size[1] as usize,
            BACKGROUND,
        );
        let px = |p: DVec3| framing.pixel(self.project(framing.view, p));
        self.grid(&mut canvas, framing);
        let frames = self.frames();
        for &j in &self.paws {
            for f in 1..frames {
                let (a, b) = (self.tip(f - 1, j), self.tip(f, j));
                canvas.line(px(a), px(b), 1.0, TRAIL);
            }
        }
        if framing.view == View::Top {
            for f in 1..frames {
                let (a, b) = (self.at(f - 1, 0), self.at(f, 0));
                canvas.line(px(a), px(b), self.line_width(framing).max(1.5), PATH);
            }
        }
        canvas
    }

    /// Draws the pose of `frame` into `canvas` (a copy of [`Scene::backdrop`]).
    pub fn draw_pose(&self, canvas: &mut Canvas, framing: &Framing, frame: usize, style: Style) {
        let frame = frame.min(self.frames().saturating_sub(1));
        match style {
            Style::Stick => self.stick(canvas, framing, frame, self.line_width(framing)),
            Style::Body => self.body(canvas, framing, frame),
        }
    }

    /// Bone line width for a picture of `framing`'s size, pixels.
    fn line_width(&self, framing: &Framing) -> f64 {
        (framing.size[1] / 120.0).clamp(1.0, 4.0)
    }

    fn at(&self, f: usize, j: usize) -> DVec3 {
        self.world[f * self.joints + j].translation
    }

    fn tip(&self, f: usize, j: usize) -> DVec3 {
        self.tips[f * self.joints + j]
    }

    fn stick(&self, canvas: &mut Canvas, framing: &Framing, f: usize, width: f64) {
        let view = framing.view;
        // Far bones first, so the near side is drawn over the far one.
        let mut bones: Vec<(f64, DVec3, DVec3, Rgb)> = Vec::new();
        for j in 0..self.joints {
            let p = self.at(f, j);
            if let Some(parent) = self.parents[j] {
                bones.push((0.0, self.at(f, parent), p, self.colours[j]));
            }
            if self.leaves[j] {
                bones.push((0.0, p, self.tip(f, j), self.colours[j]));
            }
        }
        for b in &mut bones {
            b.0 = -(self.project(view, b.1)[2] + self.project(view, b.2)[2]);
        }
        bones.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (_, a, b, c) in &bones {
            let (a, b) = (
                framing.pixel(self.project(view, *a)),
                framing.pixel(self.project(view, *b)),
            );
            canvas.line(a, b, width, *c);
        }
        for j in 0..self.joints {
            let [x, y] = framing.pixel(self.project(view, self.at(f, j)));
            let r = if Some(j) == self.head {
                width * 2.2
            } else {
                width * 0.9
            };
            canvas.disc(x, y, r, MIDDLE);
        }
    }

    fn body(&self, canvas: &mut Canvas, framing: &Framing, f: usize) {
        let light = DVec3::new(0.45, 0.8, -0.4).normalize();
        let pose = &self.world[f * self.joints..(f + 1) * self.joints];
        let m = &self.mesh;
        let place = |v: usize| {
            let j = m.joints[v] as usize;
            let t = &pose[j];
            let p = DVec3::from(m.positions[v].map(f64::from));
            (
                t.translation + t.rotation * (p - self.rest[j]),
                t.rotation,
                j,
            )
        };
        for quad in &m.quads {
            let corners: Vec<(DVec3, DQuat, usize)> =
                quad.iter().map(|&v| place(v as usize)).collect();
            let normal = corners[0].1 * DVec3::from(m.normals[quad[0] as usize].map(f64::from));
            let lit = 0.35 + 0.65 * normal.dot(light).max(0.0);
            let level = ((lit * SHADES as f64).floor() as usize).min(SHADES) as f64 / SHADES as f64;
            let base = self.colours[corners[0].2];
            let c = base.map(|v| (v as f64 * (0.45 + 0.55 * level)).round() as u8);
            let s: Vec<[f64; 3]> = corners
                .iter()
                .map(|(p, _, _)| {
                    let q = self.project(framing.view, *p);
                    let [x, y] = framing.pixel(q);
                    [x, y, q[2]]
                })
                .collect();
            canvas.triangle([s[0], s[1], s[2]], c);
            canvas.triangle([s[0], s[2], s[3]], c);
        }
    }

    fn grid(&self, canvas: &mut Canvas, framing: &Framing) {
        let step = grid_step(framing);
        let (w, h) = (framing.size[0], framing.size[1]);
        let (lo, hi) = (framing.metres([0.0, h]), framing.metres([w, 0.0]));
        let lines = |lo: f64, hi: f64| {
            let first = (lo / step).floor() as i64;
            let last = (hi / step).ceil() as i64;
            (first..=last).map(move |k| k as f64 * step)
        };
        for u in lines(lo[0], hi[0]) {
            let x = framing.pixel([u, 0.0, 0.0])[0];
            let top = if framing.view == View::Side {
                framing.pixel([0.0, 0.0, 0.0])[1]
            } else {
                0.0
            };
            canvas.line([x, top], [x, h], 1.0, GRID);
        }
        match framing.view {
            View::Top => {
                for v in lines(lo[1], hi[1]) {
                    let y = framing.pixel([0.0, v, 0.0])[1];
                    canvas.line([0.0, y], [w, y], 1.0, GRID);
                }
            }
            View::Side => {
                let y = framing.pixel([0.0, 0.0, 0.0])[1];
                canvas.line([0.0, y], [w, y], 1.5, FLOOR);
            }
        }
    }
}

/// Grid spacing, metres: 0.1, 0.25, 0.5, 1, 2.5 … whichever keeps lines 20 or more pixels apart.
fn grid_step(framing: &Framing) -> f64 {
    let mut step = 0.1;
    for s in [0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 25.0] {
        step = s;
        if s * framing.scale >= 20.0 {
            break;
        }
    }
    step
}

/// How a view's metres map to a picture's pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Framing {
    view: View,
    /// Pixels per metre.
    scale: f64,
    /// The point at the picture's centre, metres (across, up).
    centre: [f64; 2],
    /// The picture, pixels.
    size: [f64; 2],
}

impl Framing {
    /// A projected point ([`Scene`]'s across, up) in pixels.
    fn pixel(&self, q: [f64; 3]) -> [f64; 2] {
        [
            self.size[0] * 0.5 + (q[0] - self.centre[0]) * self.scale,
            self.size[1] * 0.5 - (q[1] - self.centre[1]) * self.scale,
        ]
    }

    /// A pixel back in metres (across, up).
    fn metres(&self, p: [f64; 2]) -> [f64; 2] {
        [
            self.centre[0] + (p[0] - self.size[0] * 0.5) / self.scale,
            self.centre[1] - (p[1] - self.size[1] * 0.5) / self.scale,
        ]
    }
}
