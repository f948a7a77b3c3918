//! The service configuration (`hybridcam serve --config FILE`): a TOML file read once at start-up
//! into [`RawConfig`] (serde, `deny_unknown_fields`, every key optional) and checked into a
//! [`Config`] whose values are known to be usable. Nothing downstream re-validates; every error
//! names the key (and the file) so an installer can fix it without reading code.
//!
//! ```toml
//! [server]
//! bind = "127.0.0.1:8080"      # beyond loopback only with a token
//! token = "long-random-secret" # or the HYBRIDCAM_TOKEN environment variable
//! max_body_bytes = 4096
//!
//! [site]
//! scenario = "scenarios/default.toml"
//! model = "training/models/knn.json"
//! lut = "lut/default.json"     # optional; the simulated site falls back to its geometry
//! recordings = "recordings"
//! recordings_max_mb = 5000    # oldest clips are deleted beyond this
//!
//! [ptz]
//! policy = "follow_first"      # or "classify_first"
//! target_class = "car"         # omit for none
//! follow = true
//! zoom_follow = true
//! follow_turn_handover_s = 0.0 # > 0: a walker's follow outlives its track turning onto another
//!                              # object (longer follows, fewer frames on target; see README)
//! follow_standby_s = 1.5       # wait where a likely target will leave the region (0: off)
//! point_zoom = 2.0             # zoom for operator "point here" commands
//! manual_hold_s = 10.0         # scheduled jobs wait this long after an operator command
//! mount_height_m = 4.5         # PTZ height above the road (a real PTZ; the simulated one's is known)
//! vote_speed_ratio = 5.0       # a decided track whose speed changes this much stops voting (0: off)
//! hybrid_by_group_votes = true # the omni votes summed per SVM group pick the hybrid SVM
//! hybrid_min_omni_votes = 3    # an omni class on fewer votes leaves the SVM to the H/W decider (0: off)
//! hybrid_omni_weight = 0.7     # weight of an omni vote against a PTZ vote within the group (0: the SVM alone)
//!
//! [stream]
//! jpeg_quality = 75
//! ptz_max_width = 1024         # the PTZ stream is downscaled to this width (px)
//!
//! [omni]
//! source = "sim"               # "sim", "file:PATH" (or a plain path), or rtsp://… / http://…
//! loop = true                  # files: start again at the end
//! stall_timeout_s = 5.0        # cameras: no frame this long = down, reconnect
//! resize = "fit"               # frames of another size: "fit" (letterbox), "stretch", "reject"
//! circle_radius_px = 226.7     # the fisheye's image circle (follows of objects leaving the view)
//! colour = false               # background subtraction in colour (better masks, ~3.5x its time;
//!                              # needs a kNN model trained with `make model ABL=site-colour`)
//! [omni.reconnect]
//! initial_s = 0.5              # backoff: first wait, doubled (factor) up to max_s
//! max_s = 30.0
//! factor = 2.0
//!
//! [ptz]
//! driver = "sim"               # or "onvif" with [ptz.onvif]
//! ```
//!
//! The full commented example is `site.example.toml` in the repository root.

use crate::class::ObjectClass;
use crate::driver::PtzPose;
use crate::geom::Point2;
use crate::mapping::zoom::ZoomLaw;
use crate::ptz::hybrid_route::HybridRouting;
use crate::ptz::scheduler::{SchedulePolicy, SchedulerConfig};
use crate::settings::{self, SettingsError};
use crate::source::{Backoff, FrameFit, SourceSettings, SourceSpec};
use serde::Deserialize;
use std::fmt;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Environment variable that supplies the access token (overrides `server.token`).
pub const TOKEN_ENV: &str = "HYBRIDCAM_TOKEN";
/// Shortest token accepted: a guessable token is no protection.
pub const MIN_TOKEN_LEN: usize = 16;

/// Why the configuration is unusable. Every variant names the key.
#[derive(Debug, Error)]
pub enum ConfigError {
    /// Unreadable file, TOML syntax, unknown key or wrong type (names file and key).
    #[error(transparent)]
    Settings(#[from] SettingsError),
    /// A value of the right type but out of range.
    #[error("config key `{key}`: {message}")]
    Invalid { key: &'static str, message: String },
    /// The PTZ password could not be read from where the config says it is.
    #[error("config key `{key}`: {message}")]
    Secret { key: &'static str, message: String },
}

fn invalid(key: &'static str, message: impl Into<String>) -> ConfigError {
    ConfigError::Invalid { key, message: message.into() }
}

/// The file as written (all keys optional).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawConfig {
    pub server: RawServer,
    pub site: RawSite,
    pub ptz: RawPtz,
    pub stream: RawStream,
    pub omni: RawOmni,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawServer {
    pub bind: Option<String>,
    pub token: Option<String>,
    pub max_body_bytes: Option<usize>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawSite {
    pub scenario: Option<PathBuf>,
    pub model: Option<PathBuf>,
    pub lut: Option<PathBuf>,
    pub ptz_models: Option<PathBuf>,
    pub recordings: Option<PathBuf>,
    /// Most megabytes the clips may take; the oldest are deleted beyond it.
    pub recordings_max_mb: Option<u64>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawPtz {
    pub policy: Option<SchedulePolicy>,
    pub target_class: Option<ObjectClass>,
    pub follow: Option<bool>,
    pub zoom_follow: Option<bool>,
    pub classify: Option<bool>,
    /// Seconds a pedestrian follow whose track turned round looks for its walker
    /// (`SchedulerConfig::follow_turn_handover_s`; 0, the default, ends it at once).
    pub follow_turn_handover_s: Option<f64>,
    /// Seconds before a likely target leaves the region that the camera goes to wait where it
    /// will (`SchedulerConfig::follow_standby_s`; 0: off).
    pub follow_standby_s: Option<f64>,
    pub point_zoom: Option<f64>,
    pub manual_hold_s: Option<f64>,
    pub driver: Option<PtzDriverKind>,
    pub onvif: Option<RawOnvif>,
    /// The PTZ camera's video (a stream URL or a file); required with `driver = "onvif"`.
    pub source: Option<String>,
    /// PTZ frame size the loop works at (frames of another size are fitted to it).
    pub width: Option<usize>,
    pub height: Option<usize>,
    /// Horizontal field of view at 1x, degrees (follow re-aims by fractions of it).
    pub hfov_deg: Option<f64>,
    /// Height of the PTZ above the road, metres: lets the loop measure a followed object's
    /// ground speed (a "pedestrian" moving like a car is a track that switched objects).
    pub mount_height_m: Option<f64>,
    /// A decided track whose ground speed changes by more than this factor stops voting
    /// (`PtzLoopConfig::vote_speed_ratio`; 0: off).
    pub vote_speed_ratio: Option<f64>,
    /// `HybridRouting::by_group_votes`.
    pub hybrid_by_group_votes: Option<bool>,
    /// `HybridRouting::min_omni_votes` (0: off).
    pub hybrid_min_omni_votes: Option<u32>,
    /// `HybridRouting::omni_weight` (0: the SVM alone, as in the paper).
    pub hybrid_omni_weight: Option<f64>,
    /// The pose the loop sends the PTZ to when idle: [pan_deg, tilt_deg, zoom].
    pub home: Option<[f64; 3]>,
    /// Overrides the LUT file's zoom law.
    pub zoom_law: Option<ZoomLaw>,
}

/// `ptz.driver`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PtzDriverKind {
    #[default]
    Sim,
    Onvif,
}

/// `[ptz.onvif]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawOnvif {
    pub url: Option<String>,
    pub user: Option<String>,
    /// Name of the environment variable holding the password.
    pub password_env: Option<String>,
    /// File holding the password (trailing newline ignored).
    pub password_file: Option<PathBuf>,
    pub timeout_s: Option<f64>,
    pub calibration: Option<OnvifCalibration>,
}

/// `[ptz.onvif.calibration]`: the camera's generic spaces (pan/tilt −1..1, zoom 0..1) in
/// hybridcam's degrees and zoom factor (the ONVIF driver's own type).
pub use crate::driver::onvif::OnvifCalibration;

/// `[omni]`: the omni camera's source and geometry.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawOmni {
    pub source: Option<String>,
    #[serde(rename = "loop")]
    pub looping: Option<bool>,
    pub stall_timeout_s: Option<f64>,
    pub resize: Option<FrameFit>,
    pub reconnect: RawBackoff,
    /// Omni frame size for a file or camera (default: the scenario's omni size).
    pub width: Option<usize>,
    pub height: Option<usize>,
    /// Fisheye centre (px; default the frame's middle).
    pub center_x: Option<f64>,
    pub center_y: Option<f64>,
    /// Image direction of θ = 0 (degrees, 0 = +x, 90 = +y).
    pub road_normal_deg: Option<f64>,
    /// The classification region is |θ| ≤ this (degrees).
    pub region_half_deg: Option<f64>,
    /// Radius of the fisheye's image circle round its centre (px): a followed object whose box
    /// reaches it is leaving the omni view (`PtzLoopConfig::omni_circle`).
    pub circle_radius_px: Option<f64>,
    /// Background subtraction on colour frames (`AblParams::site_colour`).
    pub colour: Option<bool>,
}

/// `[omni.reconnect]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawBackoff {
    pub initial_s: Option<f64>,
    pub max_s: Option<f64>,
    pub factor: Option<f64>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawStream {
    pub jpeg_quality: Option<i32>,
    pub ptz_max_width: Option<usize>,
}

impl RawConfig {
    /// Reads a config file (`sets`: `dotted.key=value` overrides, as for scenarios).
    pub fn load(path: &Path, sets: &[String]) -> Result<Self, ConfigError> {
        Ok(settings::load_toml(path, sets)?)
    }

    /// Parses config text; `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ConfigError> {
        Ok(settings::from_str(text, origin, &[])?)
    }
}

/// Web server settings.
#[derive(Debug, Clone, PartialEq)]
pub struct ServerConfig {
    pub bind: SocketAddr,
    /// Required on every request when set.
    pub token: Option<String>,
    pub max_body_bytes: usize,
}

/// Where the site's files are.
#[derive(Debug, Clone, PartialEq)]
pub struct SiteConfig {
    pub scenario: PathBuf,
    pub model: PathBuf,
    /// `None`: no LUT file; point commands use the simulated site's geometry.
    pub lut: Option<PathBuf>,
    /// Folder of the PTZ models (H/W decider and the two SVMs).
    pub ptz_models: PathBuf,
    pub recordings: PathBuf,
    /// Clips beyond this many bytes (oldest first) are deleted.
    pub recordings_max_bytes: u64,
}

/// PTZ actor settings.
#[derive(Debug, Clone, PartialEq)]
pub struct PtzConfig {
    pub scheduler: SchedulerConfig,
    pub zoom_follow: bool,
    pub point_zoom: f64,
    pub manual_hold_s: f64,
    pub driver: PtzDriverConfig,
    /// `None`: the LUT's zoom law (or the paper's).
    pub zoom_law: Option<ZoomLaw>,
    /// A real PTZ's video; `None` on the simulated site (the simulator renders the PTZ view).
    pub source: Option<SourceSettings>,
    /// Frame size of a real PTZ's video.
    pub frame_size: (usize, usize),
    /// `None`: the simulated rig's.
    pub hfov_deg: Option<f64>,
    /// `None`: the simulated rig's on the simulated site; unknown (speed check off) with a real PTZ.
    pub mount_height_m: Option<f64>,
    /// `None`: every PTZ vote counts (`PtzLoopConfig::vote_speed_ratio`).
    pub vote_speed_ratio: Option<f64>,
    /// How the omni verdict picks the hybrid answer's SVM.
    pub hybrid_routing: HybridRouting,
    /// `None`: the simulated rig's home pose.
    pub home: Option<PtzPose>,
}

/// Which PTZ driver the service runs.
#[derive(Debug, Clone, PartialEq)]
pub enum PtzDriverConfig {
    /// The simulated PTZ of the simulated site.
    Sim,
    Onvif(OnvifConfig),
}

/// Where the ONVIF password is (the config never holds the password itself).
#[derive(Debug, Clone, PartialEq)]
pub enum PasswordSource {
    None,
    Env(String),
    File(PathBuf),
}

/// A password: its `Debug` and `Display` never show it.
#[derive(Clone, PartialEq, Eq)]
pub struct Secret(String);

impl Secret {
    /// The password, for the one place that sends it (the driver's digest).
    pub fn expose(&self) -> &str {
        &self.0
    }
}

impl fmt::Debug for Secret {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("Secret(***)")
    }
}

/// A validated `[ptz.onvif]`.
#[derive(Clone, PartialEq)]
pub struct OnvifConfig {
    /// Device service URL, e.g. `http://10.0.0.7/onvif/device_service` (no credentials in it).
    pub url: String,
    pub user: Option<String>,
    pub password: PasswordSource,
    pub timeout_s: f64,
    pub calibration: OnvifCalibration,
}

impl fmt::Debug for OnvifConfig {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("OnvifConfig")
            .field("url", &crate::source::redact_url(&self.url))
            .field("user", &self.user)
            .field("password", &self.password)
            .field("timeout_s", &self.timeout_s)
            .field("calibration", &self.calibration)
            .finish()
    }
}

impl OnvifConfig {
    /// Reads the password from the environment variable or file the config names (`env`: the
    /// environment lookup, passed in so tests need no process-wide state). `Ok(None)`: none set.
    pub fn password(&self, env: impl Fn(&str) -> Option<String>) -> Result<Option<Secret>, ConfigError> {
        match &self.password {
            PasswordSource::None => Ok(None),
            PasswordSource::Env(var) => match env(var) {
                Some(p) if !p.is_empty() => Ok(Some(Secret(p))),
                _ => Err(ConfigError::Secret {
                    key: "ptz.onvif.password_env",
                    message: format!("the environment variable {var} is not set or empty"),
                }),
            },
            PasswordSource::File(path) => {
                let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Secret {
                    key: "ptz.onvif.password_file",
                    message: format!("cannot read {}: {e}", path.display()),
                })?;
                let p = text.trim_end_matches(['\r', '\n']).to_string();
                if p.is_empty() {
                    return Err(ConfigError::Secret {
                        key: "ptz.onvif.password_file",
                        message: format!("{} is empty", path.display()),
                    });
                }
                Ok(Some(Secret(p)))
            }
        }
    }
}

/// The omni camera: where its frames come from and its geometry overrides.
#[derive(Debug, Clone, PartialEq)]
pub struct OmniSiteConfig {
    pub source: SourceSettings,
    /// Frame size of a file or camera source; `None`: the scenario's omni size.
    pub size: Option<(usize, usize)>,
    pub center: Option<Point2>,
    pub road_normal_deg: Option<f64>,
    pub region_half_deg: Option<f64>,
    /// `None`: not known (the simulated site's is).
    pub circle_radius_px: Option<f64>,
    /// Background subtraction on colour frames (default: grey).
    pub colour: bool,
}

/// MJPEG stream settings.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamConfig {
    pub jpeg_quality: i32,
    pub ptz_max_width: usize,
}

/// The validated configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    pub server: ServerConfig,
    pub site: SiteConfig,
    pub ptz: PtzConfig,
    pub stream: StreamConfig,
    pub omni: OmniSiteConfig,
}

/// Files the service uses when neither the config nor the command line names them.
pub const DEFAULT_MODEL: &str = "training/models/knn.json";
pub const DEFAULT_LUT: &str = "lut/default.json";
pub const DEFAULT_PTZ_MODELS: &str = "training/models";
pub const DEFAULT_RECORDINGS: &str = "recordings";
/// A day of following at about 1 MB per clip-second is far less; 5 GB keeps a site's disk safe.
pub const DEFAULT_RECORDINGS_MAX_MB: u64 = 5000;
pub const DEFAULT_BIND: &str = "127.0.0.1:8080";

/// A path relative to the crate root when it exists there (running from a checkout), else as given
/// (an installed binary run from the site folder).
fn shipped(rel: &str) -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(rel);
    if p.exists() {
        p
    } else {
        PathBuf::from(rel)
    }
}

impl Config {
    /// Checks a raw config. `env_token` is the value of [`TOKEN_ENV`] (passed in, not read here, so
    /// tests need no process-wide state); it overrides `server.token`.
    pub fn from_raw(raw: RawConfig, env_token: Option<String>) -> Result<Self, ConfigError> {
        let bind_text = raw.server.bind.unwrap_or_else(|| DEFAULT_BIND.to_string());
        let bind: SocketAddr = bind_text
            .parse()
            .map_err(|e| invalid("server.bind", format!("{bind_text:?} is not an address:port ({e})")))?;
        let token = env_token.filter(|t| !t.is_empty()).or(raw.server.token);
        if let Some(t) = &token {
            if t.len() < MIN_TOKEN_LEN || t.chars().any(|c| c.is_whitespace() || c.is_control()) {
                return Err(invalid(
                    "server.token",
                    format!("must be at least {MIN_TOKEN_LEN} characters without spaces (also when set by {TOKEN_ENV})"),
                ));
            }
        }
        if !bind.ip().is_loopback() && token.is_none() {
            return Err(invalid(
                "server.bind",
                format!("{bind} is reachable beyond this machine: configure server.token or {TOKEN_ENV} first"),
            ));
        }
        let max_body_bytes = raw.server.max_body_bytes.unwrap_or(4096);
        if !(64..=1 << 20).contains(&max_body_bytes) {
            return Err(invalid("server.max_body_bytes", format!("{max_body_bytes} must be in [64, 1048576]")));
        }
        let site = SiteConfig {
            scenario: raw.site.scenario.unwrap_or_else(crate::sim::scenario::Scenario::default_path),
            model: raw.site.model.unwrap_or_else(|| shipped(DEFAULT_MODEL)),
            lut: raw.site.lut.or_else(|| Some(shipped(DEFAULT_LUT)).filter(|p| p.exists())),
            ptz_models: raw.site.ptz_models.unwrap_or_else(|| shipped(DEFAULT_PTZ_MODELS)),
            recordings: raw.site.recordings.unwrap_or_else(|| shipped(DEFAULT_RECORDINGS)),
            recordings_max_bytes: match raw.site.recordings_max_mb.unwrap_or(DEFAULT_RECORDINGS_MAX_MB) {
                0 => return Err(invalid("site.recordings_max_mb", "must be at least 1")),
                mb => mb.saturating_mul(1 << 20),
            },
        };
        let p = raw.ptz;
        let defaults = SchedulerConfig::default();
        let scheduler = SchedulerConfig {
            policy: p.policy.unwrap_or(defaults.policy),
            classify_enabled: p.classify.unwrap_or(defaults.classify_enabled),
            follow_enabled: p.follow.unwrap_or(defaults.follow_enabled),
            target_class: p.target_class.or(defaults.target_class),
            follow_turn_handover_s: p.follow_turn_handover_s.unwrap_or(defaults.follow_turn_handover_s),
            follow_standby_s: p.follow_standby_s.unwrap_or(defaults.follow_standby_s),
            ..defaults
        };
        scheduler.validate().map_err(|e| invalid("ptz", e.to_string()))?;
        let point_zoom = p.point_zoom.unwrap_or(2.0);
        if !(point_zoom.is_finite() && point_zoom >= 1.0) {
            return Err(invalid("ptz.point_zoom", format!("{point_zoom} must be ≥ 1")));
        }
        let manual_hold_s = p.manual_hold_s.unwrap_or(10.0);
        if !(manual_hold_s.is_finite() && manual_hold_s >= 0.0) {
            return Err(invalid("ptz.manual_hold_s", format!("{manual_hold_s} must be ≥ 0")));
        }
        let jpeg_quality = raw.stream.jpeg_quality.unwrap_or(75);
        if !(10..=100).contains(&jpeg_quality) {
            return Err(invalid("stream.jpeg_quality", format!("{jpeg_quality} must be in [10, 100]")));
        }
        let ptz_max_width = raw.stream.ptz_max_width.unwrap_or(1024);
        if !(64..=8192).contains(&ptz_max_width) {
            return Err(invalid("stream.ptz_max_width", format!("{ptz_max_width} must be in [64, 8192]")));
        }
        let driver = match p.driver.unwrap_or_default() {
            PtzDriverKind::Sim => PtzDriverConfig::Sim,
            PtzDriverKind::Onvif => PtzDriverConfig::Onvif(onvif(p.onvif.unwrap_or_default())?),
        };
        if let Some(z) = &p.zoom_law {
            z.validate().map_err(|e| invalid("ptz.zoom_law", e.to_string()))?;
        }
        let omni_site = omni(raw.omni.clone())?;
        let source = match (&driver, &p.source) {
            (PtzDriverConfig::Sim, Some(_)) => {
                return Err(invalid("ptz.source", "the simulated PTZ renders its own view; ptz.source is for ptz.driver = \"onvif\""));
            }
            (PtzDriverConfig::Onvif(_), None) => {
                return Err(invalid("ptz.source", "is required with ptz.driver = \"onvif\": the PTZ camera's stream URL"));
            }
            (_, None) => None,
            (_, Some(text)) => {
                let spec = SourceSpec::parse(text).map_err(|m| invalid("ptz.source", m))?;
                if spec == SourceSpec::Sim {
                    return Err(invalid("ptz.source", "\"sim\" is not a camera; give the PTZ camera's stream URL"));
                }
                // The omni camera's reconnect and stall settings serve the PTZ camera too.
                Some(SourceSettings { spec, looping: true, ..omni_site.source.clone() })
            }
        };
        let frame_size = match (p.width, p.height) {
            (None, None) => (1024, 768),
            (Some(w), Some(h)) if (64..=8192).contains(&w) && (64..=8192).contains(&h) => (w, h),
            (Some(_), Some(_)) => return Err(invalid("ptz.width", "width and height must be in [64, 8192]")),
            _ => return Err(invalid("ptz.width", "give both ptz.width and ptz.height, or neither")),
        };
        if let Some(h) = p.hfov_deg.filter(|h| !(h.is_finite() && *h > 0.0 && *h < 180.0)) {
            return Err(invalid("ptz.hfov_deg", format!("{h} must be in (0, 180)")));
        }
        if let Some(h) = p.mount_height_m.filter(|h| !(h.is_finite() && *h > 0.0 && *h <= 200.0)) {
            return Err(invalid("ptz.mount_height_m", format!("{h} must be in (0, 200] metres")));
        }
        let vote_speed_ratio = match p.vote_speed_ratio {
            None => crate::ptz::pipeline::PtzLoopConfig::default().vote_speed_ratio,
            Some(0.0) => None,
            Some(r) if r.is_finite() && r > 1.0 => Some(r),
            Some(r) => return Err(invalid("ptz.vote_speed_ratio", format!("{r} must be > 1 (or 0: off)"))),
        };
        let d = HybridRouting::default();
        let omni_weight = match p.hybrid_omni_weight {
            None => d.omni_weight,
            Some(w) if w.is_finite() && (0.0..=100.0).contains(&w) => w,
            Some(w) => return Err(invalid("ptz.hybrid_omni_weight", format!("{w} must be in [0, 100] (0: the SVM alone)"))),
        };
        let hybrid_routing = HybridRouting {
            by_group_votes: p.hybrid_by_group_votes.unwrap_or(d.by_group_votes),
            min_omni_votes: p.hybrid_min_omni_votes.unwrap_or(d.min_omni_votes),
            omni_weight,
        };
        if let Some(h) = p.home.filter(|h| !(h.iter().all(|v| v.is_finite()) && h[2] >= 1.0)) {
            return Err(invalid("ptz.home", format!("{h:?} must be [pan_deg, tilt_deg, zoom ≥ 1], finite")));
        }
        Ok(Config {
            server: ServerConfig { bind, token, max_body_bytes },
            site,
            ptz: PtzConfig {
                scheduler,
                zoom_follow: p.zoom_follow.unwrap_or(true),
                point_zoom,
                manual_hold_s,
                driver,
                zoom_law: p.zoom_law,
                source,
                frame_size,
                hfov_deg: p.hfov_deg,
                mount_height_m: p.mount_height_m,
                vote_speed_ratio,
                hybrid_routing,
                home: p.home.map(|[pan, tilt, zoom]| PtzPose::new(pan, tilt, zoom)),
            },
            stream: StreamConfig { jpeg_quality, ptz_max_width },
            omni: omni_site,
        })
    }
}

fn positive(key: &'static str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(key, format!("{v} must be a positive number")))
    }
}

fn omni(o: RawOmni) -> Result<OmniSiteConfig, ConfigError> {
    let spec = match &o.source {
        Some(text) => SourceSpec::parse(text).map_err(|m| invalid("omni.source", m))?,
        None => SourceSpec::Sim,
    };
    let d = Backoff::default();
    let backoff = Backoff {
        initial_s: o.reconnect.initial_s.unwrap_or(d.initial_s),
        max_s: o.reconnect.max_s.unwrap_or(d.max_s.max(o.reconnect.initial_s.unwrap_or(0.0))),
        factor: o.reconnect.factor.unwrap_or(d.factor),
    };
    if let Some(m) = backoff.problem() {
        return Err(invalid("omni.reconnect", m));
    }
    let stall_timeout_s = positive("omni.stall_timeout_s", o.stall_timeout_s.unwrap_or(5.0))?;
    let size = match (o.width, o.height) {
        (None, None) => None,
        (Some(w), Some(h)) if (16..=8192).contains(&w) && (16..=8192).contains(&h) => Some((w, h)),
        (Some(_), Some(_)) => return Err(invalid("omni.width", "width and height must be in [16, 8192]")),
        _ => return Err(invalid("omni.width", "give both omni.width and omni.height, or neither")),
    };
    if size.is_some() && spec == SourceSpec::Sim {
        return Err(invalid("omni.width", "the simulated omni camera has the scenario's size; omni.width/height are for file and camera sources"));
    }
    let center = match (o.center_x, o.center_y) {
        (None, None) => None,
        (Some(x), Some(y)) if x.is_finite() && y.is_finite() => Some(Point2::new(x, y)),
        (Some(_), Some(_)) => return Err(invalid("omni.center_x", "must be finite numbers")),
        _ => return Err(invalid("omni.center_x", "give both omni.center_x and omni.center_y, or neither")),
    };
    if let Some(r) = o.road_normal_deg.filter(|r| !r.is_finite()) {
        return Err(invalid("omni.road_normal_deg", format!("{r} must be finite")));
    }
    if let Some(r) = o.region_half_deg.filter(|r| !(r.is_finite() && *r > 0.0 && *r <= 180.0)) {
        return Err(invalid("omni.region_half_deg", format!("{r} must be in (0, 180]")));
    }
    if let Some(r) = o.circle_radius_px.filter(|r| !(r.is_finite() && *r > 0.0)) {
        return Err(invalid("omni.circle_radius_px", format!("{r} must be a positive number of pixels")));
    }
    Ok(OmniSiteConfig {
        source: SourceSettings {
            spec,
            looping: o.looping.unwrap_or(true),
            stall_timeout_s,
            backoff,
            fit: o.resize.unwrap_or_default(),
        },
        size,
        center,
        road_normal_deg: o.road_normal_deg,
        region_half_deg: o.region_half_deg,
        circle_radius_px: o.circle_radius_px,
        colour: o.colour.unwrap_or(false),
    })
}

fn onvif(o: RawOnvif) -> Result<OnvifConfig, ConfigError> {
    let url = o.url.ok_or_else(|| invalid("ptz.onvif.url", "is required with ptz.driver = \"onvif\""))?;
    let Some((scheme, rest)) = url.split_once("://") else {
        return Err(invalid("ptz.onvif.url", format!("{url:?} is not an http(s) URL")));
    };
    if !(scheme == "http" || scheme == "https") || rest.is_empty() {
        return Err(invalid("ptz.onvif.url", format!("{:?} is not an http(s) URL", crate::source::redact_url(&url))));
    }
    if rest.split('/').next().is_some_and(|a| a.contains('@')) {
        return Err(invalid("ptz.onvif.url", "must not hold credentials: use ptz.onvif.user and password_env or password_file"));
    }
    let password = match (o.password_env, o.password_file) {
        (Some(_), Some(_)) => return Err(invalid("ptz.onvif.password_env", "give password_env or password_file, not both")),
        (Some(v), None) if v.is_empty() => return Err(invalid("ptz.onvif.password_env", "is empty")),
        (Some(v), None) => PasswordSource::Env(v),
        (None, Some(p)) => PasswordSource::File(p),
        (None, None) => PasswordSource::None,
    };
    if password != PasswordSource::None && o.user.is_none() {
        return Err(invalid("ptz.onvif.user", "a password needs a user"));
    }
    let timeout_s = positive("ptz.onvif.timeout_s", o.timeout_s.unwrap_or(3.0))?;
    let c = o.calibration.ok_or_else(|| invalid("ptz.onvif.calibration", "is required: the camera's pan/tilt range in degrees and zoom_max"))?;
    c.validate().map_err(|e| invalid("ptz.onvif.calibration", e.to_string()))?;
    Ok(OnvifConfig { url, user: o.user, password, timeout_s, calibration: c })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Config, ConfigError> {
        Config::from_raw(RawConfig::from_toml_str(text, "<test>")?, None)
    }

    #[test]
    fn defaults_are_loopback_without_token() {
        let c = parse("").unwrap();
        assert_eq!(c.server.bind, DEFAULT_BIND.parse().unwrap());
        assert!(c.server.token.is_none());
        assert_eq!(c.stream.jpeg_quality, 75);
    }

    #[test]
    fn errors_name_the_key() {
        let e = parse("[server]\nbnd = \"x\"").unwrap_err().to_string();
        assert!(e.contains("server.bnd"), "{e}");
        let e = parse("[stream]\njpeg_quality = 5").unwrap_err().to_string();
        assert!(e.contains("stream.jpeg_quality"), "{e}");
        let e = parse("[ptz]\ntarget_class = \"bus\"").unwrap_err().to_string();
        assert!(e.contains("ptz.target_class"), "{e}");
        let e = parse("[server]\nbind = \"nonsense\"").unwrap_err().to_string();
        assert!(e.contains("server.bind"), "{e}");
    }

    #[test]
    fn beyond_loopback_needs_a_long_token() {
        let e = parse("[server]\nbind = \"0.0.0.0:8080\"").unwrap_err().to_string();
        assert!(e.contains("server.bind") && e.contains(TOKEN_ENV), "{e}");
        let e = parse("[server]\nbind = \"0.0.0.0:8080\"\ntoken = \"short\"").unwrap_err().to_string();
        assert!(e.contains("server.token"), "{e}");
        let raw = RawConfig::from_toml_str("[server]\nbind = \"0.0.0.0:8080\"", "<t>").unwrap();
        let c = Config::from_raw(raw, Some("0123456789abcdef-env".into())).unwrap();
        assert_eq!(c.server.token.as_deref(), Some("0123456789abcdef-env"));
    }

    #[test]
    fn omni_source_forms_and_errors() {
        let c = parse("").unwrap();
        assert_eq!(c.omni.source.spec, SourceSpec::Sim);
        let c = parse("[omni]\nsource = \"file:clips/a.avi\"\nloop = false\nresize = \"stretch\"\n[omni.reconnect]\ninitial_s = 0.2\nmax_s = 2.0").unwrap();
        assert_eq!(c.omni.source.spec, SourceSpec::File("clips/a.avi".into()));
        assert!(!c.omni.source.looping);
        assert_eq!(c.omni.source.fit, FrameFit::Stretch);
        assert_eq!(c.omni.source.backoff, Backoff { initial_s: 0.2, max_s: 2.0, factor: 2.0 });
        let c = parse("[omni]\nsource = \"rtsp://cam/s\"\nwidth = 640\nheight = 480\nregion_half_deg = 45").unwrap();
        assert_eq!(c.omni.size, Some((640, 480)));
        assert_eq!(c.omni.region_half_deg, Some(45.0));
        assert_eq!(c.omni.circle_radius_px, None);
        assert_eq!(parse("[omni]\ncircle_radius_px = 230").unwrap().omni.circle_radius_px, Some(230.0));
        assert!(!c.omni.colour, "grey unless asked");
        assert_eq!(c.ptz.scheduler.follow_turn_handover_s, 0.0, "off unless asked");
        assert_eq!(parse("[ptz]\nfollow_turn_handover_s = 0.5").unwrap().ptz.scheduler.follow_turn_handover_s, 0.5);
        assert_eq!(c.ptz.scheduler.follow_standby_s, 1.5, "on by default");
        assert_eq!(parse("[ptz]\nfollow_standby_s = 0").unwrap().ptz.scheduler.follow_standby_s, 0.0);
        assert_eq!(c.ptz.vote_speed_ratio, Some(5.0), "on by default");
        assert_eq!(parse("[ptz]\nvote_speed_ratio = 0").unwrap().ptz.vote_speed_ratio, None);
        assert_eq!(parse("[ptz]\nvote_speed_ratio = 8").unwrap().ptz.vote_speed_ratio, Some(8.0));
        assert_eq!(c.ptz.hybrid_routing, HybridRouting::default());
        assert_eq!(parse("[ptz]\nhybrid_by_group_votes = false\nhybrid_min_omni_votes = 0\nhybrid_omni_weight = 0").unwrap().ptz.hybrid_routing, HybridRouting::PLAIN);
        assert_eq!(parse("[ptz]\nhybrid_omni_weight = 1.5").unwrap().ptz.hybrid_routing.omni_weight, 1.5);
        let e = parse("[ptz]\nhybrid_omni_weight = -1").unwrap_err().to_string();
        assert!(e.contains("hybrid_omni_weight"), "{e}");
        assert!(parse("[ptz]\nhybrid_min_omni_votes = -1").is_err());
        assert!(parse("[omni]\ncolour = true").unwrap().omni.colour);
        let e = parse("[omni]\ncolour = \"yes\"").unwrap_err().to_string();
        assert!(e.contains("colour"), "{e}");
        for (text, key) in [
            ("[omni]\nsource = \"ftp://x\"", "omni.source"),
            ("[omni]\nstall_timeout_s = 0", "omni.stall_timeout_s"),
            ("[omni]\nresize = \"crop\"", "omni.resize"),
            ("[omni.reconnect]\nfactor = 0.5", "omni.reconnect"),
            ("[omni]\nwidth = 640", "omni.width"),
            ("[omni]\nwidth = 640\nheight = 480", "omni.width"),
            ("[omni]\nregion_half_deg = 0", "omni.region_half_deg"),
            ("[omni]\ncircle_radius_px = -5", "omni.circle_radius_px"),
            ("[ptz]\nmount_height_m = -1.0", "ptz.mount_height_m"),
            ("[ptz]\nfollow_turn_handover_s = -0.5", "follow_turn_handover_s"),
            ("[ptz]\nfollow_standby_s = -1", "follow_standby_s"),
            ("[ptz]\nvote_speed_ratio = 1", "ptz.vote_speed_ratio"),
            ("[ptz]\nvote_speed_ratio = -3", "ptz.vote_speed_ratio"),
            ("[omni]\nlooping = true", "omni.looping"),
        ] {
            let e = parse(text).unwrap_err().to_string();
            assert!(e.contains(key), "{text}: {e}");
        }
    }

    const ONVIF: &str = "[ptz]\ndriver = \"onvif\"\nsource = \"rtsp://10.0.0.7/stream1\"\n[ptz.onvif]\nurl = \"http://10.0.0.7/onvif/device_service\"\nuser = \"admin\"\npassword_env = \"CAM_PW\"\n[ptz.onvif.calibration]\npan_min_deg = -180\npan_max_deg = 180\ntilt_min_deg = -90\ntilt_max_deg = 0\nzoom_max = 20\n";

    #[test]
    fn onvif_driver_config_and_password_never_shown() {
        let e = parse(&ONVIF.replace("source = \"rtsp://10.0.0.7/stream1\"\n", "")).unwrap_err().to_string();
        assert!(e.contains("ptz.source"), "{e}");
        let e = parse("[ptz]\nsource = \"rtsp://10.0.0.7/s\"").unwrap_err().to_string();
        assert!(e.contains("ptz.source") && e.contains("simulated"), "{e}");
        let e = parse(&ONVIF.replace("zoom_max = 20", "zoom_max = 0.5")).unwrap_err().to_string();
        assert!(e.contains("ptz.onvif.calibration") && e.contains("zoom_max"), "{e}");
        let c = parse(ONVIF).unwrap();
        assert_eq!(c.ptz.source.as_ref().map(|s| &s.spec), Some(&SourceSpec::Url("rtsp://10.0.0.7/stream1".into())));
        let PtzDriverConfig::Onvif(o) = &c.ptz.driver else { panic!("{:?}", c.ptz.driver) };
        assert_eq!(o.calibration.zoom_max, 20.0);
        assert_eq!(o.password, PasswordSource::Env("CAM_PW".into()));
        let pw = o.password(|v| (v == "CAM_PW").then(|| "s3cret-pw".to_string())).unwrap().unwrap();
        assert_eq!(pw.expose(), "s3cret-pw");
        assert!(!format!("{pw:?} {o:?} {c:?}").contains("s3cret-pw"));
        let e = o.password(|_| None).unwrap_err().to_string();
        assert!(e.contains("ptz.onvif.password_env") && e.contains("CAM_PW"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("pw");
        std::fs::write(&f, "from-file\n").unwrap();
        let text = ONVIF.replace("password_env = \"CAM_PW\"", &format!("password_file = {:?}", f.to_str().unwrap()));
        let c = parse(&text).unwrap();
        let PtzDriverConfig::Onvif(o) = &c.ptz.driver else { panic!() };
        assert_eq!(o.password(|_| None).unwrap().unwrap().expose(), "from-file");
        for (from, to, key) in [
            ("url = \"http://10.0.0.7/onvif/device_service\"\n", "", "ptz.onvif.url"),
            ("http://10.0.0.7", "http://admin:pw@10.0.0.7", "ptz.onvif.url"),
            ("user = \"admin\"\n", "", "ptz.onvif.user"),
            ("zoom_max = 20", "zoom_max = 0.5", "ptz.onvif.calibration`: ONVIF calibration: zoom_max"),
            ("pan_max_deg = 180", "pan_max_deg = -180", "ptz.onvif.calibration`"),
            ("zoom_max = 20", "zoom_max = 20\nzoom_min = 1", "ptz.onvif.calibration.zoom_min"),
            ("password_env", "password", "ptz.onvif.password"),
        ] {
            let e = parse(&ONVIF.replace(from, to)).unwrap_err().to_string();
            assert!(e.contains(key), "{from} -> {to}: {e}");
            assert!(!e.contains("admin:pw"), "{e}");
        }
    }

    /// The commented example in the repository root stays a valid config (with a token from the
    /// environment, as its non-loopback bind needs).
    #[test]
    fn the_shipped_example_is_valid() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("site.example.toml");
        let c = Config::from_raw(RawConfig::load(&path, &[]).unwrap(), Some("0123456789abcdef-example".into())).unwrap();
        assert!(matches!(c.omni.source.spec, SourceSpec::Url(_)));
        assert_eq!(c.omni.size, Some((528, 480)));
        let PtzDriverConfig::Onvif(o) = &c.ptz.driver else { panic!("{:?}", c.ptz.driver) };
        assert_eq!(o.password, PasswordSource::Env("HYBRIDCAM_PTZ_PASSWORD".into()));
    }
}
