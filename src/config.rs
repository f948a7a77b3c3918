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
//!
//! [ptz]
//! policy = "follow_first"      # or "classify_first"
//! target_class = "car"         # omit for none
//! follow = true
//! zoom_follow = true
//! point_zoom = 2.0             # zoom for operator "point here" commands
//! manual_hold_s = 10.0         # scheduled jobs wait this long after an operator command
//!
//! [stream]
//! jpeg_quality = 75
//! ptz_max_width = 1024         # the PTZ stream is downscaled to this width (px)
//! ```

use crate::class::ObjectClass;
use crate::ptz::scheduler::{SchedulePolicy, SchedulerConfig};
use crate::settings::{self, SettingsError};
use serde::Deserialize;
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
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawPtz {
    pub policy: Option<SchedulePolicy>,
    pub target_class: Option<ObjectClass>,
    pub follow: Option<bool>,
    pub zoom_follow: Option<bool>,
    pub classify: Option<bool>,
    pub point_zoom: Option<f64>,
    pub manual_hold_s: Option<f64>,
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
}

/// PTZ actor settings.
#[derive(Debug, Clone, PartialEq)]
pub struct PtzConfig {
    pub scheduler: SchedulerConfig,
    pub zoom_follow: bool,
    pub point_zoom: f64,
    pub manual_hold_s: f64,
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
}

/// Files the service uses when neither the config nor the command line names them.
pub const DEFAULT_MODEL: &str = "training/models/knn.json";
pub const DEFAULT_LUT: &str = "lut/default.json";
pub const DEFAULT_PTZ_MODELS: &str = "training/models";
pub const DEFAULT_RECORDINGS: &str = "recordings";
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
        };
        let p = raw.ptz;
        let defaults = SchedulerConfig::default();
        let scheduler = SchedulerConfig {
            policy: p.policy.unwrap_or(defaults.policy),
            classify_enabled: p.classify.unwrap_or(defaults.classify_enabled),
            follow_enabled: p.follow.unwrap_or(defaults.follow_enabled),
            target_class: p.target_class.or(defaults.target_class),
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
        Ok(Config {
            server: ServerConfig { bind, token, max_body_bytes },
            site,
            ptz: PtzConfig { scheduler, zoom_follow: p.zoom_follow.unwrap_or(true), point_zoom, manual_hold_s },
            stream: StreamConfig { jpeg_quality, ptz_max_width },
        })
    }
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
}
