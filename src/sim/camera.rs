//! Camera models: the equidistant fisheye (omni) and the pan-tilt-zoom pinhole (PTZ).
//!
//! Pixel convention (crate root): pixel (i, j) covers [i, i+1) x [j, j+1); projections return
//! continuous pixel coordinates in that frame.

use crate::driver::PtzPose;
use crate::geom::Point2;
use nalgebra::{Matrix3, Vector3};

/// Unit vector of a ground-plane azimuth (from +x, clockwise seen from above).
pub fn azimuth_dir(az_deg: f64) -> Vector3<f64> {
    let a = az_deg.to_radians();
    Vector3::new(a.cos(), -a.sin(), 0.0)
}

/// Equidistant fisheye with the optical axis pointing straight down: a ray at incidence θ from the
/// axis lands at radius r = f·θ from the centre. With `rotation_deg` = 0, image +x is world +x and
/// image down (+y) is world −y.
#[derive(Debug, Clone, PartialEq)]
pub struct FisheyeCamera {
    pub width: usize,
    pub height: usize,
    /// Pixels per radian of incidence.
    pub focal_px: f64,
    pub center: Point2,
    pub position: Vector3<f64>,
    pub rotation_deg: f64,
    /// Rays beyond this incidence are not imaged.
    pub max_theta_deg: f64,
    cos_r: f64,
    sin_r: f64,
}

impl FisheyeCamera {
    pub fn new(
        width: usize,
        height: usize,
        focal_px: f64,
        center: Point2,
        position: Vector3<f64>,
        rotation_deg: f64,
        max_theta_deg: f64,
    ) -> Self {
        let r = rotation_deg.to_radians();
        Self {
            width,
            height,
            focal_px,
            center,
            position,
            rotation_deg,
            max_theta_deg,
            cos_r: r.cos(),
            sin_r: r.sin(),
        }
    }

    /// Radius of the image circle in pixels.
    pub fn circle_radius_px(&self) -> f64 {
        self.focal_px * self.max_theta_deg.to_radians()
    }

    /// Pixel of a world point; `None` if beyond the image circle or at the lens itself.
    pub fn project(&self, p: &Vector3<f64>) -> Option<Point2> {
        let d = p - self.position;
        let (pt, theta) = self.project_dir(&d)?;
        if theta > self.max_theta_deg.to_radians() {
            return None;
        }
        Some(pt)
    }

    /// Projection of a direction without the image-circle limit (the renderer uses it so
    /// triangles straddling the circle stay whole), with its incidence angle in radians.
    pub fn project_dir(&self, d: &Vector3<f64>) -> Option<(Point2, f64)> {
        let rho = (d.x * d.x + d.y * d.y).sqrt();
        let norm = (rho * rho + d.z * d.z).sqrt();
        if norm < 1e-12 {
            return None;
        }
        let theta = rho.atan2(-d.z);
        // Image-plane unit direction before rotation: +x → +u, −y → +v.
        let (ux, uy) = if rho < 1e-12 { (0.0, 0.0) } else { (d.x / rho, -d.y / rho) };
        let (rx, ry) = (ux * self.cos_r - uy * self.sin_r, ux * self.sin_r + uy * self.cos_r);
        let r = self.focal_px * theta;
        Some((Point2::new(self.center.x + r * rx, self.center.y + r * ry), theta))
    }

    /// Unit ray (world frame) through a pixel position; `None` outside the image circle.
    pub fn unproject(&self, px: Point2) -> Option<Vector3<f64>> {
        let (du, dv) = (px.x - self.center.x, px.y - self.center.y);
        let r = (du * du + dv * dv).sqrt();
        let theta = r / self.focal_px;
        if theta > self.max_theta_deg.to_radians() + 1e-9 {
            return None;
        }
        let (ux, uy) = if r < 1e-12 { (0.0, 0.0) } else { (du / r, dv / r) };
        // Undo the rotation, then image (u, v) → world (x, −y).
        let (ix, iy) = (ux * self.cos_r + uy * self.sin_r, -ux * self.sin_r + uy * self.cos_r);
        let s = theta.sin();
        Some(Vector3::new(s * ix, -s * iy, -theta.cos()))
    }

    /// Where a ray through the pixel meets the ground plane z = 0.
    pub fn pixel_to_ground(&self, px: Point2) -> Option<Vector3<f64>> {
        let d = self.unproject(px)?;
        if d.z >= -1e-9 {
            return None;
        }
        let t = -self.position.z / d.z;
        Some(self.position + d * t)
    }
}

/// The PTZ mount: everything fixed about the camera; a [`PinholeCamera`] is this at a pose.
#[derive(Debug, Clone, PartialEq)]
pub struct PtzRig {
    pub position: Vector3<f64>,
    /// World azimuth (from +x, clockwise from above) of pan 0.
    pub pan_zero_azimuth_deg: f64,
    /// Horizontal field of view at zoom 1.
    pub hfov_deg: f64,
    pub width: usize,
    pub height: usize,
    pub zoom_min: f64,
    pub zoom_max: f64,
}

impl PtzRig {
    /// Focal length in pixels at zoom 1.
    pub fn focal_1x_px(&self) -> f64 {
        (self.width as f64 / 2.0) / (self.hfov_deg.to_radians() / 2.0).tan()
    }

    /// The camera at a pose (zoom is clamped to the rig's range).
    pub fn camera(&self, pose: PtzPose) -> PinholeCamera {
        let zoom = pose.zoom.clamp(self.zoom_min, self.zoom_max);
        let az = (self.pan_zero_azimuth_deg + pose.pan_deg).to_radians();
        let t = pose.tilt_deg.to_radians();
        let forward = Vector3::new(t.cos() * az.cos(), -t.cos() * az.sin(), t.sin());
        // Right is the azimuth 90° clockwise of the view direction, horizontal (no roll).
        let right = Vector3::new(-az.sin(), -az.cos(), 0.0);
        let down = forward.cross(&right);
        let rot = Matrix3::from_rows(&[right.transpose(), down.transpose(), forward.transpose()]);
        PinholeCamera {
            width: self.width,
            height: self.height,
            focal_px: self.focal_1x_px() * zoom,
            center: Point2::new(self.width as f64 / 2.0, self.height as f64 / 2.0),
            position: self.position,
            rot,
            pose: PtzPose { zoom, ..pose },
        }
    }

    /// Pan and tilt (degrees) that put a world point at the image centre. Pan is in
    /// (−180, 180] relative to pan 0.
    pub fn aim(&self, target: &Vector3<f64>) -> (f64, f64) {
        let d = target - self.position;
        let az = (-d.y).atan2(d.x).to_degrees();
        let pan = crate::geom::wrap_deg(az - self.pan_zero_azimuth_deg);
        let tilt = d.z.atan2((d.x * d.x + d.y * d.y).sqrt()).to_degrees();
        (pan, tilt)
    }
}

/// A pinhole camera (the PTZ at one pose). Camera frame: x right, y down, z forward.
#[derive(Debug, Clone, PartialEq)]
pub struct PinholeCamera {
    pub width: usize,
    pub height: usize,
    pub focal_px: f64,
    pub center: Point2,
    pub position: Vector3<f64>,
    /// World → camera rotation (rows: right, down, forward).
    pub rot: Matrix3<f64>,
    pub pose: PtzPose,
}

impl PinholeCamera {
    /// World point → camera frame.
    #[inline]
    pub fn to_camera(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rot * (p - self.position)
    }

    /// Pixel of a world point in front of the camera (z > 1 mm); it may lie outside the image —
    /// check with [`PinholeCamera::in_image`].
    pub fn project(&self, p: &Vector3<f64>) -> Option<Point2> {
        let c = self.to_camera(p);
        if c.z <= 1e-3 {
            return None;
        }
        Some(self.project_camera(&c))
    }

    #[inline]
    pub(crate) fn project_camera(&self, c: &Vector3<f64>) -> Point2 {
        Point2::new(
            self.center.x + self.focal_px * c.x / c.z,
            self.center.y + self.focal_px * c.y / c.z,
        )
    }

    /// True if the pixel position lies inside the image.
    pub fn in_image(&self, p: Point2) -> bool {
        p.x >= 0.0 && p.y >= 0.0 && p.x < self.width as f64 && p.y < self.height as f64
    }

    /// Unit ray (world frame) through a pixel position.
    pub fn unproject(&self, px: Point2) -> Vector3<f64> {
        let c = Vector3::new(
            (px.x - self.center.x) / self.focal_px,
            (px.y - self.center.y) / self.focal_px,
            1.0,
        );
        (self.rot.transpose() * c).normalize()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn fisheye() -> FisheyeCamera {
        let f = 240.0 / FRAC_PI_2;
        FisheyeCamera::new(528, 480, f, Point2::new(264.0, 240.0), Vector3::new(0.0, 13.0, 5.0), 0.0, 85.0)
    }

    #[test]
    fn fisheye_known_points() {
        let c = fisheye();
        let p = c.project(&Vector3::new(0.0, 13.0, 0.0)).unwrap();
        assert!(p.dist(Point2::new(264.0, 240.0)) < 1e-9);
        // 45° incidence towards −y (the road) lands straight below the centre at f·π/4.
        let p = c.project(&Vector3::new(0.0, 8.0, 0.0)).unwrap();
        assert!((p.x - 264.0).abs() < 1e-9 && (p.y - 360.0).abs() < 1e-9, "{p:?}");
        // 90° incidence (beyond the circle) gives r = f·π/2 = 240 without the limit.
        let (p, th) = c.project_dir(&Vector3::new(1.0, 0.0, 0.0)).unwrap();
        assert!((th - FRAC_PI_2).abs() < 1e-12 && (p.x - 504.0).abs() < 1e-9);
        assert!(c.project(&Vector3::new(100.0, 13.0, 4.9)).is_none());
    }

    #[test]
    fn fisheye_round_trip() {
        let mut c = fisheye();
        for rot in [0.0, 33.0] {
            c = FisheyeCamera::new(528, 480, c.focal_px, c.center, c.position, rot, 85.0);
            for &(x, y) in &[(60.0, 200.0), (300.5, 400.25), (264.0, 100.0), (100.0, 300.0)] {
                let px = Point2::new(x, y);
                let g = c.pixel_to_ground(px).unwrap();
                let back = c.project(&g).unwrap();
                assert!(back.dist(px) < 0.01, "{px:?} -> {back:?}");
            }
        }
    }

    fn rig() -> PtzRig {
        PtzRig {
            position: Vector3::new(1.5, 13.0, 4.5),
            pan_zero_azimuth_deg: 90.0,
            hfov_deg: 55.0,
            width: 1024,
            height: 768,
            zoom_min: 1.0,
            zoom_max: 24.0,
        }
    }

    #[test]
    fn pinhole_centre_and_axes() {
        let r = rig();
        // Pan 0, tilt 0: looking along −y; a point straight ahead is the image centre.
        let c = r.camera(PtzPose { pan_deg: 0.0, tilt_deg: 0.0, zoom: 1.0 });
        let p = c.project(&Vector3::new(1.5, 0.0, 4.5)).unwrap();
        assert!(p.dist(Point2::new(512.0, 384.0)) < 1e-9);
        // A point to the world −x is on the image right (facing −y, right hand is −x).
        let p = c.project(&Vector3::new(0.5, 0.0, 4.5)).unwrap();
        assert!(p.x > 512.0);
        // Pan −90 looks along +x.
        let c = r.camera(PtzPose { pan_deg: -90.0, tilt_deg: 0.0, zoom: 2.0 });
        let p = c.project(&Vector3::new(20.0, 13.0, 4.5)).unwrap();
        assert!(p.dist(Point2::new(512.0, 384.0)) < 1e-9);
        // A point 1 m up at 10 m distance is f·0.1 above the centre.
        let p = c.project(&Vector3::new(11.5, 13.0, 5.5)).unwrap();
        assert!((p.y - (384.0 - 0.1 * r.focal_1x_px() * 2.0)).abs() < 1e-9);
    }

    #[test]
    fn pinhole_aim_and_round_trip() {
        let r = rig();
        let target = Vector3::new(-7.0, -3.0, 0.8);
        let (pan, tilt) = r.aim(&target);
        let c = r.camera(PtzPose { pan_deg: pan, tilt_deg: tilt, zoom: 7.0 });
        let p = c.project(&target).unwrap();
        assert!(p.dist(c.center) < 1e-6, "{p:?}");
        for &(x, y) in &[(0.0, 0.0), (1000.0, 700.0), (512.3, 12.7)] {
            let px = Point2::new(x, y);
            let ray = c.unproject(px);
            let back = c.project(&(c.position + ray * 17.0)).unwrap();
            assert!(back.dist(px) < 0.01);
        }
    }
}
