//! Rendering one camera view: the cached static background (ray-traced once per camera pose),
//! then shadows and objects rasterised as projected convex polygons with a z-buffer and an
//! object-id buffer.
//!
//! Depth keys are *inverse* depths (bigger = nearer, 0 = sky): 1/z_camera for the pinhole, where
//! it is exactly affine in screen space over a planar face, and 1/distance for the fisheye, whose
//! faces are subdivided into small triangles so both the curved edges and the affine depth
//! approximation are right to well under a pixel.

use super::camera::{FisheyeCamera, PinholeCamera};
use super::objects::{Colour, Posed};
use super::world::World;
use nalgebra::Vector3;

type V3 = Vector3<f64>;

/// A projected vertex: continuous pixel position and inverse depth.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Sv {
    pub x: f32,
    pub y: f32,
    pub iz: f32,
}

/// Target fisheye sub-triangle edge length, pixels.
const FISHEYE_EDGE_PX: f64 = 6.0;
/// Most vertices of one world polygon (shadow hulls of 10-sided cylinders have up to 20).
const MAX_VERTS: usize = 40;
/// Pinhole near plane, metres.
const NEAR_M: f64 = 0.05;

/// Rasterises a convex screen polygon: calls `f(x, y, iz)` for every pixel whose centre lies
/// inside (half-open on the right and bottom edges, so faces sharing an edge neither overlap nor
/// leave gaps) and inside the row spans.
pub fn raster_convex<F: FnMut(usize, usize, f32)>(poly: &[Sv], spans: &[(i32, i32)], mut f: F) {
    let n = poly.len();
    if n < 3 {
        return;
    }
    let Some((a, b, c)) = depth_plane(poly) else { return };
    let (mut ymin, mut ymax) = (f32::INFINITY, f32::NEG_INFINITY);
    for v in poly {
        ymin = ymin.min(v.y);
        ymax = ymax.max(v.y);
    }
    let j0 = ((ymin - 0.5).ceil() as i64).max(0);
    let j1 = ((ymax - 0.5).ceil() as i64).min(spans.len() as i64);
    for j in j0..j1 {
        let yc = j as f32 + 0.5;
        let (mut xl, mut xr) = (f32::INFINITY, f32::NEG_INFINITY);
        let mut prev = poly[n - 1];
        for &v in poly {
            if (prev.y <= yc) != (v.y <= yc) {
                let x = prev.x + (yc - prev.y) * (v.x - prev.x) / (v.y - prev.y);
                xl = xl.min(x);
                xr = xr.max(x);
            }
            prev = v;
        }
        // Also skips NaN spans (degenerate edges).
        if xl.partial_cmp(&xr) != Some(std::cmp::Ordering::Less) {
            continue;
        }
        let (lo, hi) = spans[j as usize];
        let i0 = ((xl - 0.5).ceil() as i64).max(lo as i64);
        let i1 = ((xr - 0.5).ceil() as i64).min(hi as i64);
        let mut iz = a * (i0 as f32 + 0.5) + b * yc + c;
        for i in i0..i1 {
            f(i as usize, j as usize, iz);
            iz += a;
        }
    }
}

/// The affine inverse-depth plane iz = a·x + b·y + c through the polygon (from its
/// largest-area vertex triple); `None` for an edge-on polygon.
fn depth_plane(p: &[Sv]) -> Option<(f32, f32, f32)> {
    let p0 = p[0];
    let mut best = (0.0f64, 1, 2);
    for k in 1..p.len() - 1 {
        let (a, b) = (p[k], p[k + 1]);
        let det = ((a.x - p0.x) as f64) * ((b.y - p0.y) as f64) - ((a.y - p0.y) as f64) * ((b.x - p0.x) as f64);
        if det.abs() > best.0.abs() {
            best = (det, k, k + 1);
        }
    }
    let (det, j, k) = best;
    if det.abs() < 1e-9 {
        return None;
    }
    let (p1, p2) = (p[j], p[k]);
    let (ux, uy, uz) = ((p1.x - p0.x) as f64, (p1.y - p0.y) as f64, (p1.iz - p0.iz) as f64);
    let (vx, vy, vz) = ((p2.x - p0.x) as f64, (p2.y - p0.y) as f64, (p2.iz - p0.iz) as f64);
    let a = (uz * vy - uy * vz) / det;
    let b = (ux * vz - uz * vx) / det;
    let c = p0.iz as f64 - a * p0.x as f64 - b * p0.y as f64;
    Some((a as f32, b as f32, c as f32))
}

/// A camera the rasteriser can draw world polygons into.
pub trait Projector {
    /// Optical centre (for back-face culling).
    fn eye(&self) -> V3;
    /// Projects a planar convex world polygon; `emit` receives one or more convex screen polygons
    /// covering its image.
    fn polygon(&self, world: &[V3], emit: &mut dyn FnMut(&[Sv]));
}

impl Projector for PinholeCamera {
    fn eye(&self) -> V3 {
        self.position
    }

    fn polygon(&self, world: &[V3], emit: &mut dyn FnMut(&[Sv])) {
        let mut cam: [V3; MAX_VERTS] = [V3::zeros(); MAX_VERTS];
        let n = world.len().min(MAX_VERTS);
        for (c, w) in cam.iter_mut().zip(world) {
            *c = self.to_camera(w);
        }
        // Clip against the near plane (Sutherland–Hodgman, one plane).
        let mut clipped: [V3; 2 * MAX_VERTS] = [V3::zeros(); 2 * MAX_VERTS];
        let mut m = 0;
        for k in 0..n {
            let (a, b) = (cam[k], cam[(k + 1) % n]);
            let (ia, ib) = (a.z >= NEAR_M, b.z >= NEAR_M);
            if ia {
                clipped[m] = a;
                m += 1;
            }
            if ia != ib {
                let t = (NEAR_M - a.z) / (b.z - a.z);
                clipped[m] = a + (b - a) * t;
                m += 1;
            }
        }
        if m < 3 {
            return;
        }
        let mut out = [Sv::default(); 2 * MAX_VERTS];
        for k in 0..m {
            let p = self.project_camera(&clipped[k]);
            out[k] = Sv { x: p.x as f32, y: p.y as f32, iz: (1.0 / clipped[k].z) as f32 };
        }
        emit(&out[..m]);
    }
}

impl FisheyeCamera {
    #[inline]
    fn sv(&self, w: &V3) -> Option<Sv> {
        let d = w - self.position;
        if d.z > -0.05 {
            return None; // at or above the lens: never part of the downward view
        }
        let (p, _) = self.project_dir(&d)?;
        Some(Sv { x: p.x as f32, y: p.y as f32, iz: (1.0 / d.norm()) as f32 })
    }
}

impl Projector for FisheyeCamera {
    fn eye(&self) -> V3 {
        self.position
    }

    fn polygon(&self, world: &[V3], emit: &mut dyn FnMut(&[Sv])) {
        let n = world.len().min(MAX_VERTS);
        let mut sv = [Sv::default(); MAX_VERTS];
        for k in 0..n {
            match self.sv(&world[k]) {
                Some(s) => sv[k] = s,
                None => return,
            }
        }
        let r_max = self.circle_radius_px() as f32 + 2.0;
        let (cx, cy) = (self.center.x as f32, self.center.y as f32);
        if sv[..n].iter().all(|s| ((s.x - cx).powi(2) + (s.y - cy).powi(2)).sqrt() > r_max) {
            return;
        }
        let mut longest = 0.0f32;
        for k in 0..n {
            let (a, b) = (sv[k], sv[(k + 1) % n]);
            longest = longest.max((a.x - b.x).abs().max((a.y - b.y).abs()));
        }
        let div = ((longest as f64 / FISHEYE_EDGE_PX).ceil() as usize).clamp(1, 24);
        if div == 1 {
            emit(&sv[..n]);
            return;
        }
        // Fan triangles, each split into div² sub-triangles on a barycentric grid.
        let mut grid: Vec<Option<Sv>> = Vec::with_capacity((div + 1) * (div + 2) / 2);
        for k in 1..n - 1 {
            let (o, e1, e2) = (world[0], world[k] - world[0], world[k + 1] - world[0]);
            grid.clear();
            for a in 0..=div {
                for b in 0..=(div - a) {
                    let p = o + e1 * (a as f64 / div as f64) + e2 * (b as f64 / div as f64);
                    grid.push(self.sv(&p));
                }
            }
            // Row a starts at index sum_{r<a} (div + 1 - r).
            let start = |a: usize| a * (div + 1) - a * (a.saturating_sub(1)) / 2;
            let at = |a: usize, b: usize| grid[start(a) + b];
            for a in 0..div {
                for b in 0..(div - a) {
                    if let (Some(p), Some(q), Some(r)) = (at(a, b), at(a + 1, b), at(a, b + 1)) {
                        emit(&[p, q, r]);
                    }
                    if a + b + 1 < div {
                        if let (Some(p), Some(q), Some(r)) = (at(a + 1, b), at(a + 1, b + 1), at(a, b + 1)) {
                            emit(&[p, q, r]);
                        }
                    }
                }
            }
        }
    }
}

/// Per-object pixel statistics of one rendered view.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ObjStats {
    pub id: u32,
    /// Pixels showing the object.
    pub visible: u32,
    /// Pixels it would cover with nothing else in the scene.
    pub unoccluded: u32,
    /// Tight pixel bounds of the visible pixels, inclusive: (x0, y0, x1, y1).
    pub bounds: Option<(u32, u32, u32, u32)>,
    /// Mean pixel centre of the visible pixels.
    pub centroid: Option<(f64, f64)>,
}

/// Buffers of one camera view.
#[derive(Debug, Clone)]
pub struct Layer {
    pub width: usize,
    pub height: usize,
    /// Per row the imaged pixel range [lo, hi) (the fisheye image circle).
    pub spans: Vec<(i32, i32)>,
    pub bg: Vec<u8>,
    pub bg_iz: Vec<f32>,
    pub bg_ground: Vec<bool>,
    pub zbuf: Vec<f32>,
    /// Object id per pixel of the last render, 0 = background.
    pub ids: Vec<u32>,
    /// Composite (before imaging), B, G, R.
    pub colour: Vec<u8>,
    cover: Vec<u32>,
    cover_stamp: u32,
    shade: Vec<u32>,
    shade_stamp: u32,
}

#[inline]
fn to_u8(c: Colour) -> [u8; 3] {
    // `as u8` saturates (and maps NaN to 0); adding 0.5 rounds the non-negative values
    // without a libm `roundf` call.
    c.map(|v| (v + 0.5) as u8)
}

impl Layer {
    fn new(width: usize, height: usize, spans: Vec<(i32, i32)>) -> Self {
        let n = width * height;
        Self {
            width,
            height,
            spans,
            bg: vec![0; 3 * n],
            bg_iz: vec![0.0; n],
            bg_ground: vec![false; n],
            zbuf: vec![0.0; n],
            ids: vec![0; n],
            colour: vec![0; 3 * n],
            cover: vec![0; n],
            cover_stamp: 0,
            shade: vec![0; n],
            shade_stamp: 0,
        }
    }

    /// The fisheye view with its background ray-traced (2x2 supersampled; done once).
    pub fn fisheye(cam: &FisheyeCamera, world: &World) -> Self {
        let (w, h) = (cam.width, cam.height);
        let r = cam.circle_radius_px();
        let spans = (0..h)
            .map(|j| {
                let dy = j as f64 + 0.5 - cam.center.y;
                if dy.abs() > r {
                    return (0, 0);
                }
                let dx = (r * r - dy * dy).sqrt();
                let lo = (cam.center.x - dx - 0.5).ceil().max(0.0) as i32;
                let hi = ((cam.center.x + dx - 0.5).floor() + 1.0).clamp(0.0, w as f64) as i32;
                (lo, hi.max(lo))
            })
            .collect();
        let mut layer = Layer::new(w, h, spans);
        let all: Vec<usize> = (0..world.boxes.len()).collect();
        for j in 0..h {
            let (lo, hi) = layer.spans[j];
            for i in lo as usize..hi as usize {
                let p = j * w + i;
                let centre = crate::geom::Point2::new(i as f64 + 0.5, j as f64 + 0.5);
                let Some(d) = cam.unproject(centre) else { continue };
                let hit = world.trace(&cam.position, &d, &all);
                layer.bg_iz[p] = if hit.t.is_finite() { (1.0 / hit.t) as f32 } else { 0.0 };
                layer.bg_ground[p] = hit.ground;
                let mut acc = [0.0f32; 3];
                for (sx, sy) in [(0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)] {
                    let sub = crate::geom::Point2::new(i as f64 + sx, j as f64 + sy);
                    let c = match cam.unproject(sub) {
                        Some(d) => world.trace(&cam.position, &d, &all).colour,
                        None => hit.colour,
                    };
                    for k in 0..3 {
                        acc[k] += c[k] * 0.25;
                    }
                }
                layer.bg[3 * p..3 * p + 3].copy_from_slice(&to_u8(acc));
            }
        }
        layer
    }

    /// An empty pinhole view (call [`Layer::trace_pinhole_background`] per pose).
    pub fn pinhole(width: usize, height: usize) -> Self {
        Layer::new(width, height, vec![(0, width as i32); height])
    }

    /// Ray-traces the static background for a pinhole pose, one ray per `block` x `block`
    /// pixels (1 for still frames; 2 when motion blur will smear the frame anyway), testing each
    /// row only against the static boxes whose projected bounds reach it.
    pub fn trace_pinhole_background(&mut self, cam: &PinholeCamera, world: &World, block: usize) {
        let block = block.max(1);
        let (w, h) = (self.width, self.height);
        let mut rects: Vec<(usize, f64, f64, f64, f64)> = Vec::new();
        for (bi, b) in world.boxes.iter().enumerate() {
            let (mut x0, mut y0, mut x1, mut y1) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
            let mut behind = false;
            for k in 0..8 {
                let c = V3::new(
                    if k & 1 == 0 { b.min.x } else { b.max.x },
                    if k & 2 == 0 { b.min.y } else { b.max.y },
                    if k & 4 == 0 { b.min.z } else { b.max.z },
                );
                let cc = cam.to_camera(&c);
                if cc.z <= NEAR_M {
                    behind = true;
                    continue;
                }
                let p = cam.project_camera(&cc);
                (x0, y0, x1, y1) = (x0.min(p.x), y0.min(p.y), x1.max(p.x), y1.max(p.y));
            }
            if behind {
                // Partly behind the camera: its image is unbounded, test it everywhere.
                rects.push((bi, f64::NEG_INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::INFINITY));
            } else if x1 >= 0.0 && y1 >= 0.0 && x0 <= w as f64 && y0 <= h as f64 {
                rects.push((bi, x0 - 1.0, y0 - 1.0, x1 + 1.0, y1 + 1.0));
            }
        }
        let rt = cam.rot.transpose();
        let f = cam.focal_px;
        // Unnormalised rays d = Rᵀ·((x − cx)/f, (y − cy)/f, 1): their camera z is 1, so the
        // inverse depth of a hit at parameter t is simply 1/t.
        let step = rt * V3::new(block as f64 / f, 0.0, 0.0);
        let mut cands: Vec<usize> = Vec::with_capacity(rects.len());
        let mut row_cands: Vec<(usize, f64, f64)> = Vec::with_capacity(rects.len());
        for j0 in (0..h).step_by(block) {
            let yc = j0 as f64 + block as f64 / 2.0;
            row_cands.clear();
            row_cands.extend(rects.iter().filter(|r| yc >= r.2 && yc <= r.4).map(|r| (r.0, r.1, r.3)));
            let x_first = block as f64 / 2.0;
            let mut d = rt * V3::new((x_first - cam.center.x) / f, (yc - cam.center.y) / f, 1.0);
            for i0 in (0..w).step_by(block) {
                let xc = i0 as f64 + x_first;
                cands.clear();
                cands.extend(row_cands.iter().filter(|r| xc >= r.1 && xc <= r.2).map(|r| r.0));
                let hit = world.trace(&cam.position, &d, &cands);
                let iz = if hit.t.is_finite() { (1.0 / hit.t) as f32 } else { 0.0 };
                let c = to_u8(hit.colour);
                for j in j0..(j0 + block).min(h) {
                    for i in i0..(i0 + block).min(w) {
                        let p = j * w + i;
                        self.bg_iz[p] = iz;
                        self.bg_ground[p] = hit.ground;
                        self.bg[3 * p..3 * p + 3].copy_from_slice(&c);
                    }
                }
                d += step;
            }
        }
    }

    /// Composes background, shadows (darkening ground pixels by `shadow_factor`, once however
    /// many shadows overlap) and objects; returns per-object statistics in `objs` order.
    pub fn draw(&mut self, proj: &dyn Projector, objs: &[Posed], shadow_factor: Option<f32>) -> Vec<ObjStats> {
        self.colour.copy_from_slice(&self.bg);
        self.zbuf.copy_from_slice(&self.bg_iz);
        self.ids.fill(0);
        let w = self.width;
        let eye = proj.eye();
        let mut pts: Vec<V3> = Vec::with_capacity(32);
        if let Some(k) = shadow_factor {
            self.shade_stamp = self.shade_stamp.wrapping_add(1);
            if self.shade_stamp == 0 {
                self.shade.fill(0);
                self.shade_stamp = 1;
            }
            let stamp = self.shade_stamp;
            let (shade, colour, ground, spans) = (&mut self.shade, &mut self.colour, &self.bg_ground, &self.spans);
            for o in objs {
                for poly in &o.shadows {
                    proj.polygon(poly, &mut |sv| {
                        raster_convex(sv, spans, |x, y, _| {
                            let p = y * w + x;
                            if ground[p] && shade[p] != stamp {
                                shade[p] = stamp;
                                for c in &mut colour[3 * p..3 * p + 3] {
                                    *c = (*c as f32 * k) as u8;
                                }
                            }
                        })
                    });
                }
            }
        }
        let mut stats = Vec::with_capacity(objs.len());
        let mut regions = Vec::with_capacity(objs.len());
        for o in objs {
            self.cover_stamp = self.cover_stamp.wrapping_add(1);
            if self.cover_stamp == 0 {
                self.cover.fill(0);
                self.cover_stamp = 1;
            }
            let stamp = self.cover_stamp;
            let mut unoccluded = 0u32;
            let (mut bx0, mut by0, mut bx1, mut by1) = (f32::INFINITY, f32::INFINITY, f32::NEG_INFINITY, f32::NEG_INFINITY);
            let (cover, zbuf, ids, colour, spans) =
                (&mut self.cover, &mut self.zbuf, &mut self.ids, &mut self.colour, &self.spans);
            for f in &o.faces {
                let v0 = o.verts[o.index[f.first]];
                if f.normal.dot(&(v0 - eye)) >= 0.0 {
                    continue;
                }
                pts.clear();
                pts.extend((0..f.n).map(|k| o.verts[o.index[f.first + k]]));
                let c = to_u8(f.colour);
                proj.polygon(&pts, &mut |sv| {
                    for v in sv {
                        (bx0, by0, bx1, by1) = (bx0.min(v.x), by0.min(v.y), bx1.max(v.x), by1.max(v.y));
                    }
                    raster_convex(sv, spans, |x, y, iz| {
                        let p = y * w + x;
                        if cover[p] != stamp {
                            cover[p] = stamp;
                            unoccluded += 1;
                        }
                        if iz > zbuf[p] {
                            zbuf[p] = iz;
                            ids[p] = o.id;
                            colour[3 * p..3 * p + 3].copy_from_slice(&c);
                        }
                    })
                });
            }
            regions.push((bx0, by0, bx1, by1));
            stats.push(ObjStats { id: o.id, unoccluded, ..ObjStats::default() });
        }
        for (s, &(x0, y0, x1, y1)) in stats.iter_mut().zip(&regions) {
            if s.unoccluded == 0 {
                continue;
            }
            let clampx = |v: f32| (v.floor().max(0.0) as usize).min(w - 1);
            let clampy = |v: f32| (v.floor().max(0.0) as usize).min(self.height - 1);
            let (x0, x1, y0, y1) = (clampx(x0), clampx(x1), clampy(y0), clampy(y1));
            let (mut n, mut sx, mut sy) = (0u32, 0.0f64, 0.0f64);
            let (mut mx0, mut my0, mut mx1, mut my1) = (u32::MAX, u32::MAX, 0u32, 0u32);
            for y in y0..=y1 {
                let row = &self.ids[y * w..(y + 1) * w];
                for (x, &id) in row.iter().enumerate().take(x1 + 1).skip(x0) {
                    if id == s.id {
                        n += 1;
                        sx += x as f64 + 0.5;
                        sy += y as f64 + 0.5;
                        (mx0, my0, mx1, my1) = (mx0.min(x as u32), my0.min(y as u32), mx1.max(x as u32), my1.max(y as u32));
                    }
                }
            }
            s.visible = n;
            if n > 0 {
                s.bounds = Some((mx0, my0, mx1, my1));
                s.centroid = Some((sx / n as f64, sy / n as f64));
            }
        }
        stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn full(w: usize, h: usize) -> Vec<(i32, i32)> {
        vec![(0, w as i32); h]
    }

    #[test]
    fn adjacent_triangles_cover_a_square_exactly_once() {
        let sv = |x: f32, y: f32| Sv { x, y, iz: 1.0 };
        let mut count = [0u8; 100];
        let spans = full(10, 10);
        for tri in [[sv(1.0, 1.0), sv(9.0, 1.0), sv(9.0, 9.0)], [sv(1.0, 1.0), sv(9.0, 9.0), sv(1.0, 9.0)]] {
            raster_convex(&tri, &spans, |x, y, _| count[y * 10 + x] += 1);
        }
        for y in 0..10 {
            for x in 0..10 {
                let inside = (1..9).contains(&x) && (1..9).contains(&y);
                assert_eq!(count[y * 10 + x], inside as u8, "pixel {x},{y}");
            }
        }
    }

    #[test]
    fn depth_is_interpolated_affinely() {
        let poly = [Sv { x: 0.0, y: 0.0, iz: 0.0 }, Sv { x: 10.0, y: 0.0, iz: 1.0 }, Sv { x: 0.0, y: 10.0, iz: 0.0 }];
        raster_convex(&poly, &full(10, 10), |x, _, iz| assert!((iz - (x as f32 + 0.5) / 10.0).abs() < 1e-5));
    }
}
