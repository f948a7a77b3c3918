//! The simulated road site seen by both cameras (DESIGN §5).
//!
//! One [`world::World`] (ground, road, markings, building, lamp posts) and the road users of
//! [`traffic::Traffic`] are rendered by the fisheye omni camera and the PTZ pinhole from the same
//! 3D geometry ([`raster`]); [`imaging`] adds illumination drift, sensor noise and PTZ motion
//! blur; [`truth`] is what really happened. Everything random comes from the scenario seed, and
//! every frame's noise from (seed, camera, frame), so the same scenario and seed give the same
//! frames bit for bit. Scenario keys: `src/sim/README.md`.

pub mod camera;
pub mod imaging;
pub mod objects;
pub mod raster;
pub mod render;
pub mod scenario;
pub mod traffic;
pub mod truth;
pub mod world;

use crate::driver::sim::{DynamicsError, PtzMechanics};
use crate::driver::PtzPose;
use crate::geom::{angle_diff_deg, azimuth_deg, Point2};
use crate::image::BgrImage;
use camera::{FisheyeCamera, PinholeCamera, PtzRig};
use imaging::{CameraId, Sensor};
use nalgebra::{Matrix3, Vector3};
use objects::Posed;
use raster::{Layer, ObjStats};
use scenario::{Scenario, ScenarioError};
use std::path::PathBuf;
use traffic::Traffic;
use truth::{bounds_rect, FrameTruth, ObjectTruth};
use world::World;

pub use render::{contact_sheet, render_to_dir, RenderOptions, RenderSummary};

/// Why the simulator could not start or write its outputs.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The scenario is unreadable or invalid (names the file and key).
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The PTZ dynamics of the scenario are invalid.
    #[error("scenario ptz.dynamics: {0}")]
    Dynamics(#[from] DynamicsError),
    /// A file or folder could not be created, read or written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Writing a video or image failed.
    #[error(transparent)]
    Video(#[from] crate::video::VideoError),
    /// A line of a PTZ path file is malformed.
    #[error("PTZ path {path}, line {line}: {message}")]
    PtzPath { path: PathBuf, line: usize, message: String },
    /// Ground truth could not be serialised.
    #[error("ground truth of frame {frame}: {source}")]
    Json {
        frame: u64,
        #[source]
        source: serde_json::Error,
    },
    /// The contact sheet needs an object of a class the run never showed well.
    #[error("contact sheet: no well-visible {class} within {searched_s} s of simulated time")]
    NoSubject { class: crate::class::ObjectClass, searched_s: f64 },
}

/// The simulated site: world, traffic, both cameras and their last renders.
pub struct Simulator {
    scenario: Scenario,
    world: World,
    traffic: Traffic,
    posed: Vec<Posed>,
    omni: FisheyeCamera,
    rig: PtzRig,
    omni_layer: Layer,
    ptz_layer: Layer,
    /// Pose (and ray block size) the PTZ background was traced for.
    ptz_bg_pose: Option<(PtzPose, usize)>,
    /// Outputs of the motion-blur passes.
    ptz_blur: [Vec<u8>; 2],
    /// Scratch of the half-resolution blur.
    ptz_blur_half: [Vec<u8>; 2],
    sensor: Sensor,
    frame: u64,
    omni_stats: Option<(u64, Vec<ObjStats>)>,
    ptz_stats: Option<(u64, Vec<ObjStats>)>,
    ptz_pose: Option<(u64, PtzPose)>,
    road_normal_deg: f64,
}

/// Pose a fraction `s` of the way from `a` to `b` (pan the short way, zoom log-linear).
pub fn interpolate_pose(a: PtzPose, b: PtzPose, s: f64) -> PtzPose {
    PtzPose {
        pan_deg: crate::geom::wrap_deg(a.pan_deg + s * angle_diff_deg(b.pan_deg, a.pan_deg)),
        tilt_deg: a.tilt_deg + s * (b.tilt_deg - a.tilt_deg),
        zoom: (a.zoom.ln() + s * (b.zoom.ln() - a.zoom.ln())).exp(),
    }
}

fn intrinsics(c: &PinholeCamera) -> Matrix3<f64> {
    Matrix3::new(c.focal_px, 0.0, c.center.x, 0.0, c.focal_px, c.center.y, 0.0, 0.0, 1.0)
}

/// Homography taking pixels of camera `from` to pixels of camera `to` (same optical centre).
fn rotation_homography(to: &PinholeCamera, from: &PinholeCamera) -> Option<Matrix3<f64>> {
    Some(intrinsics(to) * to.rot * from.rot.transpose() * intrinsics(from).try_inverse()?)
}

impl Simulator {
    /// Builds the world, warms the traffic up so the site is busy at t = 0, and ray-traces the
    /// omni background.
    pub fn new(scenario: Scenario) -> Result<Self, SimError> {
        scenario.validate()?;
        let s = &scenario;
        let world = World::new(s);
        let o = &s.omni;
        let mount = Vector3::new(o.x_m, s.road.half_width_m() + o.setback_m, o.height_m);
        let center = o.center_px.map_or(Point2::new(o.width as f64 / 2.0, o.height as f64 / 2.0), |c| Point2::new(c[0], c[1]));
        let omni = FisheyeCamera::new(
            o.width as usize,
            o.height as usize,
            o.focal_px,
            center,
            mount,
            o.rotation_deg,
            o.max_theta_deg,
        );
        let p = &s.ptz;
        let rig = PtzRig {
            position: mount + Vector3::from(p.offset_m),
            pan_zero_azimuth_deg: p.pan_zero_azimuth_deg,
            hfov_deg: p.hfov_deg,
            width: p.width as usize,
            height: p.height as usize,
            zoom_min: p.zoom_min,
            zoom_max: p.zoom_max,
        };
        // The image direction of world −y (across the road) from the omni centre.
        let across = omni.project(&Vector3::new(mount.x, mount.y - 1.0, 0.0)).unwrap_or(Point2::new(center.x, center.y + 1.0));
        let road_normal_deg = (across.y - center.y).atan2(across.x - center.x).to_degrees();
        let traffic = Traffic::new(s, &world);
        let omni_layer = Layer::fisheye(&omni, &world);
        let ptz_layer = Layer::pinhole(rig.width, rig.height);
        let sensor = Sensor::new(&s.imaging, s.seed, 3 * rig.width.max(omni.width));
        let mut sim = Simulator {
            scenario,
            world,
            traffic,
            posed: Vec::new(),
            omni,
            rig,
            omni_layer,
            ptz_layer,
            ptz_bg_pose: None,
            ptz_blur: [Vec::new(), Vec::new()],
            ptz_blur_half: [Vec::new(), Vec::new()],
            sensor,
            frame: 0,
            omni_stats: None,
            ptz_stats: None,
            ptz_pose: None,
            road_normal_deg,
        };
        sim.pose_objects();
        Ok(sim)
    }

    fn pose_objects(&mut self) {
        let im = &self.scenario.imaging;
        self.posed = self.traffic.pose_all(&self.world.sun, self.world.ambient, im.shadows);
    }

    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    pub fn fps(&self) -> f64 {
        self.scenario.fps
    }

    /// Frames stepped so far (the index of the current frame).
    pub fn frame_index(&self) -> u64 {
        self.frame
    }

    /// Simulated time of the current frame.
    pub fn time_s(&self) -> f64 {
        self.frame as f64 / self.scenario.fps
    }

    /// Advances the world by one frame period.
    pub fn step(&mut self) {
        self.traffic.step(1.0 / self.scenario.fps);
        self.frame += 1;
        self.pose_objects();
    }

    fn shadow_factor(&self) -> Option<f32> {
        let im = &self.scenario.imaging;
        im.shadows.then_some(im.shadow_factor as f32)
    }

    /// Renders the omni frame of the current instant.
    pub fn render_omni(&mut self, out: &mut BgrImage) {
        let k = self.shadow_factor();
        let stats = self.omni_layer.draw(&self.omni, &self.posed, k);
        self.omni_stats = Some((self.frame, stats));
        let (w, h) = (self.omni.width, self.omni.height);
        resize(out, w, h);
        self.sensor.expose(&self.omni_layer.colour, &mut out.data, 3 * w, self.time_s(), self.frame, CameraId::Omni);
    }

    /// Renders the PTZ frame of the current instant for an exposure during which the camera
    /// moved from `pose_open` to `pose_close` (equal poses: a still frame). The scene is drawn
    /// at the mid-exposure pose (its background cached until the pose changes) and blurred
    /// along the camera motion.
    pub fn render_ptz(&mut self, pose_open: PtzPose, pose_close: PtzPose, out: &mut BgrImage) {
        let mid = interpolate_pose(pose_open, pose_close, 0.5);
        let cam = self.rig.camera(mid);
        let passes = self.blur_passes(&cam, pose_open, pose_close);
        // A frame blurred by several pixels cannot show background detail finer than 2 px.
        let block = if passes.is_empty() { 1 } else { 2 };
        if self.ptz_bg_pose != Some((cam.pose, block)) {
            self.ptz_layer.trace_pinhole_background(&cam, &self.world, block);
            self.ptz_bg_pose = Some((cam.pose, block));
        }
        let k = self.shadow_factor();
        let stats = self.ptz_layer.draw(&cam, &self.posed, k);
        self.ptz_stats = Some((self.frame, stats));
        self.ptz_pose = Some((self.frame, cam.pose));
        let (w, h) = (self.rig.width, self.rig.height);
        resize(out, w, h);
        let (t, frame) = (self.time_s(), self.frame);
        let [b0, b1] = &mut self.ptz_blur;
        b0.resize(3 * w * h, 0);
        b1.resize(3 * w * h, 0);
        let src: &[u8] = match passes.as_slice() {
            [] => &self.ptz_layer.colour,
            [p0] => {
                imaging::motion_blur(&self.ptz_layer.colour, w, h, p0, b0);
                b0
            }
            // Blurred over ≥ 9 px (two passes): at half resolution, see `motion_blur_half`.
            [p0, p1, ..] if w % 2 == 0 && h % 2 == 0 => {
                let [half, tmp] = &mut self.ptz_blur_half;
                imaging::motion_blur_half(&self.ptz_layer.colour, w, h, &[p0, p1], half, tmp, b1);
                b1
            }
            [p0, p1, ..] => {
                imaging::motion_blur(&self.ptz_layer.colour, w, h, p0, b0);
                imaging::motion_blur(b0, w, h, p1, b1);
                b1
            }
        };
        self.sensor.expose(src, &mut out.data, 3 * w, t, frame, CameraId::Ptz);
    }

    /// The PTZ poses at the opening and closing of the current frame's exposure
    /// (time ± exposure/2), advancing the driver's mechanics (shared with a
    /// [`crate::driver::sim::SimPtzDriver`] through its `mechanics_handle`) to the closing time.
    /// Feed them to [`Simulator::render_ptz`].
    pub fn exposure_poses(&self, mech: &mut PtzMechanics) -> (PtzPose, PtzPose) {
        let half = self.scenario.imaging.exposure_s / 2.0;
        mech.advance_to(self.time_s() - half);
        let open = mech.pose();
        mech.advance_to(self.time_s() + half);
        (open, mech.pose())
    }

    /// Motion-blur passes for an exposure from `open` to `close`: each pass is a list of
    /// homographies from sub-exposure poses to the rendered mid pose. The first pass samples the
    /// whole exposure at ≤ 6 poses; if those are more than 1.5 px apart a second pass fills each
    /// gap with ≤ 6 more (the two box filters compose into up to 36 uniform samples for the
    /// price of 12). Empty for a still frame.
    fn blur_passes(&self, mid: &PinholeCamera, open: PtzPose, close: PtzPose) -> Vec<Vec<Matrix3<f64>>> {
        let (c0, c1) = (self.rig.camera(open), self.rig.camera(close));
        let (Some(h0), Some(h1)) = (rotation_homography(mid, &c0), rotation_homography(mid, &c1)) else {
            return Vec::new();
        };
        let (w, h) = (self.rig.width as f64, self.rig.height as f64);
        let apply = |m: &Matrix3<f64>, x: f64, y: f64| {
            let q = m * Vector3::new(x, y, 1.0);
            Point2::new(q.x / q.z, q.y / q.z)
        };
        let span = [(0.0, 0.0), (w, 0.0), (0.0, h), (w, h), (w / 2.0, h / 2.0)]
            .iter()
            .map(|&(x, y)| apply(&h0, x, y).dist(apply(&h1, x, y)))
            .fold(0.0, f64::max);
        if span.is_nan() || span <= 0.5 {
            return Vec::new();
        }
        let maps = |fractions: Vec<f64>| -> Vec<Matrix3<f64>> {
            fractions
                .into_iter()
                .filter_map(|s| rotation_homography(mid, &self.rig.camera(interpolate_pose(open, close, s))))
                .collect()
        };
        let n1 = ((span / 1.5).ceil() as usize).clamp(2, 6);
        let mut passes = vec![maps((0..n1).map(|k| (k as f64 + 0.5) / n1 as f64).collect())];
        let gap = span / n1 as f64;
        if gap > 1.5 {
            let n2 = ((gap / 1.5).ceil() as usize).clamp(2, 6);
            passes.push(maps((0..n2).map(|k| 0.5 + ((k as f64 + 0.5) / n2 as f64 - 0.5) / n1 as f64).collect()));
        }
        passes
    }

    /// Ground truth of the current frame. Omni boxes, pixel counts and θ come from the last
    /// `render_omni` of this frame, PTZ boxes from the last `render_ptz` of this frame (both
    /// `None` if that view was not rendered for the current frame).
    pub fn truth(&self) -> FrameTruth {
        let current = |s: &Option<(u64, Vec<ObjStats>)>| match s {
            Some((f, v)) if *f == self.frame => Some(v.clone()),
            _ => None,
        };
        let (omni, ptz) = (current(&self.omni_stats), current(&self.ptz_stats));
        let centre = self.omni.center;
        let objects = self
            .traffic
            .agents
            .iter()
            .enumerate()
            .map(|(i, a)| {
                let o = omni.as_ref().map(|v| v[i]).unwrap_or_default();
                let p = ptz.as_ref().map(|v| v[i]).unwrap_or_default();
                let frac = |s: &ObjStats| if s.unoccluded > 0 { s.visible as f64 / s.unoccluded as f64 } else { 0.0 };
                ObjectTruth {
                    id: a.id,
                    class: a.class(),
                    world: [a.x, a.y, 0.0],
                    velocity: [a.dir * a.speed, 0.0, 0.0],
                    size_m: a.shape.size_m,
                    omni_bbox: o.bounds.map(bounds_rect),
                    omni_pixels: o.visible,
                    visible_fraction: frac(&o),
                    omni_theta_deg: o.centroid.map(|(x, y)| azimuth_deg(Point2::new(x, y), centre, self.road_normal_deg)),
                    ptz_bbox: p.bounds.map(bounds_rect),
                    ptz_visible_fraction: frac(&p),
                }
            })
            .collect();
        let ptz_pose = self.ptz_pose.filter(|(f, _)| *f == self.frame).map(|(_, p)| p);
        FrameTruth { frame: self.frame, time_s: self.time_s(), ptz_pose, objects }
    }

    /// Image direction (image angle: 0 = +x, 90 = +y) perpendicular to the road, pointing from
    /// the omni centre across the road: the reference of the omni angle θ.
    pub fn road_normal_deg(&self) -> f64 {
        self.road_normal_deg
    }

    /// The fisheye image centre.
    pub fn omni_center(&self) -> Point2 {
        self.omni.center
    }

    pub fn omni_camera(&self) -> &FisheyeCamera {
        &self.omni
    }

    pub fn ptz_rig(&self) -> &PtzRig {
        &self.rig
    }

    /// The home pose of the PTZ.
    pub fn ptz_home(&self) -> PtzPose {
        self.scenario.ptz_home()
    }

    /// The objects as posed for the current frame.
    pub fn objects(&self) -> &[Posed] {
        &self.posed
    }

    /// Object id per omni pixel of the last omni render (0 = none), row-major.
    pub fn omni_ids(&self) -> &[u32] {
        &self.omni_layer.ids
    }

    /// Object id per PTZ pixel of the last PTZ render (0 = none), row-major.
    pub fn ptz_ids(&self) -> &[u32] {
        &self.ptz_layer.ids
    }

    /// Places (or removes, `None`) the calibration marker on the ground ([`world::GroundMarker`]).
    /// It shows in PTZ frames rendered afterwards; the omni background is not re-traced (the
    /// installer reads the omni pixel of a grid point from the grid, not from the omni image).
    pub fn set_calibration_marker(&mut self, marker: Option<world::GroundMarker>) {
        if self.world.marker != marker {
            self.world.marker = marker;
            self.ptz_bg_pose = None;
        }
    }

    /// The static omni background as rendered before imaging (no objects, shadows, drift, noise).
    pub fn omni_background(&self) -> BgrImage {
        BgrImage { width: self.omni.width, height: self.omni.height, data: self.omni_layer.bg.clone() }
    }
}

/// Reuses `img`'s buffer at the given size.
fn resize(img: &mut BgrImage, width: usize, height: usize) {
    img.width = width;
    img.height = height;
    img.data.resize(3 * width * height, 0);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_interpolation_goes_the_short_way() {
        let p = interpolate_pose(PtzPose::new(170.0, -10.0, 1.0), PtzPose::new(-170.0, 10.0, 4.0), 0.5);
        assert!((p.pan_deg.abs() - 180.0).abs() < 1e-9 && p.tilt_deg.abs() < 1e-12 && (p.zoom - 2.0).abs() < 1e-12);
    }

    #[test]
    fn road_normal_points_down_the_image_by_default() {
        let s = Scenario { traffic: scenario::Traffic { ..Default::default() }, ..Scenario::default() };
        let sim = Simulator::new(s).unwrap();
        assert!((sim.road_normal_deg() - 90.0).abs() < 1e-6);
    }
}
