//! The scenario file: site geometry, camera mounts, traffic, imaging, seed and duration.
//!
//! World frame (DESIGN §4): metres, z up, ground z = 0, the road runs along x with its centre line
//! at y = 0; the cameras stand on the +y side. Azimuths in the ground plane are measured from +x
//! **clockwise seen from above** (the sense pan grows in), so azimuth 90° points along −y, i.e.
//! from the cameras across the road. Every table denies unknown keys; every field has a default,
//! so a scenario file only needs the values it changes.

use crate::driver::sim::{DynamicsError, PtzDynamics};
use crate::driver::PtzPose;
use crate::settings::{self, SettingsError};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Why a scenario could not be loaded or is not valid.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// Reading / parsing / deserialising failed (names the file and key).
    #[error(transparent)]
    Settings(#[from] SettingsError),
    /// A value is out of its valid range.
    #[error("scenario key `{key}`: {message}")]
    Invalid { key: String, message: String },
}

fn invalid(key: &str, message: impl Into<String>) -> ScenarioError {
    ScenarioError::Invalid { key: key.to_string(), message: message.into() }
}

/// A complete simulated-site description.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Seed of every random choice (traffic, shapes, colours, textures, noise).
    pub seed: u64,
    /// Length of a run in seconds (the default `--seconds` of `hybridcam sim render`).
    pub duration_s: f64,
    /// Frame rate of both cameras (frames per simulated second).
    pub fps: f64,
    pub road: Road,
    pub omni: Omni,
    pub ptz: Ptz,
    pub traffic: Traffic,
    pub imaging: Imaging,
    pub clutter: Clutter,
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            seed: 1,
            duration_s: 60.0,
            fps: 25.0,
            road: Road::default(),
            omni: Omni::default(),
            ptz: Ptz::default(),
            traffic: Traffic::default(),
            imaging: Imaging::default(),
            clutter: Clutter::default(),
        }
    }
}

/// Line style of a road marking.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LineStyle {
    None,
    Solid,
    Dashed,
    Double,
}

/// The straight road along x, centred on y = 0, with a sidewalk on each side.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Road {
    /// Lanes per direction: 1 or 2.
    pub lanes_per_direction: u32,
    pub lane_width_m: f64,
    pub sidewalk_width_m: f64,
    /// The site spans x ∈ [−half_length, half_length]; objects spawn and vanish at its ends.
    pub half_length_m: f64,
    /// Width of the kerb stone strip between road and sidewalk.
    pub kerb_width_m: f64,
    pub marking_width_m: f64,
    /// Marking between the two directions.
    pub centre_line: LineStyle,
    /// Marking between lanes of one direction (two lanes per direction only).
    pub lane_line: LineStyle,
    pub dash_length_m: f64,
    pub dash_gap_m: f64,
}

impl Default for Road {
    fn default() -> Self {
        Self {
            lanes_per_direction: 2,
            lane_width_m: 3.5,
            sidewalk_width_m: 3.0,
            half_length_m: 70.0,
            kerb_width_m: 0.25,
            marking_width_m: 0.15,
            centre_line: LineStyle::Double,
            lane_line: LineStyle::Dashed,
            dash_length_m: 3.0,
            dash_gap_m: 6.0,
        }
    }
}

impl Road {
    /// Half the carriageway width (centre line to kerb).
    pub fn half_width_m(&self) -> f64 {
        self.lanes_per_direction as f64 * self.lane_width_m
    }
}

/// The fisheye camera: equidistant (r = f·θ), optical axis straight down.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Omni {
    /// x of the mount.
    pub x_m: f64,
    /// Horizontal distance of the mount from the near road edge (the kerb line), towards +y.
    pub setback_m: f64,
    /// Height of the lens above the ground.
    pub height_m: f64,
    pub width: u32,
    pub height: u32,
    /// Focal length in pixels per radian; default puts θ = 90° at 240 px.
    pub focal_px: f64,
    /// Image centre; default = the image middle.
    pub center_px: Option<[f64; 2]>,
    /// Largest incidence angle imaged (the image circle); beyond it the image is black.
    pub max_theta_deg: f64,
    /// Rotation of the image about the optical axis. 0: image +x = world +x and image down =
    /// world −y (the road is in the lower half of the image).
    pub rotation_deg: f64,
}

impl Default for Omni {
    fn default() -> Self {
        Self {
            x_m: 0.0,
            setback_m: 6.0,
            height_m: 5.0,
            width: 528,
            height: 480,
            focal_px: 240.0 / std::f64::consts::FRAC_PI_2,
            center_px: None,
            max_theta_deg: 85.0,
            rotation_deg: 0.0,
        }
    }
}

/// The PTZ camera: pinhole, pan/tilt about its optical centre, zoom scales the focal length.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Ptz {
    /// Mount position relative to the omni lens (x, y, z), metres.
    pub offset_m: [f64; 3],
    pub width: u32,
    pub height: u32,
    /// Horizontal field of view at zoom 1.
    pub hfov_deg: f64,
    pub zoom_min: f64,
    pub zoom_max: f64,
    /// World azimuth (from +x, clockwise seen from above) that pan 0 looks along;
    /// pan p looks along azimuth `pan_zero_azimuth_deg + p`. Default 90: pan 0 looks across the
    /// road (−y), pan −90 looks along +x, pan +90 along −x.
    pub pan_zero_azimuth_deg: f64,
    /// Pose when no one steers it.
    pub home: Pose,
    /// Motion limits, simulated by the PTZ driver (the renderer only carries them).
    pub dynamics: Dynamics,
}

impl Default for Ptz {
    fn default() -> Self {
        Self {
            offset_m: [1.5, 0.0, -0.5],
            width: 1024,
            height: 768,
            hfov_deg: 55.0,
            zoom_min: 1.0,
            zoom_max: 24.0,
            pan_zero_azimuth_deg: 90.0,
            home: Pose { pan_deg: 0.0, tilt_deg: -19.0, zoom: 1.0 },
            dynamics: Dynamics::default(),
        }
    }
}

/// A PTZ pose as written in scenario files.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pose {
    pub pan_deg: f64,
    pub tilt_deg: f64,
    pub zoom: f64,
}

impl From<Pose> for PtzPose {
    fn from(p: Pose) -> Self {
        PtzPose { pan_deg: p.pan_deg, tilt_deg: p.tilt_deg, zoom: p.zoom }
    }
}

/// PTZ motion limits, handed to the simulated driver's mechanics
/// ([`crate::driver::sim::PtzMechanics`]); same names and meaning as
/// [`crate::driver::sim::PtzDynamics`], but every key optional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Dynamics {
    /// Delay from a command to the start of motion.
    pub latency_s: f64,
    /// Pan and tilt speed limit.
    pub max_speed_deg_s: f64,
    /// Pan and tilt acceleration (and braking) limit.
    pub max_accel_deg_s2: f64,
    /// Zoom multiplies by this factor per second while zooming (e.g. 3.57: 1x→24x in 2.5 s).
    pub zoom_rate_per_s: f64,
    /// How close counts as "arrived" for callers.
    pub settle_tolerance_deg: f64,
}

impl Default for Dynamics {
    fn default() -> Self {
        let d = PtzDynamics::default();
        Self {
            latency_s: d.latency_s,
            max_speed_deg_s: d.max_speed_deg_s,
            max_accel_deg_s2: d.max_accel_deg_s2,
            zoom_rate_per_s: d.zoom_rate_per_s,
            settle_tolerance_deg: d.settle_tolerance_deg,
        }
    }
}

impl From<&Dynamics> for PtzDynamics {
    fn from(d: &Dynamics) -> Self {
        PtzDynamics {
            latency_s: d.latency_s,
            max_speed_deg_s: d.max_speed_deg_s,
            max_accel_deg_s2: d.max_accel_deg_s2,
            zoom_rate_per_s: d.zoom_rate_per_s,
            settle_tolerance_deg: d.settle_tolerance_deg,
        }
    }
}

/// Arrival rate and speed of one class.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClassTraffic {
    /// Mean arrivals per minute, both directions together (Poisson).
    pub rate_per_min: f64,
    /// Desired speed drawn uniformly from [min, max], m/s.
    pub speed_m_s: [f64; 2],
}

/// Road users: vehicles in lanes, pedestrians on the sidewalks, both directions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Traffic {
    pub van: ClassTraffic,
    pub car: ClassTraffic,
    pub motorcycle: ClassTraffic,
    pub pedestrian: ClassTraffic,
    /// Fraction of arrivals moving towards +x (0..1).
    pub direction_mix: f64,
    /// Smallest bumper-to-bumper gap a vehicle keeps to the one ahead in its lane.
    pub min_gap_m: f64,
    /// Time gap a following vehicle keeps (gap = min_gap + headway·speed).
    pub time_headway_s: f64,
    /// Braking / acceleration limit of vehicles, m/s².
    pub max_decel_m_s2: f64,
}

impl Default for Traffic {
    fn default() -> Self {
        Self {
            van: ClassTraffic { rate_per_min: 6.0, speed_m_s: [6.0, 12.0] },
            car: ClassTraffic { rate_per_min: 18.0, speed_m_s: [7.0, 15.0] },
            motorcycle: ClassTraffic { rate_per_min: 6.0, speed_m_s: [6.0, 14.0] },
            pedestrian: ClassTraffic { rate_per_min: 10.0, speed_m_s: [1.0, 1.8] },
            direction_mix: 0.5,
            min_gap_m: 2.5,
            time_headway_s: 1.0,
            max_decel_m_s2: 6.0,
        }
    }
}

/// Lighting and sensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Imaging {
    /// Standard deviation of additive Gaussian sensor noise, grey levels (0..30).
    pub noise_sigma: f64,
    /// Exposure time; a PTZ moving during it gives motion blur ([`super::render::render_to_dir`]).
    pub exposure_s: f64,
    /// Relative amplitude of the slow global gain drift (0.05 = ±5 %).
    pub drift_amplitude: f64,
    pub drift_period_s: f64,
    /// Cast darkened object shadows on the ground along the sun direction.
    pub shadows: bool,
    /// Shadow brightness factor (0 = black, 1 = no shadow).
    pub shadow_factor: f64,
    /// Sun azimuth (from +x, clockwise seen from above) and elevation above the horizon.
    pub sun_azimuth_deg: f64,
    pub sun_elevation_deg: f64,
    /// Ambient share of the light (the rest is Lambertian sun light).
    pub ambient: f64,
}

impl Default for Imaging {
    fn default() -> Self {
        Self {
            noise_sigma: 2.0,
            exposure_s: 0.02,
            drift_amplitude: 0.05,
            drift_period_s: 120.0,
            shadows: true,
            shadow_factor: 0.6,
            sun_azimuth_deg: 200.0,
            sun_elevation_deg: 70.0,
            ambient: 0.45,
        }
    }
}

/// Which sidewalk a pole stands on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// The cameras' side (+y).
    Near,
    /// Across the road (−y).
    Far,
}

/// A pole standing at the outer edge of the kerb.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoleSpec {
    pub x_m: f64,
    pub side: Side,
}

/// Static scenery (boxes): poles on the sidewalks and a building behind the cameras.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Clutter {
    pub poles: Vec<PoleSpec>,
    pub pole_height_m: f64,
    pub pole_width_m: f64,
    pub building: bool,
    /// Distance of the building front behind the omni mount (towards +y).
    pub building_setback_m: f64,
    /// x extent of the building (its edge at the larger x is visible to the omni).
    pub building_x_m: [f64; 2],
    pub building_height_m: f64,
}

impl Default for Clutter {
    fn default() -> Self {
        Self {
            poles: vec![
                PoleSpec { x_m: -14.0, side: Side::Near },
                PoleSpec { x_m: 21.0, side: Side::Near },
                PoleSpec { x_m: 6.0, side: Side::Far },
            ],
            pole_height_m: 7.0,
            pole_width_m: 0.2,
            building: true,
            building_setback_m: 4.0,
            building_x_m: [-70.0, 12.0],
            building_height_m: 12.0,
        }
    }
}

impl Scenario {
    /// The shipped default scenario file (`scenarios/default.toml` in the crate root, or in the
    /// current directory when the crate root is gone, e.g. an installed binary).
    pub fn default_path() -> PathBuf {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml");
        if p.exists() {
            p
        } else {
            PathBuf::from("scenarios/default.toml")
        }
    }

    /// Loads a scenario file, applies `--set` overrides and a seed override, and validates it.
    pub fn load(path: &Path, seed: Option<u64>, sets: &[String]) -> Result<Self, ScenarioError> {
        let mut s: Scenario = settings::load_toml(path, sets)?;
        if let Some(seed) = seed {
            s.seed = seed;
        }
        s.validate()?;
        Ok(s)
    }

    /// As [`Scenario::load`] from TOML text (`origin` names it in errors).
    pub fn from_toml_str(text: &str, origin: &str, sets: &[String]) -> Result<Self, ScenarioError> {
        let s: Scenario = settings::from_str(text, origin, sets)?;
        s.validate()?;
        Ok(s)
    }

    /// Checks ranges; the error names the offending key.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let pos = |key: &str, v: f64| -> Result<(), ScenarioError> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(invalid(key, format!("must be > 0, got {v}")))
            }
        };
        let nonneg = |key: &str, v: f64| -> Result<(), ScenarioError> {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(invalid(key, format!("must be >= 0, got {v}")))
            }
        };
        let range = |key: &str, v: f64, lo: f64, hi: f64| -> Result<(), ScenarioError> {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(invalid(key, format!("must be in [{lo}, {hi}], got {v}")))
            }
        };
        pos("fps", self.fps)?;
        nonneg("duration_s", self.duration_s)?;
        let r = &self.road;
        if !(1..=2).contains(&r.lanes_per_direction) {
            return Err(invalid(
                "road.lanes_per_direction",
                format!("must be 1 or 2, got {}", r.lanes_per_direction),
            ));
        }
        pos("road.lane_width_m", r.lane_width_m)?;
        pos("road.sidewalk_width_m", r.sidewalk_width_m)?;
        range("road.half_length_m", r.half_length_m, 10.0, 1000.0)?;
        nonneg("road.kerb_width_m", r.kerb_width_m)?;
        range("road.marking_width_m", r.marking_width_m, 0.0, r.lane_width_m / 2.0)?;
        pos("road.dash_length_m", r.dash_length_m)?;
        pos("road.dash_gap_m", r.dash_gap_m)?;
        let o = &self.omni;
        pos("omni.setback_m", o.setback_m)?;
        range("omni.height_m", o.height_m, 2.5, 100.0)?;
        range("omni.x_m", o.x_m, -r.half_length_m, r.half_length_m)?;
        range("omni.width", o.width as f64, 16.0, 8192.0)?;
        range("omni.height", o.height as f64, 16.0, 8192.0)?;
        pos("omni.focal_px", o.focal_px)?;
        range("omni.max_theta_deg", o.max_theta_deg, 1.0, 89.5)?;
        if let Some([cx, cy]) = o.center_px {
            range("omni.center_px", cx, 0.0, o.width as f64)?;
            range("omni.center_px", cy, 0.0, o.height as f64)?;
        }
        let p = &self.ptz;
        range("ptz.width", p.width as f64, 16.0, 8192.0)?;
        range("ptz.height", p.height as f64, 16.0, 8192.0)?;
        if !(p.hfov_deg > 0.0 && p.hfov_deg < 170.0) {
            return Err(invalid("ptz.hfov_deg", format!("must be in (0, 170), got {}", p.hfov_deg)));
        }
        pos("ptz.zoom_min", p.zoom_min)?;
        if !(p.zoom_max >= p.zoom_min && p.zoom_max.is_finite()) {
            return Err(invalid(
                "ptz.zoom_max",
                format!("must be >= ptz.zoom_min ({}), got {}", p.zoom_min, p.zoom_max),
            ));
        }
        range("ptz.home.zoom", p.home.zoom, p.zoom_min, p.zoom_max)?;
        range("ptz.home.tilt_deg", p.home.tilt_deg, -90.0, 90.0)?;
        let pz = o.height_m + p.offset_m[2];
        if pz <= 0.5 {
            return Err(invalid("ptz.offset_m", format!("PTZ would be {pz} m above ground")));
        }
        if let Err(DynamicsError::Invalid { field, value, problem }) =
            PtzDynamics::from(&p.dynamics).validate()
        {
            return Err(invalid(&format!("ptz.dynamics.{field}"), format!("{problem}, got {value}")));
        }
        let t = &self.traffic;
        for (name, c) in [
            ("van", &t.van),
            ("car", &t.car),
            ("motorcycle", &t.motorcycle),
            ("pedestrian", &t.pedestrian),
        ] {
            range(&format!("traffic.{name}.rate_per_min"), c.rate_per_min, 0.0, 600.0)?;
            let key = format!("traffic.{name}.speed_m_s");
            pos(&key, c.speed_m_s[0])?;
            if !(c.speed_m_s[1] >= c.speed_m_s[0] && c.speed_m_s[1] <= 60.0) {
                return Err(invalid(&key, format!("need min <= max <= 60, got {:?}", c.speed_m_s)));
            }
        }
        range("traffic.direction_mix", t.direction_mix, 0.0, 1.0)?;
        pos("traffic.min_gap_m", t.min_gap_m)?;
        nonneg("traffic.time_headway_s", t.time_headway_s)?;
        pos("traffic.max_decel_m_s2", t.max_decel_m_s2)?;
        let im = &self.imaging;
        range("imaging.noise_sigma", im.noise_sigma, 0.0, 30.0)?;
        range("imaging.exposure_s", im.exposure_s, 0.0, 1.0)?;
        range("imaging.drift_amplitude", im.drift_amplitude, 0.0, 0.5)?;
        pos("imaging.drift_period_s", im.drift_period_s)?;
        range("imaging.shadow_factor", im.shadow_factor, 0.0, 1.0)?;
        range("imaging.sun_elevation_deg", im.sun_elevation_deg, 5.0, 90.0)?;
        range("imaging.ambient", im.ambient, 0.0, 1.0)?;
        let c = &self.clutter;
        for (i, pole) in c.poles.iter().enumerate() {
            range(&format!("clutter.poles[{i}].x_m"), pole.x_m, -r.half_length_m, r.half_length_m)?;
        }
        pos("clutter.pole_height_m", c.pole_height_m)?;
        pos("clutter.pole_width_m", c.pole_width_m)?;
        pos("clutter.building_setback_m", c.building_setback_m)?;
        pos("clutter.building_height_m", c.building_height_m)?;
        if c.building_x_m[1] <= c.building_x_m[0] {
            return Err(invalid("clutter.building_x_m", "need [min, max] with min < max"));
        }
        Ok(())
    }

    /// The PTZ home pose.
    pub fn ptz_home(&self) -> PtzPose {
        self.ptz.home.into()
    }

    /// The PTZ dynamics for the simulated driver (`SimPtzDriver::builder(..).dynamics(..)`).
    pub fn ptz_dynamics(&self) -> PtzDynamics {
        (&self.ptz.dynamics).into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_shipped_file_loads() {
        Scenario::default().validate().unwrap();
        let s = Scenario::load(&Scenario::default_path(), Some(7), &[]).unwrap();
        assert_eq!(s.seed, 7);
        assert_eq!(s.fps, 25.0);
    }

    #[test]
    fn invalid_values_name_the_key() {
        let e = Scenario::from_toml_str("fps = 0.0", "<t>", &[]).unwrap_err();
        assert!(e.to_string().contains("`fps`"), "{e}");
        let e = Scenario::from_toml_str("[ptz]\nzoom_min = 2.0\nzoom_max = 1.5", "<t>", &[])
            .unwrap_err();
        assert!(e.to_string().contains("ptz.zoom_max"), "{e}");
        let e = Scenario::from_toml_str("", "<t>", &["road.lane_width_m=-1".into()]).unwrap_err();
        assert!(e.to_string().contains("road.lane_width_m"), "{e}");
    }
}
