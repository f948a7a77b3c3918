//! LUT grid calibration (`hybridcam calib grid`) and its check (`hybridcam lut check`).
//!
//! The installer's procedure (also in `calib/README.md`), replayed on the simulated site:
//! 1. For every omni grid point (every `step_px`, DESIGN §3) inside the image circle whose ground
//!    point is on the road area (carriageway, kerbs, sidewalks), lay a marker on the ground where
//!    the omni image shows that pixel ([`crate::sim::world::GroundMarker`], a magenta disc whose
//!    radius grows with its distance from the omni mount, so far markers stay visible and near
//!    ones stay small enough that the centroid of their image is the image of their centre).
//! 2. Steer the PTZ until the marker is centred in the PTZ image: find the marker's pixels by
//!    colour, turn the centroid's offset into a pose correction with the camera's pinhole model
//!    ([`super::pose_centring`]), zoom in until the marker is big enough to centre finely, repeat
//!    until the offset is below `tolerance_px`. The pose the *driver reports* is the sample.
//!    Ground points one grid step around the road are calibrated too, so every cell holding road
//!    pixels has four valid corners (the fallback rule for cells with invalid corners extrapolates
//!    flatly and costs degrees near the road's edges).
//! 3. Points where the marker cannot be found (occluded, outside the PTZ's reach) are invalid.
//!
//! Points are visited outward from the one nearest the omni image centre (breadth-first over
//! grid neighbours), each starting from the pose of an already calibrated neighbour — as an
//! installer walks the marker along the road. Only the first point needs a search sweep.
//!
//! The road area and the marker's ground position come from the fisheye model and the ground
//! plane (what the installer reads off the omni image); nothing of the PTZ's mount is used.

use super::{pose_centring, CalibError, SimPtzSession};
use crate::driver::PtzPose;
use crate::geom::Point2;
use crate::image::BgrImage;
use crate::mapping::lut::{GridSample, GridSpec, Lookup, Lut};
use crate::sim::world::GroundMarker;
use crate::sim::Simulator;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use serde::Serialize;
use std::collections::VecDeque;

/// Settings of a grid calibration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridCalibParams {
    pub step_px: f64,
    /// Centring accuracy required of the marker's centroid, PTZ pixels.
    pub tolerance_px: f64,
    /// Correction rounds per point before giving up.
    pub max_rounds: usize,
    /// Marker radius as a fraction of its distance from the omni mount (with `min_radius_m`).
    pub radius_per_m: f64,
    pub min_radius_m: f64,
    /// Zoom in until the marker's smaller image extent is at least this many pixels.
    pub min_extent_px: f64,
    /// Also calibrate ground points up to this many grid steps from a road point (0 = road only).
    pub margin_points: usize,
}

impl Default for GridCalibParams {
    fn default() -> Self {
        Self { step_px: 24.0, tolerance_px: 0.5, max_rounds: 12, radius_per_m: 0.02, min_radius_m: 0.12, min_extent_px: 24.0, margin_points: 1 }
    }
}

/// What a calibration run did.
#[derive(Debug, Clone, Serialize)]
pub struct GridCalibReport {
    pub grid_points: usize,
    pub road_points: usize,
    /// Ground points next to the road calibrated too (see `GridCalibParams::margin_points`).
    pub margin_points: usize,
    pub valid: usize,
    pub invalid: usize,
    pub mean_rounds: f64,
    pub renders: u64,
    pub simulated_s: f64,
}

/// A marker found in a PTZ image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarkerBlob {
    pub centroid: Point2,
    pub pixels: usize,
    pub width_px: f64,
    pub height_px: f64,
    /// The blob reaches the image border (its centroid is then biased).
    pub touches_border: bool,
}

/// Finds the magenta marker: pixels whose red and blue both exceed green by a wide margin
/// (nothing else on the site is magenta; sensor noise is a few grey levels).
pub fn find_marker(img: &BgrImage) -> Option<MarkerBlob> {
    let (mut n, mut sx, mut sy) = (0usize, 0.0, 0.0);
    let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
    for y in 0..img.height {
        let row = &img.data[y * img.width * 3..(y + 1) * img.width * 3];
        for (x, p) in row.chunks_exact(3).enumerate() {
            let (b, g, r) = (p[0] as i32, p[1] as i32, p[2] as i32);
            if r - g > 60 && b - g > 60 {
                n += 1;
                sx += x as f64 + 0.5;
                sy += y as f64 + 0.5;
                x0 = x0.min(x);
                y0 = y0.min(y);
                x1 = x1.max(x);
                y1 = y1.max(y);
            }
        }
    }
    (n > 0).then(|| MarkerBlob {
        centroid: Point2::new(sx / n as f64, sy / n as f64),
        pixels: n,
        width_px: (x1 - x0 + 1) as f64,
        height_px: (y1 - y0 + 1) as f64,
        touches_border: x0 == 0 || y0 == 0 || x1 + 1 == img.width || y1 + 1 == img.height,
    })
}

/// The road area of the site (carriageway, kerbs and sidewalks, within the simulated length):
/// what the installer marks on the omni image as "road".
pub fn on_road_area(sim: &Simulator, g: &Vector3<f64>) -> bool {
    let r = &sim.scenario().road;
    let walk_out = r.half_width_m() + r.kerb_width_m + r.sidewalk_width_m;
    g.y.abs() <= walk_out && g.x.abs() <= r.half_length_m
}

/// Ground point seen at an omni pixel, if it is inside the image circle and on the road area.
pub fn road_ground_point(sim: &Simulator, px: Point2) -> Option<Vector3<f64>> {
    let g = sim.omni_camera().pixel_to_ground(px)?;
    on_road_area(sim, &g).then_some(g)
}

/// The grid over the session's omni image.
pub fn grid_spec(sim: &Simulator, step_px: f64) -> GridSpec {
    let o = &sim.scenario().omni;
    GridSpec { omni_width: o.width, omni_height: o.height, grid_step_px: step_px }
}

/// Runs the grid calibration (module docs). Returns one sample per grid point (off-road points
/// and points whose marker was not found are invalid). `progress(done, total)` counts road points.
pub fn calibrate_grid(
    session: &mut SimPtzSession,
    params: &GridCalibParams,
    mut progress: impl FnMut(usize, usize),
) -> Result<(GridSpec, Vec<GridSample>, GridCalibReport), CalibError> {
    if !(params.step_px.is_finite() && params.step_px >= 4.0) {
        return Err(CalibError::Param { name: "step_px", reason: format!("{} must be ≥ 4", params.step_px) });
    }
    if !(params.tolerance_px > 0.0 && params.max_rounds >= 2) {
        return Err(CalibError::Param { name: "tolerance_px/max_rounds", reason: "need tolerance > 0 and ≥ 2 rounds".into() });
    }
    let spec = grid_spec(&session.sim, params.step_px);
    spec.validate().map_err(|reason| CalibError::Param { name: "step_px", reason })?;
    let (cols, rows) = (spec.cols(), spec.rows());
    let t0 = session.sim.time_s();
    let renders0 = session.renders;
    let road: Vec<bool> = (0..cols * rows).map(|k| road_ground_point(&session.sim, spec.point(k % cols, k / cols)).is_some()).collect();
    let road_points = road.iter().filter(|&&r| r).count();
    // The road points plus a margin ring of ground points around them, so that every cell holding
    // road pixels has four calibrated corners (plain bilinear, not the fallback rule).
    let m = params.margin_points as i64;
    let near_road = |k: usize| {
        let (i, j) = ((k % cols) as i64, (k / cols) as i64);
        (-m..=m).any(|di| (-m..=m).any(|dj| {
            let (ni, nj) = (i + di, j + dj);
            ni >= 0 && nj >= 0 && ni < cols as i64 && nj < rows as i64 && road[nj as usize * cols + ni as usize]
        }))
    };
    let ground: Vec<Option<Vector3<f64>>> = (0..cols * rows)
        .map(|k| if near_road(k) { session.sim.omni_camera().pixel_to_ground(spec.point(k % cols, k / cols)) } else { None })
        .collect();
    let calib_points = ground.iter().filter(|g| g.is_some()).count();
    let mut pose: Vec<Option<PtzPose>> = vec![None; cols * rows];
    let mut visited = vec![false; cols * rows];
    let centre = session.sim.omni_center();
    // Breadth-first from the road point nearest the omni centre; each point remembers the
    // neighbour it was reached from (its starting pose).
    let mut order: Vec<(usize, Option<usize>)> = Vec::with_capacity(calib_points);
    let mut remaining: Vec<usize> = (0..cols * rows).filter(|&k| ground[k].is_some()).collect();
    while !remaining.is_empty() {
        // New component: its point nearest the centre.
        remaining.sort_by(|&a, &b| {
            let d = |k: usize| spec.point(k % cols, k / cols).dist(centre);
            d(b).total_cmp(&d(a))
        });
        let Some(seed) = remaining.pop() else { break };
        if visited[seed] {
            continue;
        }
        visited[seed] = true;
        let mut queue = VecDeque::from([(seed, None)]);
        while let Some((k, from)) = queue.pop_front() {
            order.push((k, from));
            let (i, j) = ((k % cols) as i64, (k / cols) as i64);
            for (di, dj) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
                let (ni, nj) = (i + di, j + dj);
                if ni < 0 || nj < 0 || ni >= cols as i64 || nj >= rows as i64 {
                    continue;
                }
                let nk = nj as usize * cols + ni as usize;
                if ground[nk].is_some() && !visited[nk] {
                    visited[nk] = true;
                    queue.push_back((nk, Some(k)));
                }
            }
        }
        remaining.retain(|&k| !visited[k]);
    }
    let mut rounds_total = 0usize;
    let omni_pos = session.sim.omni_camera().position;
    for (done, &(k, from)) in order.iter().enumerate() {
        let Some(g) = ground[k] else { continue };
        let dist = ((g - omni_pos).norm()).max(0.1);
        let radius_m = (params.radius_per_m * dist).max(params.min_radius_m);
        session.sim.set_calibration_marker(Some(GroundMarker { x_m: g.x, y_m: g.y, radius_m }));
        // Start from the pose of the neighbour this point was reached from (or any calibrated
        // neighbour); the first point of a component is searched for.
        let start = from.and_then(|f| pose[f]).or_else(|| neighbour_pose(&pose, k, cols, rows));
        let (found, rounds) = centre_marker(session, params, start)?;
        rounds_total += rounds;
        pose[k] = found;
        progress(done + 1, order.len());
    }
    session.sim.set_calibration_marker(None);
    let samples: Vec<GridSample> = (0..cols * rows)
        .map(|k| {
            let p = spec.point(k % cols, k / cols);
            GridSample { u_px: p.x, v_px: p.y, pose: pose[k].map(|q| (q.pan_deg, q.tilt_deg)) }
        })
        .collect();
    let valid = pose.iter().filter(|p| p.is_some()).count();
    let report = GridCalibReport {
        grid_points: cols * rows,
        road_points,
        margin_points: calib_points - road_points,
        valid,
        invalid: calib_points - valid,
        mean_rounds: rounds_total as f64 / order.len().max(1) as f64,
        renders: session.renders - renders0,
        simulated_s: session.sim.time_s() - t0,
    };
    Ok((spec, samples, report))
}

fn neighbour_pose(pose: &[Option<PtzPose>], k: usize, cols: usize, rows: usize) -> Option<PtzPose> {
    let (i, j) = ((k % cols) as i64, (k / cols) as i64);
    (1..4i64).find_map(|r| {
        (-r..=r).flat_map(|di| (-r..=r).map(move |dj| (di, dj))).find_map(|(di, dj)| {
            let (ni, nj) = (i + di, j + dj);
            (ni >= 0 && nj >= 0 && ni < cols as i64 && nj < rows as i64).then(|| pose[nj as usize * cols + ni as usize]).flatten()
        })
    })
}

/// Looks at `pose` and returns the marker, if seen.
fn look(session: &mut SimPtzSession, pose: PtzPose) -> Result<(PtzPose, Option<MarkerBlob>), CalibError> {
    let st = session.goto(pose)?;
    let m = find_marker(session.render_ptz());
    Ok((st.pose, m))
}

/// Closed-loop centring of the current marker. Returns the settled pose that centres it (pan,
/// tilt as reported by the driver) and the rounds used, or `None` if it was never found or did
/// not converge.
fn centre_marker(session: &mut SimPtzSession, params: &GridCalibParams, start: Option<PtzPose>) -> Result<(Option<PtzPose>, usize), CalibError> {
    let (w, h) = (session.sim.scenario().ptz.width as usize, session.sim.scenario().ptz.height as usize);
    let hfov = session.sim.scenario().ptz.hfov_deg;
    let zoom_max = session.sim.scenario().ptz.zoom_max.min(session.driver_zoom_max());
    let mut rounds = 0;
    // Find it: from the neighbour's pose, then wider, then a sweep.
    let mut seen = None;
    let mut candidates: Vec<PtzPose> = Vec::new();
    if let Some(s) = start {
        candidates.push(s);
        if s.zoom > 1.0 {
            candidates.push(PtzPose { zoom: (s.zoom / 4.0).max(1.0), ..s });
            candidates.push(PtzPose { zoom: 1.0, ..s });
        }
    }
    // Not in view from there (or no neighbour yet): sweep the whole view sphere at 1x.
    for tilt in [-20.0, -45.0, -70.0, -5.0] {
        for k in 0..8 {
            candidates.push(PtzPose::new(-180.0 + 45.0 * k as f64, tilt, 1.0));
        }
    }
    for c in candidates {
        rounds += 1;
        let (at, m) = look(session, c)?;
        if let Some(m) = m {
            seen = Some((at, m));
            break;
        }
    }
    let Some((mut at, mut m)) = seen else { return Ok((None, rounds)) };
    while rounds < params.max_rounds + 3 {
        let off = m.centroid.dist(Point2::new(w as f64 / 2.0, h as f64 / 2.0));
        // Zoom so the marker is big enough to centre finely, but never wider than 40 % of the frame.
        let small = m.width_px.min(m.height_px);
        let big = m.width_px.max(m.height_px);
        let mut k = (params.min_extent_px / small).min(0.4 * w.min(h) as f64 / big);
        if m.touches_border {
            k = k.min(1.0);
        }
        let want_zoom = (at.zoom * k).clamp(1.0, zoom_max);
        let zoom_ok = (want_zoom / at.zoom - 1.0).abs() < 0.5 || (k > 1.0 && at.zoom >= zoom_max - 1e-9);
        if off < params.tolerance_px && zoom_ok && !m.touches_border {
            return Ok((Some(at), rounds));
        }
        let (pan, tilt) = pose_centring(at, m.centroid, w, h, hfov);
        let next = PtzPose::new(pan, tilt, if zoom_ok { at.zoom } else { want_zoom });
        rounds += 1;
        let (a, seen) = look(session, next)?;
        at = a;
        match seen {
            Some(s) => m = s,
            None => return Ok((None, rounds)),
        }
    }
    Ok((None, rounds))
}

impl SimPtzSession {
    fn driver_zoom_max(&self) -> f64 {
        use crate::driver::PtzDriver;
        self.driver.limits().zoom_max
    }
}

/// `lut check` result: pointing errors over random road points the LUT serves.
#[derive(Debug, Clone, Serialize)]
pub struct LutCheck {
    pub mean_error_deg: f64,
    pub p95_error_deg: f64,
    pub max_error_deg: f64,
    /// Share of the random road points (inside the omni image circle) the LUT serves.
    pub coverage: f64,
    pub points: usize,
    pub reachable: usize,
}

/// Unit pointing direction of a (pan, tilt) in the PTZ's head frame (pan 0 along +x).
fn direction(pan_deg: f64, tilt_deg: f64) -> Vector3<f64> {
    let (p, t) = (pan_deg.to_radians(), tilt_deg.to_radians());
    Vector3::new(t.cos() * p.cos(), -t.cos() * p.sin(), t.sin())
}

/// Scores a LUT against the simulated site's truth: `points` random omni pixels on the road
/// area (uniform over the image, kept when their ground point is on the road); the error of a
/// served pixel is the angle between the LUT's pointing direction and the true direction from the
/// PTZ to the ground point ([`crate::sim::camera::PtzRig::aim`]).
pub fn check_lut(lut: &Lut, sim: &Simulator, points: usize, seed: u64) -> Result<LutCheck, CalibError> {
    let o = &sim.scenario().omni;
    if lut.spec().omni_width != o.width || lut.spec().omni_height != o.height {
        return Err(CalibError::Param {
            name: "lut",
            reason: format!("LUT is for a {}x{} omni image, the scenario's is {}x{}", lut.spec().omni_width, lut.spec().omni_height, o.width, o.height),
        });
    }
    if points == 0 {
        return Err(CalibError::Param { name: "points", reason: "must be ≥ 1".into() });
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let rig = sim.ptz_rig();
    let mut errors = Vec::with_capacity(points);
    let mut n = 0usize;
    let mut tries = 0usize;
    while n < points && tries < points * 1000 {
        tries += 1;
        let px = Point2::new(rng.gen_range(0.0..o.width as f64), rng.gen_range(0.0..o.height as f64));
        let Some(g) = road_ground_point(sim, px) else { continue };
        n += 1;
        if let Lookup::Reachable { pan_deg, tilt_deg, .. } = lut.lookup(px) {
            let (tp, tt) = rig.aim(&g);
            let cos = direction(pan_deg, tilt_deg).dot(&direction(tp, tt)).clamp(-1.0, 1.0);
            errors.push(cos.acos().to_degrees());
        }
    }
    errors.sort_by(f64::total_cmp);
    let q = |f: f64| if errors.is_empty() { f64::NAN } else { errors[((errors.len() as f64 * f).ceil() as usize).clamp(1, errors.len()) - 1] };
    Ok(LutCheck {
        mean_error_deg: if errors.is_empty() { f64::NAN } else { errors.iter().sum::<f64>() / errors.len() as f64 },
        p95_error_deg: q(0.95),
        max_error_deg: errors.last().copied().unwrap_or(f64::NAN),
        coverage: errors.len() as f64 / n.max(1) as f64,
        points: n,
        reachable: errors.len(),
    })
}
