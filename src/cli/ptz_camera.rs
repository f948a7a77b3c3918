//! `hybridcam ptz --onvif URL status|move|home|stop`: drive a real ONVIF PTZ camera by hand, for
//! installers and scripts. Prints the pose as one JSON line; exits 1 with the camera's reason when
//! it refuses or does not answer.

use anyhow::{bail, Context};
use clap::{Args, Subcommand};
use hybridcam::clock::SystemClock;
use hybridcam::driver::onvif::{OnvifCalibration, OnvifDriver, OnvifOptions};
use hybridcam::driver::wsse::Credentials;
use hybridcam::driver::{PtzDriver, PtzPose, PtzStatus};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(Debug, Args)]
pub struct PtzArgs {
    /// The camera's device service: http://HOST[:PORT][/onvif/device_service].
    #[arg(long)]
    onvif: String,
    /// ONVIF user name (WS-UsernameToken).
    #[arg(long)]
    user: Option<String>,
    /// Name of the environment variable that holds the password (passwords never go on the
    /// command line, where `ps` shows them).
    #[arg(long)]
    password_env: Option<String>,
    /// TOML file with the camera's calibration (pan_min_deg, pan_max_deg, tilt_min_deg,
    /// tilt_max_deg, zoom_max[, zoom_points]); default: pan ±180°, tilt ±90°, zoom 1..10.
    #[arg(long)]
    calibration: Option<PathBuf>,
    /// Media profile token (default: the first profile with PTZ).
    #[arg(long)]
    profile: Option<String>,
    /// Seconds to wait for each answer.
    #[arg(long, default_value_t = 3.0)]
    timeout: f64,
    #[command(subcommand)]
    action: PtzAction,
}

#[derive(Debug, Subcommand)]
pub enum PtzAction {
    /// Print where the camera points and whether it moves.
    Status,
    /// Move to PAN TILT (degrees) and ZOOM (factor, 1 = widest).
    Move {
        #[arg(allow_negative_numbers = true)]
        pan: f64,
        #[arg(allow_negative_numbers = true)]
        tilt: f64,
        #[arg(allow_negative_numbers = true)]
        zoom: f64,
        /// Wait up to this many seconds for the camera to settle before printing.
        #[arg(long)]
        wait: Option<f64>,
    },
    /// Go to the camera's home position.
    Home {
        #[arg(long)]
        wait: Option<f64>,
    },
    /// Stop any motion.
    Stop,
}

fn load_calibration(path: &Path) -> anyhow::Result<OnvifCalibration> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let c: OnvifCalibration = toml::from_str(&text).with_context(|| format!("{}: not a valid ONVIF calibration", path.display()))?;
    c.validate().with_context(|| path.display().to_string())?;
    Ok(c)
}

fn credentials(a: &PtzArgs) -> anyhow::Result<Option<Credentials>> {
    match (&a.user, &a.password_env) {
        (None, None) => Ok(None),
        (None, Some(_)) => bail!("--password-env needs --user"),
        (Some(_), None) => bail!("--user needs --password-env VAR (the environment variable holding the password)"),
        (Some(u), Some(var)) => match std::env::var(var) {
            Ok(pw) => Ok(Some(Credentials::new(u.clone(), pw))),
            Err(_) => bail!("environment variable {var} (from --password-env) is not set"),
        },
    }
}

fn print(d: &mut OnvifDriver, s: &PtzStatus) -> anyhow::Result<()> {
    let g = d.calibration().to_generic(&s.pose);
    let out = serde_json::json!({
        "pan_deg": s.pose.pan_deg,
        "tilt_deg": s.pose.tilt_deg,
        "zoom": s.pose.zoom,
        "moving": s.moving,
        "generic": {"pan": g.pan, "tilt": g.tilt, "zoom": g.zoom},
        "profile": d.profile_token(),
    });
    println!("{out}");
    Ok(())
}

/// Polls until the camera settles or `max_s` passes; the last status either way.
fn settle(d: &mut OnvifDriver, max_s: Option<f64>) -> anyhow::Result<PtzStatus> {
    let mut s = d.status()?;
    let Some(max_s) = max_s else { return Ok(s) };
    let until = Instant::now() + Duration::from_secs_f64(max_s.max(0.0));
    while s.moving && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(100));
        s = d.status()?;
    }
    if s.moving {
        bail!("camera still moving after {max_s} s (at pan {:.2}°, tilt {:.2}°, zoom {:.2})", s.pose.pan_deg, s.pose.tilt_deg, s.pose.zoom);
    }
    Ok(s)
}

pub fn run(a: PtzArgs) -> anyhow::Result<()> {
    if !(a.timeout.is_finite() && a.timeout > 0.0) {
        bail!("--timeout must be a positive number of seconds, got {}", a.timeout);
    }
    let calibration = match &a.calibration {
        Some(p) => load_calibration(p)?,
        None => OnvifCalibration::uncalibrated(),
    };
    let options = OnvifOptions {
        timeout: Duration::from_secs_f64(a.timeout),
        profile_token: a.profile.clone(),
        ..OnvifOptions::default()
    };
    let creds = credentials(&a)?;
    let mut d = OnvifDriver::connect(&a.onvif, creds, calibration, options, Arc::new(SystemClock::new()))
        .with_context(|| format!("camera {}", a.onvif))?;
    let s = match a.action {
        PtzAction::Status => d.status()?,
        PtzAction::Move { pan, tilt, zoom, wait } => {
            d.move_absolute(PtzPose::new(pan, tilt, zoom))?;
            settle(&mut d, wait)?
        }
        PtzAction::Home { wait } => {
            d.home()?;
            settle(&mut d, wait)?
        }
        PtzAction::Stop => {
            d.stop()?;
            d.status()?
        }
    };
    print(&mut d, &s)
}
