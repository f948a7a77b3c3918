//! The static world: textured ground with the road, kerbs, sidewalks and markings, a building
//! front and street lamps, lit by a sun. Both cameras ray-trace it for their backgrounds.

use super::camera::azimuth_dir;
use super::objects::{light, rgb, Colour};
use super::scenario::{LineStyle, Scenario, Side};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

type V3 = Vector3<f64>;

/// Side of the ground-noise tile (texels).
const TEX: usize = 256;

/// An axis-aligned static box (lamp post, lamp arm, building).
#[derive(Debug, Clone, PartialEq)]
pub struct StaticBox {
    pub min: V3,
    pub max: V3,
    pub colour: Colour,
    /// The front (−y) face carries a window grid.
    pub facade: bool,
}

/// What a ray from a camera hits first.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    pub colour: Colour,
    /// Ray parameter of the hit (the distance for a unit direction); infinite for the sky.
    pub t: f64,
    /// The ray hit the ground (shadows may fall there).
    pub ground: bool,
}

/// The static scene of a scenario.
#[derive(Debug, Clone)]
pub struct World {
    half_width: f64,
    kerb_out: f64,
    walk_out: f64,
    lane_width: f64,
    lanes: u32,
    marking: f64,
    centre_line: LineStyle,
    lane_line: LineStyle,
    dash: f64,
    period: f64,
    pub boxes: Vec<StaticBox>,
    tex: Vec<f32>,
    /// Unit vector towards the sun.
    pub sun: V3,
    pub ambient: f64,
    ground_light: f32,
    /// Calibration marker lying on the ground, if one is placed ([`GroundMarker`]).
    pub marker: Option<GroundMarker>,
}

/// A calibration marker: a flat saturated-magenta disc on the ground, the simulated stand-in for
/// the target an installer lays on the road while calibrating the LUT (`calib grid`). Magenta is
/// a colour nothing else on the site has, so the PTZ side can find it by colour alone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundMarker {
    pub x_m: f64,
    pub y_m: f64,
    pub radius_m: f64,
}

/// The marker's colour before lighting (RGB).
pub const MARKER_RGB: [f32; 3] = [255.0, 0.0, 255.0];

impl World {
    pub fn new(s: &Scenario) -> Self {
        let r = &s.road;
        let hw = r.half_width_m();
        let kerb_out = hw + r.kerb_width_m;
        let walk_out = kerb_out + r.sidewalk_width_m;
        let el = s.imaging.sun_elevation_deg.to_radians();
        let sun = azimuth_dir(s.imaging.sun_azimuth_deg) * el.cos() + V3::new(0.0, 0.0, el.sin());
        let c = &s.clutter;
        let mut boxes = Vec::new();
        let pole = rgb(75.0, 78.0, 82.0);
        for p in &c.poles {
            let sign = match p.side {
                Side::Near => 1.0,
                Side::Far => -1.0,
            };
            let y = sign * (kerb_out + 0.5);
            let hwp = c.pole_width_m / 2.0;
            boxes.push(StaticBox {
                min: V3::new(p.x_m - hwp, y - hwp, 0.0),
                max: V3::new(p.x_m + hwp, y + hwp, c.pole_height_m),
                colour: pole,
                facade: false,
            });
            // The lamp arm reaches 1.8 m over the road.
            let (y0, y1) = if sign > 0.0 { (y - 1.8, y) } else { (y, y + 1.8) };
            boxes.push(StaticBox {
                min: V3::new(p.x_m - 0.08, y0, c.pole_height_m - 0.15),
                max: V3::new(p.x_m + 0.08, y1, c.pole_height_m),
                colour: pole,
                facade: false,
            });
        }
        if c.building {
            let front = hw + s.omni.setback_m + c.building_setback_m;
            boxes.push(StaticBox {
                min: V3::new(c.building_x_m[0], front, 0.0),
                max: V3::new(c.building_x_m[1], front + 15.0, c.building_height_m),
                colour: rgb(176.0, 150.0, 120.0),
                facade: true,
            });
        }
        let mut rng = ChaCha8Rng::seed_from_u64(s.seed ^ 0x5eed_7e47);
        let tex = noise_tile(&mut rng);
        let ambient = s.imaging.ambient;
        let ground_light = light(&V3::z(), &sun, ambient) as f32;
        Self {
            half_width: hw,
            kerb_out,
            walk_out,
            lane_width: r.lane_width_m,
            lanes: r.lanes_per_direction,
            marking: r.marking_width_m,
            centre_line: r.centre_line,
            lane_line: r.lane_line,
            dash: r.dash_length_m,
            period: r.dash_length_m + r.dash_gap_m,
            boxes,
            tex,
            sun,
            ambient,
            ground_light,
            marker: None,
        }
    }

    /// The near road edge (kerb line) y, and the outer edge of each sidewalk.
    pub fn half_width(&self) -> f64 {
        self.half_width
    }

    /// y range of the sidewalk on one side (near: +y).
    pub fn sidewalk(&self, near: bool) -> (f64, f64) {
        if near {
            (self.kerb_out, self.walk_out)
        } else {
            (-self.walk_out, -self.kerb_out)
        }
    }

    #[inline]
    fn tex_at(&self, u: f64, v: f64) -> f32 {
        let (i, j) = (ifloor(u) as usize & (TEX - 1), ifloor(v) as usize & (TEX - 1));
        self.tex[j * TEX + i]
    }

    #[inline]
    fn line(&self, style: LineStyle, d: f64, x: f64) -> bool {
        let m = self.marking / 2.0;
        match style {
            LineStyle::None => false,
            LineStyle::Solid => d.abs() < m,
            LineStyle::Dashed => d.abs() < m && frac(x / self.period) * self.period < self.dash,
            LineStyle::Double => (d.abs() - (m + 0.06)).abs() < m,
        }
    }

    /// Lit ground colour at (x, y) (without shadows).
    pub fn ground_colour(&self, x: f64, y: f64) -> Colour {
        if let Some(m) = self.marker {
            let (dx, dy) = (x - m.x_m, y - m.y_m);
            if dx * dx + dy * dy <= m.radius_m * m.radius_m {
                let c = rgb(MARKER_RGB[0], MARKER_RGB[1], MARKER_RGB[2]);
                return c.map(|v| v * self.ground_light);
            }
        }
        let ay = y.abs();
        let fine = self.tex_at(x / 0.03, y / 0.03);
        let coarse = self.tex_at(x / 0.7 + 97.0, y / 0.7 + 31.0);
        let (base, k) = if ay < self.half_width {
            let mut marked = self.line(self.centre_line, ay, x)
                || (ay - (self.half_width - 0.3)).abs() < self.marking / 2.0;
            if self.lanes == 2 {
                marked |= self.line(self.lane_line, ay - self.lane_width, x);
            }
            if marked {
                (rgb(222.0, 222.0, 215.0), 0.04 * fine)
            } else {
                (rgb(84.0, 86.0, 90.0), 0.10 * fine + 0.08 * coarse)
            }
        } else if ay < self.kerb_out {
            (rgb(168.0, 166.0, 160.0), 0.05 * fine)
        } else if ay < self.walk_out {
            let tile = |v: f64| frac(v / 0.6) < 0.04;
            let joint = tile(x) || tile(ay - self.kerb_out);
            let c = if joint { rgb(105.0, 100.0, 95.0) } else { rgb(152.0, 142.0, 130.0) };
            (c, 0.06 * fine + 0.05 * coarse)
        } else if y < 0.0 {
            (rgb(72.0, 112.0, 52.0), 0.18 * fine + 0.15 * coarse)
        } else {
            let tile = |v: f64| frac(v / 1.2) < 0.025;
            let c = if tile(x) || tile(y) { rgb(120.0, 118.0, 112.0) } else { rgb(172.0, 168.0, 158.0) };
            (c, 0.05 * fine + 0.06 * coarse)
        };
        let l = self.ground_light * (1.0 + k);
        base.map(|c| c * l)
    }

    /// Sky seen along unit direction `d`.
    pub fn sky_colour(&self, d: &V3) -> Colour {
        let up = d.z.clamp(0.0, 1.0) as f32;
        let horizon = rgb(205.0, 212.0, 220.0);
        let zenith = rgb(120.0, 160.0, 215.0);
        [0, 1, 2].map(|i| horizon[i] + (zenith[i] - horizon[i]) * up.sqrt())
    }

    /// First hit of the ray `o + t·d` among the ground, the static boxes listed in
    /// `candidates`, and the sky.
    pub fn trace(&self, o: &V3, d: &V3, candidates: &[usize]) -> Hit {
        let mut best_t = f64::INFINITY;
        let mut best: Option<(usize, usize, f64)> = None;
        for &bi in candidates {
            if let Some((t, axis, sign)) = ray_box(o, d, &self.boxes[bi]) {
                if t < best_t {
                    best_t = t;
                    best = Some((bi, axis, sign));
                }
            }
        }
        let t_ground = if d.z < -1e-12 { -o.z / d.z } else { f64::INFINITY };
        if let Some((bi, axis, sign)) = best {
            if best_t < t_ground {
                let b = &self.boxes[bi];
                let mut n = V3::zeros();
                n[axis] = sign;
                let p = o + d * best_t;
                let mut c = b.colour;
                if b.facade && axis == 1 && sign < 0.0 {
                    let wx = frac(p.x / 3.0);
                    let wz = frac(p.z / 3.2) * 3.2;
                    let shop = p.z < 3.0 && (0.5..2.7).contains(&p.z) && (0.1..0.9).contains(&wx);
                    if shop || (p.z > 3.0 && (0.3..0.7).contains(&wx) && (1.0..2.4).contains(&wz)) {
                        c = rgb(60.0, 72.0, 88.0);
                    }
                }
                let l = light(&n, &self.sun, self.ambient) as f32 * (1.0 + 0.04 * self.tex_at(p.x / 0.05, p.z / 0.05));
                return Hit { colour: c.map(|v| v * l), t: best_t, ground: false };
            }
        }
        if t_ground.is_finite() {
            let p = o + d * t_ground;
            return Hit { colour: self.ground_colour(p.x, p.y), t: t_ground, ground: true };
        }
        Hit { colour: self.sky_colour(&d.normalize()), t: f64::INFINITY, ground: false }
    }
}

/// Floor as an integer. `f64::floor` is a libm call on baseline x86-64 (no SSE4.1), and the
/// background tracer calls this several times per pixel.
#[inline]
fn ifloor(v: f64) -> i64 {
    let i = v as i64;
    i - (v < i as f64) as i64
}

/// Fractional part in [0, 1) (cheaper than `rem_euclid`, which calls `fmod`).
#[inline]
fn frac(v: f64) -> f64 {
    v - ifloor(v) as f64
}

/// Slab test: entry distance, the axis and the sign of the face normal hit.
fn ray_box(o: &V3, d: &V3, b: &StaticBox) -> Option<(f64, usize, f64)> {
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    let mut axis = 0;
    let mut sign = 0.0;
    for a in 0..3 {
        if d[a].abs() < 1e-12 {
            if o[a] < b.min[a] || o[a] > b.max[a] {
                return None;
            }
            continue;
        }
        let inv = 1.0 / d[a];
        let (mut ta, mut tb) = ((b.min[a] - o[a]) * inv, (b.max[a] - o[a]) * inv);
        let mut s = -1.0;
        if ta > tb {
            std::mem::swap(&mut ta, &mut tb);
            s = 1.0;
        }
        if ta > t0 {
            t0 = ta;
            axis = a;
            sign = s;
        }
        t1 = t1.min(tb);
        if t0 > t1 {
            return None;
        }
    }
    if sign == 0.0 {
        return None; // the ray starts inside the box
    }
    Some((t0, axis, sign))
}

/// A tileable noise texture in [−1, 1]: smooth value noise plus fine grain.
fn noise_tile(rng: &mut ChaCha8Rng) -> Vec<f32> {
    const CELL: usize = 16;
    let n = TEX / CELL;
    let lattice: Vec<f32> = (0..n * n).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let mut tex = vec![0.0f32; TEX * TEX];
    for j in 0..TEX {
        for i in 0..TEX {
            let (fx, fy) = (i as f32 / CELL as f32, j as f32 / CELL as f32);
            let (x0, y0) = (fx.floor() as usize, fy.floor() as usize);
            let (tx, ty) = (fx - x0 as f32, fy - y0 as f32);
            let (sx, sy) = (tx * tx * (3.0 - 2.0 * tx), ty * ty * (3.0 - 2.0 * ty));
            let at = |x: usize, y: usize| lattice[(y % n) * n + (x % n)];
            let top = at(x0, y0) + (at(x0 + 1, y0) - at(x0, y0)) * sx;
            let bot = at(x0, y0 + 1) + (at(x0 + 1, y0 + 1) - at(x0, y0 + 1)) * sx;
            let smooth = top + (bot - top) * sy;
            tex[j * TEX + i] = 0.6 * smooth + 0.4 * rng.gen_range(-1.0f32..1.0);
        }
    }
    tex
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rays_hit_ground_boxes_and_sky() {
        let s = Scenario::default();
        let w = World::new(&s);
        let o = V3::new(0.0, 13.0, 5.0);
        let h = w.trace(&o, &V3::new(0.0, 0.0, -1.0), &[]);
        assert!(h.ground && (h.t - 5.0).abs() < 1e-12);
        let h = w.trace(&o, &V3::new(0.0, 0.0, 1.0), &[]);
        assert!(h.t.is_infinite() && !h.ground);
        // Looking at the building front (behind the mount, towards +y) hits it 4 m away.
        let all: Vec<usize> = (0..w.boxes.len()).collect();
        let h = w.trace(&o, &V3::new(0.0, 1.0, 0.0), &all);
        assert!(!h.ground && (h.t - 4.0).abs() < 1e-9, "{h:?}");
        // Asphalt is darker than a marking, the sidewalk lighter than asphalt.
        let asphalt = w.ground_colour(1.0, -1.7);
        let centre = w.ground_colour(1.0, 0.13);
        let walk = w.ground_colour(1.3, 8.5);
        assert!(asphalt[1] < centre[1] && asphalt[1] < walk[1], "{asphalt:?} {centre:?} {walk:?}");
    }
}
