//! Road-user shapes: class-typical, randomised 3D models built from convex primitives (boxes and
//! prisms; a cylinder is a prism with a polygon section), and posing them in the world.
//!
//! Object frame: origin on the ground under the object's centre, x forward (direction of travel),
//! y to the left, z up. Every primitive is a convex polyhedron, so the renderer can draw each face
//! as one convex polygon and the shadow of each primitive is the convex hull of its vertices
//! projected along the sun direction.

use crate::class::ObjectClass;
use nalgebra::Vector3;
use rand::Rng;

type V3 = Vector3<f64>;

/// Linear colour in B, G, R order, 0..255 (before lighting).
pub type Colour = [f32; 3];

/// Colour from R, G, B (the order colours are usually written in).
pub const fn rgb(r: f32, g: f32, b: f32) -> Colour {
    [b, g, r]
}

const GLASS: Colour = rgb(38.0, 48.0, 60.0);
const TYRE: Colour = rgb(28.0, 28.0, 30.0);

/// How a part moves relative to the object frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Joint {
    Fixed,
    /// Swings about the lateral (y) axis through `pivot`: angle = amplitude · sin(phase + offset),
    /// where phase is the object's gait phase (legs and arms of pedestrians).
    Swing { pivot: [f64; 3], amplitude_rad: f64, offset_rad: f64 },
}

#[derive(Debug, Clone, PartialEq)]
struct Part {
    first_vert: usize,
    end_vert: usize,
    joint: Joint,
}

#[derive(Debug, Clone, PartialEq)]
struct Face {
    first: usize,
    n: usize,
    part: usize,
    colour: Colour,
    /// Outward unit normal in the part frame.
    normal: V3,
}

/// A randomised class instance: its convex primitives, grouped into rigid or swinging parts.
#[derive(Debug, Clone, PartialEq)]
pub struct Shape {
    pub class: ObjectClass,
    /// Bounding extent: along x (length), y (width), z (height), metres.
    pub size_m: [f64; 3],
    verts: Vec<V3>,
    index: Vec<usize>,
    faces: Vec<Face>,
    parts: Vec<Part>,
    /// Vertex ranges of the convex primitives (for shadows).
    solids: Vec<(usize, usize)>,
}

/// Which axis a prism is extruded along; the section is given in the other two axes in order
/// (Y: (x, z), Z: (x, y)).
#[derive(Debug, Clone, Copy)]
enum Axis {
    Y,
    Z,
}

struct Builder {
    shape: Shape,
}

impl Builder {
    fn new(class: ObjectClass) -> Self {
        Self {
            shape: Shape {
                class,
                size_m: [0.0; 3],
                verts: Vec::new(),
                index: Vec::new(),
                faces: Vec::new(),
                parts: Vec::new(),
                solids: Vec::new(),
            },
        }
    }

    fn part(&mut self, joint: Joint) {
        let n = self.shape.verts.len();
        self.shape.parts.push(Part { first_vert: n, end_vert: n, joint });
    }

    /// Extrudes a convex section along `axis` from `lo` to `hi`. `side(i)` colours the face on
    /// section edge i → i+1; `cap` colours both ends. Faces are oriented outwards automatically.
    fn prism(
        &mut self,
        section: &[(f64, f64)],
        axis: Axis,
        lo: f64,
        hi: f64,
        side: impl Fn(usize) -> Colour,
        cap: Colour,
    ) {
        if self.shape.parts.is_empty() {
            self.part(Joint::Fixed);
        }
        let base = self.shape.verts.len();
        let n = section.len();
        let at = |(a, b): (f64, f64), w: f64| match axis {
            Axis::Y => V3::new(a, w, b),
            Axis::Z => V3::new(a, b, w),
        };
        for w in [lo, hi] {
            for &p in section {
                self.shape.verts.push(at(p, w));
            }
        }
        let centroid = self.shape.verts[base..].iter().sum::<V3>() / (2 * n) as f64;
        let add = |idx: Vec<usize>, colour: Colour, shape: &mut Shape| {
            let pts: Vec<V3> = idx.iter().map(|&i| shape.verts[i]).collect();
            let mut normal = newell_normal(&pts);
            let fc = pts.iter().sum::<V3>() / pts.len() as f64;
            let mut idx = idx;
            if normal.dot(&(fc - centroid)) < 0.0 {
                idx.reverse();
                normal = -normal;
            }
            let first = shape.index.len();
            shape.index.extend_from_slice(&idx);
            let part = shape.parts.len() - 1;
            shape.faces.push(Face { first, n: idx.len(), part, colour, normal });
        };
        for i in 0..n {
            let j = (i + 1) % n;
            add(vec![base + i, base + j, base + n + j, base + n + i], side(i), &mut self.shape);
        }
        add((0..n).map(|i| base + i).collect(), cap, &mut self.shape);
        add((0..n).map(|i| base + n + i).collect(), cap, &mut self.shape);
        let end = self.shape.verts.len();
        self.shape.solids.push((base, end));
        if let Some(p) = self.shape.parts.last_mut() {
            p.end_vert = end;
        }
    }

    /// Axis-aligned box in the current part, one colour.
    fn cuboid(&mut self, min: [f64; 3], max: [f64; 3], colour: Colour) {
        let sec = [(min[0], min[2]), (max[0], min[2]), (max[0], max[2]), (min[0], max[2])];
        self.prism(&sec, Axis::Y, min[1], max[1], |_| colour, colour);
    }

    /// A cylinder of `sides` faces around an axis parallel to `axis` through (c0, c1).
    #[allow(clippy::too_many_arguments)]
    fn cylinder(&mut self, axis: Axis, c0: f64, c1: f64, r: f64, lo: f64, hi: f64, sides: usize, colour: Colour, cap: Colour) {
        let sec: Vec<(f64, f64)> = (0..sides)
            .map(|k| {
                let a = std::f64::consts::TAU * (k as f64 + 0.5) / sides as f64;
                (c0 + r * a.cos(), c1 + r * a.sin())
            })
            .collect();
        self.prism(&sec, axis, lo, hi, |_| colour, cap);
    }

    fn wheel(&mut self, x: f64, y_out: f64, width: f64, r: f64) {
        let (lo, hi) = if y_out > 0.0 { (y_out - width, y_out) } else { (y_out, y_out + width) };
        self.cylinder(Axis::Y, x, r, r, lo, hi, 10, TYRE, rgb(70.0, 70.0, 74.0));
    }

    fn finish(mut self) -> Shape {
        let (mut lo, mut hi) = (V3::repeat(f64::INFINITY), V3::repeat(f64::NEG_INFINITY));
        for v in &self.shape.verts {
            lo = lo.inf(v);
            hi = hi.sup(v);
        }
        self.shape.size_m = [hi.x - lo.x, hi.y - lo.y, hi.z];
        self.shape
    }
}

fn newell_normal(pts: &[V3]) -> V3 {
    let mut n = V3::zeros();
    for i in 0..pts.len() {
        let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
        n.x += (a.y - b.y) * (a.z + b.z);
        n.y += (a.z - b.z) * (a.x + b.x);
        n.z += (a.x - b.x) * (a.y + b.y);
    }
    n.try_normalize(1e-12).unwrap_or(V3::z())
}

fn jitter<R: Rng>(rng: &mut R, c: Colour, amount: f32) -> Colour {
    let k = 1.0 + rng.gen_range(-amount..=amount);
    [(c[0] * k).min(255.0), (c[1] * k).min(255.0), (c[2] * k).min(255.0)]
}

/// Typical vehicle paint colours (white, silver, grey and black dominate real traffic).
fn paint<R: Rng>(rng: &mut R) -> Colour {
    const PALETTE: [Colour; 10] = [
        rgb(235.0, 235.0, 232.0),
        rgb(235.0, 235.0, 232.0),
        rgb(175.0, 178.0, 182.0),
        rgb(110.0, 112.0, 116.0),
        rgb(30.0, 30.0, 34.0),
        rgb(170.0, 30.0, 28.0),
        rgb(30.0, 60.0, 150.0),
        rgb(25.0, 80.0, 45.0),
        rgb(220.0, 175.0, 30.0),
        rgb(120.0, 70.0, 40.0),
    ];
    let c = PALETTE[rng.gen_range(0..PALETTE.len())];
    jitter(rng, c, 0.08)
}

fn clothing<R: Rng>(rng: &mut R) -> Colour {
    rgb(rng.gen_range(20.0..230.0), rng.gen_range(20.0..230.0), rng.gen_range(20.0..230.0))
}

fn skin<R: Rng>(rng: &mut R) -> Colour {
    const TONES: [Colour; 4] =
        [rgb(235.0, 195.0, 165.0), rgb(200.0, 150.0, 110.0), rgb(150.0, 100.0, 70.0), rgb(95.0, 62.0, 45.0)];
    let c = TONES[rng.gen_range(0..TONES.len())];
    jitter(rng, c, 0.05)
}

impl Shape {
    /// A random instance of `class`.
    pub fn random<R: Rng>(class: ObjectClass, rng: &mut R) -> Shape {
        match class {
            ObjectClass::Pedestrian => pedestrian(rng),
            ObjectClass::Motorcycle => motorcycle(rng),
            ObjectClass::Car => car(rng),
            ObjectClass::Van => van(rng),
        }
    }

    /// Number of faces (all primitives).
    pub fn face_count(&self) -> usize {
        self.faces.len()
    }
}

fn pedestrian<R: Rng>(rng: &mut R) -> Shape {
    let h = rng.gen_range(1.6..1.9);
    let s = h / 1.75;
    let shirt = clothing(rng);
    let trousers = clothing(rng);
    let trousers = jitter(rng, trousers, 0.1).map(|c| c * 0.6);
    let skin_c = skin(rng);
    let hair = rgb(rng.gen_range(20.0..120.0), rng.gen_range(15.0..80.0), rng.gen_range(10.0..40.0));
    let shoes = rgb(35.0, 32.0, 30.0);
    let hip = 0.5 * h;
    let shoulder = 0.81 * h;
    let half_w = 0.19 * s;
    let mut b = Builder::new(ObjectClass::Pedestrian);
    // Legs swing in opposite phase about the hip, arms opposite to the leg on their side.
    for (side, off) in [(1.0, 0.0), (-1.0, std::f64::consts::PI)] {
        b.part(Joint::Swing { pivot: [0.0, 0.0, hip], amplitude_rad: 0.42, offset_rad: off });
        let (y0, y1) = if side > 0.0 { (0.015, 0.16 * s) } else { (-0.16 * s, -0.015) };
        b.cuboid([-0.07 * s, y0, 0.08], [0.07 * s, y1, hip + 0.02], trousers);
        b.cuboid([-0.08 * s, y0, 0.0], [0.13 * s, y1, 0.08], shoes);
        b.part(Joint::Swing { pivot: [0.0, 0.0, shoulder - 0.03], amplitude_rad: 0.3, offset_rad: off + std::f64::consts::PI });
        let (a0, a1) = if side > 0.0 { (half_w, half_w + 0.085 * s) } else { (-half_w - 0.085 * s, -half_w) };
        b.cuboid([-0.045 * s, a0, hip + 0.02], [0.045 * s, a1, shoulder - 0.01], shirt);
    }
    b.part(Joint::Fixed);
    b.cuboid([-0.11 * s, -half_w, hip], [0.11 * s, half_w, shoulder], shirt);
    b.cylinder(Axis::Z, 0.0, 0.0, 0.05 * s, shoulder, 0.865 * h, 6, skin_c, skin_c);
    b.cylinder(Axis::Z, 0.0, 0.0, 0.095 * s, 0.865 * h, 0.955 * h, 8, skin_c, skin_c);
    b.cylinder(Axis::Z, -0.01, 0.0, 0.1 * s, 0.955 * h, h, 8, hair, hair);
    b.finish()
}

fn motorcycle<R: Rng>(rng: &mut R) -> Shape {
    let r = rng.gen_range(0.29..0.33);
    let len = rng.gen_range(1.9..2.2);
    let xw = len / 2.0 - r;
    let bike = paint(rng);
    let jacket = clothing(rng);
    let jacket = jitter(rng, jacket, 0.1).map(|c| c * 0.8);
    let trousers = rgb(40.0, 40.0, 48.0);
    let helmet = paint(rng);
    let metal = rgb(90.0, 90.0, 95.0);
    let mut b = Builder::new(ObjectClass::Motorcycle);
    b.wheel(-xw, 0.06, 0.12, r);
    b.wheel(xw, 0.06, 0.12, r);
    b.cuboid([-0.35, -0.14, 0.28], [0.4, 0.14, 0.62], metal);
    b.cuboid([-0.05, -0.16, 0.6], [0.45, 0.16, 0.86], bike);
    b.cuboid([-xw - 0.05, -0.14, 0.68], [0.0, 0.14, 0.8], rgb(25.0, 25.0, 25.0));
    b.cuboid([-xw - 0.15, -0.1, 0.55], [-xw + 0.35, 0.1, 0.7], bike);
    b.prism(&[(xw - 0.03, r), (xw + 0.05, r), (0.6, 1.0), (0.5, 1.0)], Axis::Y, -0.05, 0.05, |_| metal, metal);
    b.cuboid([0.47, -0.36, 0.98], [0.55, 0.36, 1.03], metal);
    b.cuboid([xw - 0.1, -0.1, 0.8], [xw, 0.1, 0.95], rgb(230.0, 230.0, 200.0));
    // Rider: legs from the seat down to the foot pegs, a torso leaning forward, arms to the bar.
    let hs = rng.gen_range(0.95..1.05);
    for y in [0.15, -0.31] {
        b.prism(&[(-0.25, 0.72), (0.05, 0.72), (0.15, 0.3), (0.0, 0.3)], Axis::Y, y, y + 0.16, |_| trousers, trousers);
    }
    let top = 0.78 + 0.45 * hs;
    b.prism(&[(-0.35, 0.78), (-0.05, 0.78), (0.12, top), (-0.15, top)], Axis::Y, -0.2, 0.2, |_| jacket, jacket);
    for y in [0.2, -0.29] {
        b.prism(&[(0.0, top - 0.12), (0.05, top - 0.02), (0.53, 1.04), (0.5, 0.96)], Axis::Y, y, y + 0.09, |_| jacket, jacket);
    }
    b.cylinder(Axis::Z, 0.0, 0.0, 0.13, top + 0.02, top + 0.28, 8, helmet, helmet);
    b.cuboid([0.1, -0.1, top + 0.09], [0.135, 0.1, top + 0.18], GLASS);
    b.finish()
}

fn car<R: Rng>(rng: &mut R) -> Shape {
    let l = rng.gen_range(4.2..4.7);
    let w = rng.gen_range(1.72..1.85);
    let h = rng.gen_range(1.40..1.52);
    let body = paint(rng);
    let hw = w / 2.0;
    let (x0, x1) = (-l / 2.0, l / 2.0);
    let belt = rng.gen_range(0.86..0.94);
    let mut b = Builder::new(ObjectClass::Car);
    let r = rng.gen_range(0.30..0.33);
    let axle = l / 2.0 - rng.gen_range(0.8..0.95);
    for (x, y) in [(-axle, hw + 0.01), (-axle, -hw - 0.01), (axle, hw + 0.01), (axle, -hw - 0.01)] {
        b.wheel(x, y, 0.22, r);
    }
    b.prism(
        &[(x0, 0.25), (x0 + 0.05, belt), (x1 - 0.2, belt - 0.08), (x1, belt - 0.3), (x1, 0.25)],
        Axis::Y,
        -hw,
        hw,
        |_| body,
        body,
    );
    // Cabin: rear window, roof, windscreen; the side windows are its end caps.
    let (c0, c1) = (x0 + rng.gen_range(0.3..0.45), x1 - rng.gen_range(1.2..1.4));
    let (t0, t1) = (c0 + rng.gen_range(0.35..0.55), c1 - rng.gen_range(0.65..0.8));
    let cab = [(c0, belt - 0.04), (c1, belt - 0.06), (t1, h), (t0, h)];
    b.prism(&cab, Axis::Y, -hw + 0.07, hw - 0.07, |i| if i == 2 { body } else { GLASS }, GLASS);
    // Pillars in body colour, just proud of the glass.
    let mid = 0.5 * (c0 + c1) - 0.1;
    b.prism(&[(mid, belt - 0.05), (mid + 0.12, belt - 0.05), (mid + 0.1, h - 0.01), (mid - 0.02, h - 0.01)], Axis::Y, -hw + 0.06, hw - 0.06, |_| body, body);
    b.prism(&[(t1 - 0.02, h - 0.01), (t1 + 0.06, h - 0.01), (c1 + 0.02, belt - 0.05), (c1 - 0.08, belt - 0.05)], Axis::Y, -hw + 0.06, hw - 0.06, |_| body, body);
    b.prism(&[(c0, belt - 0.05), (c0 + 0.1, belt - 0.05), (t0 + 0.08, h - 0.01), (t0 - 0.01, h - 0.01)], Axis::Y, -hw + 0.06, hw - 0.06, |_| body, body);
    let lamp = belt - 0.2;
    for y in [hw - 0.25, -hw + 0.05] {
        b.cuboid([x1 - 0.05, y, lamp], [x1 + 0.01, y + 0.2, lamp + 0.1], rgb(240.0, 240.0, 215.0));
        b.cuboid([x0 - 0.01, y, lamp + 0.05], [x0 + 0.08, y + 0.2, lamp + 0.15], rgb(190.0, 20.0, 20.0));
    }
    b.cuboid([x1 - 0.04, -hw + 0.4, 0.28], [x1 + 0.02, hw - 0.4, 0.45], rgb(30.0, 30.0, 32.0));
    b.finish()
}

fn van<R: Rng>(rng: &mut R) -> Shape {
    let l = rng.gen_range(4.8..5.5);
    let w = rng.gen_range(1.9..2.02);
    let h = rng.gen_range(1.9..2.3);
    // Vans are mostly white or silver commercial vehicles.
    let body = if rng.gen_bool(0.6) { jitter(rng, rgb(238.0, 238.0, 235.0), 0.04) } else { paint(rng) };
    let hw = w / 2.0;
    let (x0, x1) = (-l / 2.0, l / 2.0);
    let mut b = Builder::new(ObjectClass::Van);
    let r = rng.gen_range(0.33..0.36);
    let (rear_axle, front_axle) = (-l / 2.0 + rng.gen_range(0.9..1.1), l / 2.0 - 0.85);
    for (x, y) in [(rear_axle, hw + 0.01), (rear_axle, -hw - 0.01), (front_axle, hw + 0.01), (front_axle, -hw - 0.01)] {
        b.wheel(x, y, 0.24, r);
    }
    let hood = rng.gen_range(1.0..1.15);
    let nose = rng.gen_range(0.65..0.85);
    // One boxy body: vertical rear, flat roof, long sloping windscreen, short vertical nose.
    b.prism(
        &[(x0, 0.32), (x0, h), (x1 - nose - 0.05, h), (x1, hood), (x1, 0.32)],
        Axis::Y,
        -hw,
        hw,
        |i| if i == 2 { GLASS } else { body },
        body,
    );
    // Cab side windows (proud of the body) and a dark bumper; no windows on the cargo box.
    let (wx0, wx1) = (x1 - nose - 0.85, x1 - nose - 0.1);
    for (y0, y1) in [(hw - 0.02, hw + 0.01), (-hw - 0.01, -hw + 0.02)] {
        b.prism(&[(wx0, hood + 0.05), (wx1 + 0.25, hood + 0.05), (wx1, h - 0.12), (wx0, h - 0.12)], Axis::Y, y0, y1, |_| GLASS, GLASS);
        b.cuboid([x0 + 0.3, y0, 0.5], [x0 + 0.33, y1, h - 0.1], body.map(|c| c * 0.7));
    }
    b.cuboid([x1 - 0.05, -hw + 0.02, 0.3], [x1 + 0.03, hw - 0.02, 0.55], rgb(35.0, 35.0, 38.0));
    b.cuboid([x0 - 0.03, -hw + 0.02, 0.3], [x0 + 0.03, hw - 0.02, 0.5], rgb(35.0, 35.0, 38.0));
    for y in [hw - 0.28, -hw + 0.06] {
        b.cuboid([x1 - 0.03, y, hood - 0.2], [x1 + 0.01, y + 0.22, hood - 0.08], rgb(240.0, 240.0, 215.0));
        b.cuboid([x0 - 0.01, y, 0.7], [x0 + 0.05, y + 0.12, 1.0], rgb(190.0, 20.0, 20.0));
    }
    b.finish()
}

/// One face of a posed object in world coordinates, already lit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldFace {
    /// Range into [`Posed::verts`] via [`Posed::index`].
    pub first: usize,
    pub n: usize,
    pub normal: V3,
    /// Lit colour (B, G, R), 0..255.
    pub colour: Colour,
}

/// An object placed in the world at one instant: world vertices, lit faces and ground shadow
/// polygons.
#[derive(Debug, Clone, PartialEq)]
pub struct Posed {
    pub id: u32,
    pub class: ObjectClass,
    pub verts: Vec<V3>,
    pub index: Vec<usize>,
    pub faces: Vec<WorldFace>,
    /// Convex shadow polygons on the ground (z = 0), one per primitive.
    pub shadows: Vec<Vec<V3>>,
    /// Axis-aligned world bounds of the vertices.
    pub min: V3,
    pub max: V3,
}

/// Lighting of a surface with unit normal `n`: ambient plus Lambertian sun light.
#[inline]
pub fn light(n: &V3, sun: &V3, ambient: f64) -> f64 {
    ambient + (1.0 - ambient) * n.dot(sun).max(0.0)
}

impl Shape {
    /// Places the shape at ground point (x, y) facing `heading_rad` (0 = +x, counter-clockwise
    /// seen from above, as the maths has it), with gait phase `phase_rad`. `sun` is the unit
    /// vector towards the sun; shadows are computed when `shadows` is set.
    #[allow(clippy::too_many_arguments)]
    pub fn pose(
        &self,
        id: u32,
        pos: [f64; 2],
        heading_rad: f64,
        phase_rad: f64,
        sun: &V3,
        ambient: f64,
        shadows: bool,
    ) -> Posed {
        let (ch, sh) = (heading_rad.cos(), heading_rad.sin());
        let yaw = |v: V3| V3::new(pos[0] + ch * v.x - sh * v.y, pos[1] + sh * v.x + ch * v.y, v.z);
        let rot = |v: V3| V3::new(ch * v.x - sh * v.y, sh * v.x + ch * v.y, v.z);
        let mut verts = Vec::with_capacity(self.verts.len());
        let mut part_rot: Vec<(f64, f64)> = Vec::with_capacity(self.parts.len());
        for p in &self.parts {
            let (c, s) = match p.joint {
                Joint::Fixed => (1.0, 0.0),
                Joint::Swing { amplitude_rad, offset_rad, .. } => {
                    let a = amplitude_rad * (phase_rad + offset_rad).sin();
                    (a.cos(), a.sin())
                }
            };
            part_rot.push((c, s));
            let pivot = match p.joint {
                Joint::Fixed => V3::zeros(),
                Joint::Swing { pivot, .. } => V3::from(pivot),
            };
            for v in &self.verts[p.first_vert..p.end_vert] {
                let d = v - pivot;
                // Rotation about y: x' = c·x + s·z, z' = −s·x + c·z.
                let r = V3::new(c * d.x + s * d.z, d.y, -s * d.x + c * d.z) + pivot;
                verts.push(yaw(r));
            }
        }
        let faces = self
            .faces
            .iter()
            .map(|f| {
                let (c, s) = part_rot[f.part];
                let n = f.normal;
                let normal = rot(V3::new(c * n.x + s * n.z, n.y, -s * n.x + c * n.z));
                let l = light(&normal, sun, ambient) as f32;
                WorldFace { first: f.first, n: f.n, normal, colour: f.colour.map(|c| c * l) }
            })
            .collect();
        let (mut min, mut max) = (V3::repeat(f64::INFINITY), V3::repeat(f64::NEG_INFINITY));
        for v in &verts {
            min = min.inf(v);
            max = max.sup(v);
        }
        let shadows = if shadows && sun.z > 1e-3 {
            self.solids
                .iter()
                .map(|&(a, b)| {
                    let pts: Vec<[f64; 2]> = verts[a..b]
                        .iter()
                        .map(|v| [v.x - v.z * sun.x / sun.z, v.y - v.z * sun.y / sun.z])
                        .collect();
                    convex_hull(pts).into_iter().map(|p| V3::new(p[0], p[1], 0.0)).collect()
                })
                .collect()
        } else {
            Vec::new()
        };
        Posed { id, class: self.class, verts, index: self.index.clone(), faces, shadows, min, max }
    }
}

/// Convex hull (Andrew's monotone chain), counter-clockwise, no collinear points.
fn convex_hull(mut pts: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(pts.len() + 1);
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> =
            if pass == 0 { Box::new(pts.iter()) } else { Box::new(pts.iter().rev()) };
        for &p in iter {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn class_sizes_are_typical() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..50 {
            let p = Shape::random(ObjectClass::Pedestrian, &mut rng).size_m;
            assert!((1.6..=1.9).contains(&p[2]), "pedestrian {p:?}");
            let m = Shape::random(ObjectClass::Motorcycle, &mut rng).size_m;
            assert!((1.85..=2.3).contains(&m[0]) && (1.25..=1.6).contains(&m[2]), "motorcycle {m:?}");
            let c = Shape::random(ObjectClass::Car, &mut rng).size_m;
            assert!((4.2..=4.75).contains(&c[0]) && (1.4..=1.52).contains(&c[2]), "car {c:?}");
            let v = Shape::random(ObjectClass::Van, &mut rng).size_m;
            assert!((4.8..=5.6).contains(&v[0]) && (1.9..=2.3).contains(&v[2]), "van {v:?}");
        }
    }

    #[test]
    fn faces_point_outwards_and_legs_swing() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let s = Shape::random(ObjectClass::Pedestrian, &mut rng);
        let sun = V3::new(0.0, 0.0, 1.0);
        let a = s.pose(1, [0.0, 0.0], 0.0, 0.0, &sun, 0.4, true);
        assert!(a.faces.iter().any(|f| f.normal.x > 0.99));
        for f in &a.faces {
            let fc: V3 = (0..f.n).map(|k| a.verts[a.index[f.first + k]]).sum::<V3>() / f.n as f64;
            // The top of the hair faces up, the soles face down.
            if fc.z > s.size_m[2] - 0.001 {
                assert!(f.normal.z > 0.99, "{f:?}");
            }
            if fc.z < 1e-9 {
                assert!(f.normal.z < -0.99, "{f:?}");
            }
        }
        let b = s.pose(1, [0.0, 0.0], 0.0, std::f64::consts::FRAC_PI_2, &sun, 0.4, true);
        let foot_x = |p: &Posed| p.verts.iter().filter(|v| v.z < 0.2).map(|v| v.x).fold(f64::MIN, f64::max);
        assert!(foot_x(&b) > foot_x(&a) + 0.2, "legs did not swing");
        assert!(!b.shadows.is_empty() && b.shadows.iter().all(|h| h.len() >= 3));
    }

    #[test]
    fn hull_of_square_with_inner_point() {
        let h = convex_hull(vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.5, 0.5]]);
        assert_eq!(h.len(), 4);
    }
}
