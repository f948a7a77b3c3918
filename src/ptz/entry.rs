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
        Some(Self { pos: q0, vel, half_extent })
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

/// The view centre (pan, tilt) for a classify job, and the predicted seconds until the camera
/// has settled there (module docs). `margin_s`: how far (in seconds of the object's motion) the
/// object should still be outside the view edge at that moment, for errors in the move time.
/// `move_time(pan, tilt)` is the command-to-settle time for a move to that pose. A still object
/// is centred. `None` when the object would be at or above the horizon by then.
pub fn entry_aim(t: &GroundTrack, half_view: (f64, f64), margin_s: f64, mut move_time: impl FnMut(f64, f64) -> f64) -> Option<(f64, f64, f64)> {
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
    (tilt < 0.0).then_some((pan, tilt, settle))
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
        let track = GroundTrack { pos: [3.0, -1.5], vel: [0.0, 1.0], half_extent: 0.2 };
        let half = (8.0, 6.0);
        let (pan, tilt, settle) = entry_aim(&track, half, 0.1, |_, _| 0.5).unwrap();
        assert!((settle - 0.5).abs() < 1e-12);
        // At settle the object is outside the view, upstream (negative x offset), by at least its
        // half extent; soon after it is inside, near the horizontal middle.
        let (ox, oy) = offset(&track, settle, pan, tilt);
        assert!(ox < -half.0 - 1.0 && ox > -half.0 - 8.0 && oy.abs() < half.1, "{ox} {oy}");
        let (ox, oy) = offset(&track, settle + 0.6, pan, tilt);
        assert!(ox.abs() < half.0 && oy.abs() < half.1, "{ox} {oy}");
        // A faster object needs the view farther ahead.
        let fast = GroundTrack { vel: [0.0, 2.0], ..track };
        let (pan2, _, _) = entry_aim(&fast, half, 0.1, |_, _| 0.5).unwrap();
        assert!(pan2 > pan + 5.0, "{pan} {pan2}");
    }

    #[test]
    fn entry_aim_iterates_a_distance_dependent_move_time() {
        let track = GroundTrack { pos: [2.0, 1.0], vel: [0.0, -1.5], half_extent: 0.1 };
        let (p0, t0) = direction_of(track.pos);
        let mt = |p: f64, t: f64| 0.2 + angle_diff_deg(p, p0).abs().max((t - t0).abs()) / 60.0;
        let (pan, tilt, settle) = entry_aim(&track, (10.0, 7.5), 0.0, mt).unwrap();
        assert!((settle - mt(pan, tilt)).abs() < 1e-3, "{pan} {settle}");
        let (ox, _) = offset(&track, settle, pan, tilt);
        assert!(ox > 10.0, "moving towards −pan, so the object stands beyond the +x edge: {ox}");
        // A still object is centred.
        let still = GroundTrack { vel: [0.0, 0.0], ..track };
        let (pan, tilt, _) = entry_aim(&still, (10.0, 7.5), 0.5, mt).unwrap();
        assert!((pan - p0).abs() < 1e-12 && (tilt - t0).abs() < 1e-12);
    }
}
