//! Where a classify job aims: so that the object *enters* the still view after the camera has
//! settled, instead of standing in it.
//!
//! MOG2 restarts on the first still frame after a move and takes that frame as background: an
//! object already in it is absorbed and later shows only its moving edges (blob fragments with
//! the wrong H/W). So the view is placed just downstream of where the object will be when the
//! camera settles: the object stands `margin` outside the view edge, upstream, and walks in.
//!
//! The prediction is made on the ground, in PTZ-centred coordinates scaled by the camera's
//! (unknown) height: a LUT direction (pan, tilt) below the horizon is the ground point
//! `cot(−tilt)·(cos pan, sin pan)`, and straight motion at constant speed stays straight at
//! constant speed whatever the scale. Neither omni pixels nor angles do: a straight road is a
//! curve in the fisheye image near the omni camera (a linear prediction there leaves the image
//! circle) and in pan/tilt over a second or more (a linear one points above the horizon).

use crate::geom::{angle_diff_deg, Point2};
use crate::mapping::lut::{Lookup, Lut};
use crate::omni::pipeline::OmniTrack;

/// Ground point (in camera heights) seen in a direction; `None` at or above the horizon.
pub fn ground_of(pan_deg: f64, tilt_deg: f64) -> Option<[f64; 2]> {
    if tilt_deg >= -0.5 {
        return None;
    }
    let r = 1.0 / (-tilt_deg).to_radians().tan();
    let p = pan_deg.to_radians();
    Some([r * p.cos(), r * p.sin()])
}

/// The direction (pan, tilt) of a ground point (the inverse of [`ground_of`]).
pub fn direction_of(q: [f64; 2]) -> (f64, f64) {
    let r = q[0].hypot(q[1]).max(1e-9);
    (q[1].atan2(q[0]).to_degrees(), -(1.0 / r).atan().to_degrees())
}

/// A track on the ground, in camera heights (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundTrack {
    pub pos: [f64; 2],
    /// Per second.
    pub vel: [f64; 2],
    /// Half the object's extent along its motion.
    pub half_extent: f64,
    /// The object's vertical extent as the PTZ sees it now, degrees (0: unknown): the tilt range
    /// of the LUT directions of its omni box's corners and edge middles. The LUT is calibrated
    /// on ground points, so a box corner at the object's top maps to the ground point behind the
    /// object on that ray — which the PTZ, mounted near the omni camera, sees in about the
    /// direction of the object's top.
    pub height_deg: f64,
}

impl GroundTrack {
    /// From an omni track: its centroid through the LUT onto the ground, the velocity from the
    /// ground points a fifth of a second before and after (central difference when both are
    /// reachable), the extent from its omni box along its motion. `None` when its centroid has
    /// no ground point.
    pub fn of(lut: &Lut, track: &OmniTrack, fps: f64) -> Option<Self> {
        let at = |s: f64, k: f64| match lut.lookup(Point2::new(track.centroid.x + track.velocity.x * k * s, track.centroid.y + track.velocity.y * k * s)) {
            Lookup::Reachable { pan_deg, tilt_deg, .. } => ground_of(pan_deg, tilt_deg),
            Lookup::Unreachable => None,
        };
        let k = (0.2 * fps).max(1.0);
        let q0 = at(0.0, k)?;
        let dt = k / fps;
        let rate = |a: [f64; 2], b: [f64; 2], t: f64| [(b[0] - a[0]) / t, (b[1] - a[1]) / t];
        let vel = match (at(-1.0, k), at(1.0, k)) {
            (Some(b), Some(f)) => rate(b, f, 2.0 * dt),
            (Some(b), None) => rate(b, q0, dt),
            (None, Some(f)) => rate(q0, f, dt),
            (None, None) => [0.0, 0.0],
        };
        // Ground units per omni pixel along the motion, times the box's half extent along it.
        let (v, b) = (track.velocity, track.bbox);
        let speed_px = v.x.hypot(v.y) * fps;
        let half_extent = if speed_px > 1e-9 {
            let (ux, uy) = (v.x * fps / speed_px, v.y * fps / speed_px);
            (ux.abs() * b.w + uy.abs() * b.h) / 2.0 * vel[0].hypot(vel[1]) / speed_px
        } else {
            0.0
        };
        let tilts: Option<Vec<f64>> = [(0.0, 0.0), (0.5, 0.0), (1.0, 0.0), (0.0, 0.5), (1.0, 0.5), (0.0, 1.0), (0.5, 1.0), (1.0, 1.0)]
            .iter()
            .map(|&(fx, fy)| match lut.lookup(Point2::new(b.x + fx * b.w, b.y + fy * b.h)) {
                Lookup::Reachable { tilt_deg, .. } => Some(tilt_deg),
                Lookup::Unreachable => None,
            })
            .collect();
        let height_deg = tilts.map_or(0.0, |t| t.iter().copied().fold(f64::MIN, f64::max) - t.iter().copied().fold(f64::MAX, f64::min));
        Some(Self { pos: q0, vel, half_extent, height_deg })
    }

    pub fn at(&self, t_s: f64) -> [f64; 2] {
        [self.pos[0] + self.vel[0] * t_s, self.pos[1] + self.vel[1] * t_s]
    }
}

/// Half the view's horizontal and vertical angles at `zoom`, degrees.
pub fn view_half_angles(hfov_1x_deg: f64, zoom: f64, w: f64, h: f64) -> (f64, f64) {
    let t = (hfov_1x_deg.to_radians() / 2.0).tan() / zoom.max(1e-9);
    (t.atan().to_degrees(), (t * h / w).atan().to_degrees())
}

/// The largest zoom at which a target `err_h_deg` right/left and `err_v_deg` above/below the
/// view's centre still lies within `share` of the half view on both axes, for a view whose half
/// angles at 1x are `half_1x_deg`; at least 1. A camera still slewing onto its target zooms no
/// further than that, so it arrives wide and the target is in view through the overshoot.
pub fn zoom_to_hold(err_h_deg: f64, err_v_deg: f64, half_1x_deg: (f64, f64), share: f64) -> f64 {
    let cap = |err: f64, half: f64| {
        let e = (err.abs() / share).min(89.0);
        if e < 1e-6 {
            f64::INFINITY
        } else {
            half.to_radians().tan() / e.to_radians().tan()
        }
    };
    cap(err_h_deg, half_1x_deg.0).min(cap(err_v_deg, half_1x_deg.1)).max(1.0)
}

/// The zoom at which an object `height_deg` tall fills `fill` of the frame height, for a view
/// `half_v_1x_deg` high (half angle) at 1x; infinite for an object of unknown (0) height.
pub fn zoom_to_fill(height_deg: f64, fill: f64, half_v_1x_deg: f64) -> f64 {
    if height_deg <= 0.0 {
        return f64::INFINITY;
    }
    half_v_1x_deg.to_radians().tan() / (height_deg / 2.0 / fill).to_radians().tan().max(1e-9)
}

/// The view centre (pan, tilt) for a classify job, and the predicted seconds until the camera
/// has settled there (module docs). `margin_s`: how far (in seconds of the object's motion) the
/// object should still be outside the view edge at that moment, for errors in the move time.
/// `move_time(pan, tilt)` is the command-to-settle time for a move to that pose. A still object
/// is centred. `None` when the object would be at or above the horizon by then.
///
/// With `on_path`, the centre found by stepping ahead of the object in pan/tilt angles is then
/// moved onto the object's own predicted ground path, so the object crosses the view through
/// the middle: a straight path is curved in those angles, and for pedestrians passing close to
/// the camera the step can leave the view well above their path (they cross along the bottom
/// edge, cut off). Measured in `PtzLoopConfig::classify_aim_on_path`.
pub fn entry_aim(
    t: &GroundTrack,
    half_view: (f64, f64),
    margin_s: f64,
    on_path: bool,
    mut move_time: impl FnMut(f64, f64) -> f64,
) -> Option<(f64, f64, f64)> {
    let (mut pan, mut tilt) = direction_of(t.pos);
    let speed = t.vel[0].hypot(t.vel[1]);
    if speed < 1e-9 {
        return Some((pan, tilt, move_time(pan, tilt)));
    }
    let unit = [t.vel[0] / speed, t.vel[1] / speed];
    let mut settle = 0.0;
    // A fixed-point iteration: it contracts by (object's angular speed) / (camera's speed).
    for _ in 0..40 {
        settle = move_time(pan, tilt).max(0.0);
        let q = t.at(settle);
        let (p0, t0) = direction_of(q);
        let cos_t = t0.to_radians().cos().max(1e-3);
        // Image-angle motion there (pan scaled by cos tilt), from 0.1 s ahead.
        let (p1, t1) = direction_of(t.at(settle + 0.1));
        let (wx, wy) = (angle_diff_deg(p1, p0) * cos_t / 0.1, (t1 - t0) / 0.1);
        let w = wx.hypot(wy);
        if w < 1e-9 {
            break;
        }
        let (ux, uy) = (wx / w, wy / w);
        let edge = (half_view.0 / ux.abs().max(1e-9)).min(half_view.1 / uy.abs().max(1e-9));
        let e = t.half_extent;
        let (pa, ta) = direction_of([q[0] - unit[0] * e, q[1] - unit[1] * e]);
        let (pb, tb) = direction_of([q[0] + unit[0] * e, q[1] + unit[1] * e]);
        let half_ext_deg = (angle_diff_deg(pb, pa) * cos_t).hypot(tb - ta) / 2.0;
        let ahead = edge + half_ext_deg + w * margin_s;
        let (p, q2) = (p0 + ahead * ux / cos_t, t0 + ahead * uy);
        let moved = angle_diff_deg(p, pan).abs().max((q2 - tilt).abs());
        (pan, tilt) = (crate::geom::wrap_deg(p), q2);
        if moved < 0.01 {
            break;
        }
    }
    if !on_path {
        return (tilt < 0.0).then_some((pan, tilt, settle));
    }
    // Onto the path: the point of the object's predicted ground path nearest (in view angle) to
    // the view centre found above, searched over the next `PATH_SEARCH_S`.
    let c = unit_of(pan, tilt);
    let cos_to = |s: f64| {
        let (p, q) = direction_of(t.at(s));
        let u = unit_of(p, q);
        u[0] * c[0] + u[1] * c[1] + u[2] * c[2]
    };
    let (mut best, mut best_cos) = (settle, cos_to(settle));
    let step = 0.02;
    for k in 1..=(PATH_SEARCH_S / step) as usize {
        let s = settle + k as f64 * step;
        let v = cos_to(s);
        if v > best_cos {
            (best, best_cos) = (s, v);
        }
    }
    // Refine by golden-section search in the bracketing steps.
    let (mut lo, mut hi) = ((best - step).max(settle), best + step);
    for _ in 0..30 {
        let (m1, m2) = (hi - 0.618 * (hi - lo), lo + 0.618 * (hi - lo));
        if cos_to(m1) > cos_to(m2) {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    let centre_s = 0.5 * (lo + hi);
    let (p, q) = direction_of(t.at(centre_s));
    let (pan, tilt) = (crate::geom::wrap_deg(p), q);
    (tilt < 0.0).then_some((pan, tilt, move_time(pan, tilt).max(0.0)))
}

/// How far ahead a classify view's centre may lie on the object's path, seconds.
const PATH_SEARCH_S: f64 = 10.0;

/// Unit vector of a direction in the frame of [`ground_of`] (z up).
fn unit_of(pan_deg: f64, tilt_deg: f64) -> [f64; 3] {
    let (p, t) = (pan_deg.to_radians(), tilt_deg.to_radians());
    [t.cos() * p.cos(), t.cos() * p.sin(), t.sin()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn view_half_angles_shrink_with_zoom() {
        let (h1, v1) = view_half_angles(55.0, 1.0, 1024.0, 768.0);
        assert!((h1 - 27.5).abs() < 1e-9 && v1 < h1 && v1 > 20.0, "{h1} {v1}");
        let (h2, _) = view_half_angles(55.0, 2.0, 1024.0, 768.0);
        assert!(h2 < h1 / 1.8 && h2 > h1 / 2.2);
    }

    #[test]
    fn ground_and_direction_are_inverse() {
        for (pan, tilt) in [(0.0, -20.0), (-75.0, -3.0), (130.0, -60.0)] {
            let q = ground_of(pan, tilt).unwrap();
            let (p, t) = direction_of(q);
            assert!((p - pan).abs() < 1e-9 && (t - tilt).abs() < 1e-9, "{pan} {tilt} → {p} {t}");
        }
        assert!(ground_of(10.0, 0.0).is_none());
    }

    /// Where the object is, in image angles from the view centre, at time `t`.
    fn offset(track: &GroundTrack, t: f64, pan: f64, tilt: f64) -> (f64, f64) {
        let (p, q) = direction_of(track.at(t));
        (angle_diff_deg(p, pan) * q.to_radians().cos(), q - tilt)
    }

    #[test]
    fn entry_aim_puts_the_object_just_outside_the_settled_view() {
        // Crossing in front of the camera 3 heights away, moving +y at 1 height/s; the camera
        // settles 0.5 s after any command.
        let track = GroundTrack { pos: [3.0, -1.5], vel: [0.0, 1.0], half_extent: 0.2, height_deg: 0.0 };
        let half = (8.0, 6.0);
        let (pan, tilt, settle) = entry_aim(&track, half, 0.1, true, |_, _| 0.5).unwrap();
        assert!((settle - 0.5).abs() < 1e-12);
        // At settle the object is outside the view, upstream (negative x offset), by at least its
        // half extent; soon after it is inside, near the horizontal middle.
        let (ox, oy) = offset(&track, settle, pan, tilt);
        assert!(ox < -half.0 - 1.0 && ox > -half.0 - 8.0 && oy.abs() < half.1, "{ox} {oy}");
        let (ox, oy) = offset(&track, settle + 0.6, pan, tilt);
        assert!(ox.abs() < half.0 && oy.abs() < half.1, "{ox} {oy}");
        // A faster object needs the view farther ahead.
        let fast = GroundTrack { vel: [0.0, 2.0], ..track };
        let (pan2, _, _) = entry_aim(&fast, half, 0.1, true, |_, _| 0.5).unwrap();
        assert!(pan2 > pan + 5.0, "{pan} {pan2}");
    }

    /// Where ground point `q` appears in a still view centred on ground point `centre` (no roll), as
        /// tangent-plane offsets (right, up) from the view centre: the pixel offset divided by the focal
        /// length. `None` behind the camera. Both points are in camera heights ([`ground_of`]).
    fn view_offset(centre: [f64; 2], q: [f64; 2]) -> Option<(f64, f64)> {
        let f = [centre[0], centre[1], -1.0];
        let d = [q[0], q[1], -1.0];
        let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        let norm = |a: [f64; 3]| {
            let n = dot(a, a).sqrt().max(1e-12);
            [a[0] / n, a[1] / n, a[2] / n]
        };
        let f = norm(f);
        // Horizontal right vector (f x up) and the view's up vector (right x f).
        let right = norm([f[1], -f[0], 0.0]);
        let up = [right[1] * f[2] - right[2] * f[1], right[2] * f[0] - right[0] * f[2], right[0] * f[1] - right[1] * f[0]];
        let z = dot(d, f);
        (z > 1e-9).then(|| (dot(d, right) / z, dot(d, up) / z))
    }

    /// Normalised view position (1 = edge) of the object at `t` in the view centred on (pan, tilt).
    fn in_view(track: &GroundTrack, t: f64, pan: f64, tilt: f64, half: (f64, f64)) -> (f64, f64) {
        let (x, y) = view_offset(ground_of(pan, tilt).unwrap(), track.at(t)).unwrap();
        (x / half.0.to_radians().tan(), y / half.1.to_radians().tan())
    }

    #[test]
    fn a_near_object_crosses_the_settled_view_through_its_middle() {
        // A pedestrian passing 1.3 camera heights away, across the view, at zoom 1 (55° x 42°).
        let half = view_half_angles(55.0, 1.0, 1024.0, 768.0);
        let track = GroundTrack { pos: [1.0, -0.8], vel: [0.0, 0.35], half_extent: 0.05, height_deg: 0.0 };
        let (pan, tilt, settle) = entry_aim(&track, half, 0.2, true, |_, _| 0.6).unwrap();
        // Outside at settle; then it crosses: where it passes the view's vertical middle line it
        // is near the horizontal middle, not along the bottom edge.
        let (x0, _) = in_view(&track, settle, pan, tilt, half);
        assert!(x0.abs() > 1.0, "{x0}");
        let mut crossing = None;
        for k in 0..2000 {
            let t = settle + k as f64 * 0.01;
            let (x, y) = in_view(&track, t, pan, tilt, half);
            if x.signum() != x0.signum() {
                crossing = Some(y);
                break;
            }
        }
        let y = crossing.expect("the object crosses the view");
        assert!(y.abs() < 0.05, "crosses at {y} of the half height");
    }

    #[test]
    fn zoom_to_hold_keeps_the_target_inside_the_share_of_the_view() {
        let half = view_half_angles(55.0, 1.0, 1024.0, 768.0);
        // 2° off in pan, inside the middle 0.35 of the half view: the half view at that zoom is
        // 2 / 0.35 = 5.71°.
        let z = zoom_to_hold(2.0, 0.0, half, 0.35);
        let (h, _) = view_half_angles(55.0, z, 1024.0, 768.0);
        assert!((h - 2.0 / 0.35).abs() < 1e-9, "{h}");
        // The tighter axis decides; far off, 1x; centred, no cap.
        assert!(zoom_to_hold(2.0, 2.0, half, 0.35) < z);
        assert_eq!(zoom_to_hold(40.0, 0.0, half, 0.35), 1.0);
        assert_eq!(zoom_to_hold(0.0, 0.0, half, 0.35), f64::INFINITY);
    }

    #[test]
    fn zoom_to_fill_gives_the_view_the_object_fills_to_the_share() {
        let (_, half_v) = view_half_angles(55.0, 1.0, 1024.0, 768.0);
        for (height, fill) in [(15.0, 0.5), (3.0, 0.35), (8.0, 0.7)] {
            let z = zoom_to_fill(height, fill, half_v);
            let (_, hv) = view_half_angles(55.0, z, 1024.0, 768.0);
            assert!((height / (2.0 * hv) - fill).abs() < 1e-9, "{height} {fill}: {z}");
        }
        assert!(zoom_to_fill(40.0, 0.5, half_v) < 1.0, "taller than the frame at 1x");
        assert_eq!(zoom_to_fill(0.0, 0.5, half_v), f64::INFINITY);
    }

    #[test]
    fn view_offset_agrees_with_the_pixel_projection() {
        let pose = crate::driver::PtzPose::new(0.0, -30.0, 1.0);
        let c = ground_of(0.0, -30.0).unwrap();
        let q = ground_of(-10.0, -38.0).unwrap();
        let (x, y) = view_offset(c, q).unwrap();
        let f = 512.0 / (27.5f64).to_radians().tan();
        // `ground_of` mirrors pan relative to the PTZ's pixel frame; only the magnitudes and the
        // sign of the vertical offset are compared.
        let (pan, tilt) = direction_of(q);
        let px = crate::ptz::pipeline::pixel_of_direction(pose, pan, tilt, 1024.0, 768.0, 55.0).unwrap();
        assert!(((px.x - 512.0).abs() - f * x.abs()).abs() < 1e-6, "{px:?} {x}");
        assert!(((px.y - 384.0) + f * y).abs() < 1e-6, "{px:?} {y}");
    }

    #[test]
    fn entry_aim_iterates_a_distance_dependent_move_time() {
        let track = GroundTrack { pos: [2.0, 1.0], vel: [0.0, -1.5], half_extent: 0.1, height_deg: 0.0 };
        let (p0, t0) = direction_of(track.pos);
        let mt = |p: f64, t: f64| 0.2 + angle_diff_deg(p, p0).abs().max((t - t0).abs()) / 60.0;
        let (pan, tilt, settle) = entry_aim(&track, (10.0, 7.5), 0.0, true, mt).unwrap();
        assert!((settle - mt(pan, tilt)).abs() < 1e-3, "{pan} {settle}");
        let (ox, _) = offset(&track, settle, pan, tilt);
        assert!(ox > 10.0, "moving towards −pan, so the object stands beyond the +x edge: {ox}");
        // A still object is centred.
        let still = GroundTrack { vel: [0.0, 0.0], ..track };
        let (pan, tilt, _) = entry_aim(&still, (10.0, 7.5), 0.5, true, mt).unwrap();
        assert!((pan - p0).abs() < 1e-12 && (tilt - t0).abs() < 1e-12);
    }
}
