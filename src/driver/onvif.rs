//! A real PTZ camera over ONVIF ([`OnvifDriver`]).
//!
//! Connecting discovers the media and PTZ services (GetServices, falling back to GetCapabilities),
//! picks the media profile that carries a PTZ configuration, and reads the camera clock so the
//! WS-Security token is fresh in *its* time. Every call has one deadline ([`OnvifOptions::timeout`])
//! and idempotent calls (status, absolute moves, stop, home, presets) are retried on timeouts and
//! broken connections; relative and continuous moves are never repeated.
//!
//! Positions cross the wire in the generic spaces (pan/tilt −1..1, zoom 0..1) and are converted to
//! degrees and zoom factor through the camera's [`OnvifCalibration`].
//!
//! "Moving" is judged from the reported positions as well as MoveStatus: many cameras never fill
//! MoveStatus in or leave it at MOVING for ever. After a command the camera counts as settled once
//! it reports the commanded target twice in a row (within the tolerance and no longer changing), or
//! once its position has not changed for
//! [`OnvifOptions::settle_window_s`] (and that long has passed since the command, so a camera that
//! has not started yet is not mistaken for one that has arrived).

use std::fmt;
use std::sync::Arc;
use std::time::Duration;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::http::{HttpError, HttpUrl};
use super::onvif_msg::{self as msg, CameraStatus, Generic, MoveState, Preset, PtzConfiguration, Request};
use super::soap::{SoapClient, SoapError};
use super::wsse::Credentials;
use super::xml::Element;
use super::{DriverError, PanRange, PtzDriver, PtzLimits, PtzOp, PtzPose, PtzStatus};
use crate::clock::Clock;
use crate::geom::wrap_deg;

/// How one camera's generic spaces map to degrees and zoom factor (site-config section).
///
/// Pan and tilt are linear: generic −1 is `*_min_deg`, +1 is `*_max_deg` (a reversed axis has
/// min > max). Zoom is linear from 1x at generic 0 to `zoom_max` at generic 1 unless `zoom_points`
/// gives the lens's measured curve as `[generic, factor]` pairs (piecewise linear between them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OnvifCalibration {
    pub pan_min_deg: f64,
    pub pan_max_deg: f64,
    pub tilt_min_deg: f64,
    pub tilt_max_deg: f64,
    pub zoom_max: f64,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub zoom_points: Vec<[f64; 2]>,
}

/// An invalid [`OnvifCalibration`], naming the field.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CalibrationError {
    #[error("ONVIF calibration: {field} = {value} is invalid: {problem}")]
    Invalid { field: &'static str, value: f64, problem: &'static str },
}

impl OnvifCalibration {
    /// What an uncalibrated camera is taken to be: the full circle in pan, ±90° tilt, 1x..10x.
    /// Good enough to steer a camera by hand while measuring the real figures.
    pub fn uncalibrated() -> Self {
        Self { pan_min_deg: -180.0, pan_max_deg: 180.0, tilt_min_deg: -90.0, tilt_max_deg: 90.0, zoom_max: 10.0, zoom_points: Vec::new() }
    }

    pub fn validate(&self) -> Result<(), CalibrationError> {
        let bad = |field, value, problem| Err(CalibrationError::Invalid { field, value, problem });
        for (field, v) in [
            ("pan_min_deg", self.pan_min_deg),
            ("pan_max_deg", self.pan_max_deg),
            ("tilt_min_deg", self.tilt_min_deg),
            ("tilt_max_deg", self.tilt_max_deg),
            ("zoom_max", self.zoom_max),
        ] {
            if !v.is_finite() {
                return bad(field, v, "must be finite");
            }
        }
        if self.pan_min_deg == self.pan_max_deg {
            return bad("pan_max_deg", self.pan_max_deg, "must differ from pan_min_deg");
        }
        if (self.pan_max_deg - self.pan_min_deg).abs() > 360.0 {
            return bad("pan_max_deg", self.pan_max_deg, "pan span exceeds 360°");
        }
        if self.tilt_min_deg == self.tilt_max_deg {
            return bad("tilt_max_deg", self.tilt_max_deg, "must differ from tilt_min_deg");
        }
        for (field, v) in [("tilt_min_deg", self.tilt_min_deg), ("tilt_max_deg", self.tilt_max_deg)] {
            if v.abs() > 90.0 {
                return bad(field, v, "tilt must be within ±90°");
            }
        }
        if self.zoom_points.is_empty() {
            if self.zoom_max < 1.0 {
                return bad("zoom_max", self.zoom_max, "must be ≥ 1 (1 = widest)");
            }
            return Ok(());
        }
        let pts = &self.zoom_points;
        if pts.len() < 2 {
            return bad("zoom_points", pts.len() as f64, "needs at least two [generic, factor] pairs");
        }
        let (first, last) = (pts[0], pts[pts.len() - 1]);
        if first[0] != 0.0 || last[0] != 1.0 {
            return bad("zoom_points", if first[0] != 0.0 { first[0] } else { last[0] }, "must run from generic 0 to generic 1");
        }
        if first[1] < 1.0 {
            return bad("zoom_points", first[1], "the widest factor must be ≥ 1");
        }
        if last[1] != self.zoom_max {
            return bad("zoom_max", self.zoom_max, "must equal the last zoom_points factor");
        }
        for w in pts.windows(2) {
            if !(w[1][0] > w[0][0] && w[1][1] > w[0][1] && w[1][1].is_finite()) {
                return bad("zoom_points", w[1][0], "generic values and factors must both increase");
            }
        }
        Ok(())
    }

    fn zoom_curve(&self) -> Vec<[f64; 2]> {
        if self.zoom_points.is_empty() {
            vec![[0.0, 1.0], [1.0, self.zoom_max]]
        } else {
            self.zoom_points.clone()
        }
    }

    /// The widest zoom factor (1 unless `zoom_points` says otherwise).
    pub fn zoom_min(&self) -> f64 {
        self.zoom_curve()[0][1]
    }

    /// Generic → degrees / zoom factor (pan wrapped to (−180, 180]).
    pub fn to_pose(&self, g: Generic) -> PtzPose {
        let lin = |v: f64, lo: f64, hi: f64| lo + (v + 1.0) / 2.0 * (hi - lo);
        PtzPose {
            pan_deg: wrap_deg(lin(g.pan, self.pan_min_deg, self.pan_max_deg)),
            tilt_deg: lin(g.tilt, self.tilt_min_deg, self.tilt_max_deg),
            zoom: interp(&self.zoom_curve(), g.zoom.clamp(0.0, 1.0), 0, 1),
        }
    }

    /// Degrees / zoom factor → generic, clamped into the generic ranges (callers check limits
    /// first; the clamp only removes rounding past ±1).
    pub fn to_generic(&self, p: &PtzPose) -> Generic {
        let inv = |v: f64, lo: f64, hi: f64| (2.0 * (v - lo) / (hi - lo) - 1.0).clamp(-1.0, 1.0);
        let zmin = self.zoom_min();
        Generic {
            pan: inv(self.unwrap_pan(p.pan_deg), self.pan_min_deg, self.pan_max_deg),
            tilt: inv(p.tilt_deg, self.tilt_min_deg, self.tilt_max_deg),
            zoom: interp(&self.zoom_curve(), p.zoom.clamp(zmin, self.zoom_max), 1, 0),
        }
    }

    /// The pan angle equal to `pan_deg` modulo 360 that lies in the calibrated range, if any.
    pub fn unwrap_pan(&self, pan_deg: f64) -> f64 {
        let (lo, hi) = (self.pan_min_deg.min(self.pan_max_deg), self.pan_min_deg.max(self.pan_max_deg));
        [pan_deg, pan_deg - 360.0, pan_deg + 360.0].into_iter().find(|p| (lo..=hi).contains(p)).unwrap_or(pan_deg)
    }

    /// The poses the calibrated range covers, pan in the calibration's own frame (a 0..350°
    /// camera has pan limits 0..350; the driver accepts −10° for 350°).
    pub fn limits(&self) -> PtzLimits {
        let (pmin, pmax) = (self.pan_min_deg.min(self.pan_max_deg), self.pan_min_deg.max(self.pan_max_deg));
        PtzLimits {
            pan: PanRange::Limited { min_deg: pmin, max_deg: pmax },
            tilt_min_deg: self.tilt_min_deg.min(self.tilt_max_deg),
            tilt_max_deg: self.tilt_min_deg.max(self.tilt_max_deg),
            zoom_min: self.zoom_min(),
            zoom_max: self.zoom_max,
        }
    }
}

/// Piecewise-linear lookup in `pts` from column `from` to column `to` (both increasing).
fn interp(pts: &[[f64; 2]], v: f64, from: usize, to: usize) -> f64 {
    let i = pts.windows(2).position(|w| v <= w[1][from]).unwrap_or(pts.len() - 2);
    let (a, b) = (pts[i], pts[i + 1]);
    a[to] + (v - a[from]) / (b[from] - a[from]) * (b[to] - a[to])
}

/// Transport and settle-detection knobs.
#[derive(Debug, Clone, PartialEq)]
pub struct OnvifOptions {
    /// Deadline for one request (connect + send + answer).
    pub timeout: Duration,
    /// Extra attempts for idempotent calls after a timeout or broken connection.
    pub retries: u32,
    /// Pause before a retry.
    pub retry_backoff: Duration,
    /// How long an unchanged position means "settled", seconds (must exceed the camera's command
    /// latency).
    pub settle_window_s: f64,
    /// "At the target" tolerance, degrees.
    pub tolerance_deg: f64,
    /// "At the target" relative zoom tolerance.
    pub zoom_rel_tol: f64,
    /// Position changes smaller than this count as "not moving", degrees (reported-position noise).
    pub still_deg: f64,
    /// Use this media profile instead of the first one with a PTZ configuration.
    pub profile_token: Option<String>,
    /// Speed for absolute moves, home and presets (generic 0..1); None = the camera's default.
    pub speed: Option<Generic>,
}

impl Default for OnvifOptions {
    fn default() -> Self {
        Self {
            timeout: Duration::from_secs(2),
            retries: 2,
            retry_backoff: Duration::from_millis(100),
            settle_window_s: 0.4,
            tolerance_deg: 0.2,
            zoom_rel_tol: 0.01,
            still_deg: 0.02,
            profile_token: None,
            speed: None,
        }
    }
}

/// Tracks whether the camera is still moving from the positions it reports.
#[derive(Debug, Clone, Default)]
struct Settle {
    /// An unanswered command: when it was sent and where it goes, if known.
    pending: Option<(f64, Option<PtzPose>)>,
    /// The last distinct position and when it was first reported.
    last: Option<(PtzPose, f64)>,
}

impl Settle {
    fn commanded(&mut self, now: f64, target: Option<PtzPose>) {
        self.pending = Some((now, target));
        // Stillness counts from the command, not from before it.
        if let Some((_, seen)) = &mut self.last {
            *seen = now;
        }
    }

    fn observe(&mut self, now: f64, pose: PtzPose, cam: &CameraStatus, o: &OnvifOptions) -> bool {
        let changed = match self.last {
            Some((p, _)) => !pose.approx_eq(&p, o.still_deg, o.zoom_rel_tol / 5.0),
            None => false,
        };
        if changed || self.last.is_none() {
            self.last = Some((pose, now));
        }
        let Some((sent, target)) = self.pending else {
            // No command of ours: moving only if someone else moves it.
            return changed;
        };
        let still_for = self.last.map_or(0.0, |(_, seen)| now - seen);
        let at_target = target.is_some_and(|t| pose.approx_eq(&t, o.tolerance_deg, o.zoom_rel_tol));
        let camera_idle = cam.pan_tilt == MoveState::Idle && cam.zoom == MoveState::Idle;
        let waited = now - sent >= o.settle_window_s;
        // At the target *and* still: a camera that reaches the tolerance while it still creeps
        // towards the exact pose would be called settled and then, a poll later, moving again
        // (and a PTZ loop would feed MOG2 a frame taken in motion).
        let settled = (at_target && !changed) || (waited && (still_for >= o.settle_window_s || (camera_idle && !changed)));
        if settled {
            self.pending = None;
        }
        !settled
    }
}

/// A connected ONVIF PTZ camera. `Debug` never shows the password.
pub struct OnvifDriver {
    name: String,
    device_url: HttpUrl,
    ptz_url: HttpUrl,
    profile: String,
    soap: SoapClient,
    calibration: OnvifCalibration,
    limits: PtzLimits,
    options: OnvifOptions,
    clock: Arc<dyn Clock>,
    configuration: Option<PtzConfiguration>,
    settle: Settle,
    presets: Vec<Preset>,
}

impl fmt::Debug for OnvifDriver {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("OnvifDriver")
            .field("device_url", &self.device_url.to_string())
            .field("ptz_url", &self.ptz_url.to_string())
            .field("profile", &self.profile)
            .field("soap", &self.soap)
            .field("calibration", &self.calibration)
            .finish_non_exhaustive()
    }
}

fn driver_error(op: PtzOp, e: SoapError) -> DriverError {
    match e {
        SoapError::Http(HttpError::Timeout { after_s, .. }) => DriverError::Timeout { op, after_s },
        SoapError::Http(e @ HttpError::Io { .. }) => DriverError::Transport { op, detail: e.to_string() },
        SoapError::Http(e) => DriverError::Protocol { op, detail: e.to_string() },
        SoapError::Fault { code, reason, http_status } => {
            let hint = if http_status == 401 || code.contains("NotAuthorized") || reason.contains("not authorized") {
                " (check the user name and password)"
            } else {
                ""
            };
            DriverError::Rejected { op, reason: format!("{code}: {reason}{hint}") }
        }
        SoapError::Status { url, status } => {
            let what = if status == 401 { "unauthorized (check the user name and password)" } else { "refused" };
            DriverError::Rejected { op, reason: format!("HTTP {status} {what} at {url}") }
        }
        e @ (SoapError::Xml { .. } | SoapError::Shape { .. }) => DriverError::Protocol { op, detail: e.to_string() },
    }
}

/// A service address as announced, re-pointed at the host we reached the device on: cameras
/// behind NAT or with several interfaces announce addresses the client cannot reach.
fn service_url(announced: &str, device: &HttpUrl) -> Option<HttpUrl> {
    let mut u = HttpUrl::parse(announced).ok()?;
    if u.host != device.host {
        u.host = device.host.clone();
        if u.port == 80 {
            u.port = device.port;
        }
    }
    Some(u)
}

impl OnvifDriver {
    /// Connects to the camera whose device service is at `url` (`http://host[:port]`, path
    /// `/onvif/device_service` by default) and discovers its PTZ service and profile.
    pub fn connect(
        url: &str,
        credentials: Option<Credentials>,
        calibration: OnvifCalibration,
        options: OnvifOptions,
        clock: Arc<dyn Clock>,
    ) -> Result<Self, DriverError> {
        let op = PtzOp::Connect;
        calibration.validate().map_err(|e| DriverError::Protocol { op, detail: e.to_string() })?;
        let mut device_url = HttpUrl::parse(url).map_err(|e| DriverError::Protocol { op, detail: e.to_string() })?;
        if device_url.path == "/" {
            device_url.path = "/onvif/device_service".into();
        }
        let soap = SoapClient::new(credentials, options.timeout);
        let limits = calibration.limits();
        let mut d = Self {
            name: format!("onvif {}", device_url.authority()),
            ptz_url: device_url.clone(),
            device_url,
            profile: String::new(),
            soap,
            calibration,
            limits,
            options,
            clock,
            configuration: None,
            settle: Settle::default(),
            presets: Vec::new(),
        };
        d.sync_clock()?;
        let dev = d.device_url.clone();
        let urls = match d.call(op, &dev, &msg::get_services(), true, true) {
            Ok(a) if msg::service_urls(&a).ptz.is_some() => msg::service_urls(&a),
            Err(e) if e.is_transient() => return Err(e),
            _ => msg::service_urls(&d.call(op, &dev, &msg::get_capabilities(), true, true)?),
        };
        let ptz = urls.ptz.as_deref().and_then(|u| service_url(u, &dev));
        d.ptz_url = ptz.ok_or_else(|| DriverError::Rejected { op, reason: "the camera announces no PTZ service".into() })?;
        let media = urls.media.as_deref().and_then(|u| service_url(u, &dev)).unwrap_or_else(|| dev.clone());
        let profiles = msg::profiles(&d.call(op, &media, &msg::get_profiles(), true, true)?);
        let chosen = match &d.options.profile_token {
            Some(t) => profiles.iter().find(|p| &p.token == t).ok_or_else(|| DriverError::Rejected {
                op,
                reason: format!("no media profile {t:?} (the camera has {:?})", profiles.iter().map(|p| &p.token).collect::<Vec<_>>()),
            })?,
            None => profiles
                .iter()
                .find(|p| p.ptz.is_some())
                .or(profiles.first())
                .ok_or_else(|| DriverError::Protocol { op, detail: "GetProfiles returned no profile".into() })?,
        };
        d.profile = chosen.token.clone();
        d.configuration = chosen.ptz.clone();
        if d.configuration.as_ref().is_none_or(|c| c.pan_range.is_none()) {
            let ptz_url = d.ptz_url.clone();
            if let Ok(a) = d.call(op, &ptz_url, &msg::get_configurations(), true, true) {
                let token = d.configuration.as_ref().map(|c| c.token.clone());
                let cs = msg::configurations(&a);
                d.configuration = cs.iter().find(|c| Some(&c.token) == token.as_ref()).or(cs.first()).cloned().or(d.configuration);
            }
        }
        d.limits = d.narrow_limits();
        if let Some(space) = d.configuration.as_ref().and_then(|c| c.default_absolute_pan_tilt_space.as_deref()) {
            if space != msg::PAN_TILT_POSITION_GENERIC {
                tracing::info!(camera = %d.name, space, "default pan/tilt space is not the generic one; sending generic positions explicitly");
            }
        }
        tracing::debug!(camera = %d.name, profile = %d.profile, ptz = %d.ptz_url, "ONVIF PTZ connected");
        Ok(d)
    }

    /// Reads the camera clock so WS-Security timestamps are fresh in the camera's time.
    fn sync_clock(&mut self) -> Result<(), DriverError> {
        let dev = self.device_url.clone();
        match self.call(PtzOp::Connect, &dev, &msg::get_system_date_and_time(), true, false) {
            Ok(a) => {
                if let Some(t) = msg::system_time(&a) {
                    let now = std::time::SystemTime::now();
                    let offset = match t.duration_since(now) {
                        Ok(ahead) => ahead.as_secs_f64(),
                        Err(behind) => -behind.duration().as_secs_f64(),
                    };
                    // Whole seconds on the wire: ignore sub-second differences.
                    self.soap.set_clock_offset(if offset.abs() > 2.0 { offset } else { 0.0 });
                }
                Ok(())
            }
            Err(e) if e.is_transient() => Err(e),
            Err(_) => Ok(()), // the camera insists on auth even here: use our own clock
        }
    }

    /// The calibrated limits, narrowed to the PTZ configuration's generic ranges when it has them.
    fn narrow_limits(&self) -> PtzLimits {
        let mut l = self.calibration.limits();
        let Some(c) = &self.configuration else { return l };
        let deg = |g: Generic| self.calibration.to_pose(g);
        if let (Some((p0, p1)), PanRange::Limited { min_deg, max_deg }) = (c.pan_range, l.pan) {
            let (a, b) = (deg(Generic { pan: p0, tilt: 0.0, zoom: 0.0 }).pan_deg, deg(Generic { pan: p1, tilt: 0.0, zoom: 0.0 }).pan_deg);
            if p0 > -1.0 || p1 < 1.0 {
                l.pan = PanRange::Limited { min_deg: a.min(b).max(min_deg), max_deg: a.max(b).min(max_deg) };
            }
        }
        if let Some((t0, t1)) = c.tilt_range {
            let (a, b) = (deg(Generic { pan: 0.0, tilt: t0, zoom: 0.0 }).tilt_deg, deg(Generic { pan: 0.0, tilt: t1, zoom: 0.0 }).tilt_deg);
            l.tilt_min_deg = l.tilt_min_deg.max(a.min(b));
            l.tilt_max_deg = l.tilt_max_deg.min(a.max(b));
        }
        if let Some((z0, z1)) = c.zoom_range {
            l.zoom_min = l.zoom_min.max(deg(Generic { pan: 0.0, tilt: 0.0, zoom: z0.max(0.0) }).zoom);
            l.zoom_max = l.zoom_max.min(deg(Generic { pan: 0.0, tilt: 0.0, zoom: z1.min(1.0) }).zoom);
        }
        l
    }

    /// One SOAP call with the retry policy: `idempotent` calls are repeated on transient failures.
    fn call(&mut self, op: PtzOp, url: &HttpUrl, req: &Request, idempotent: bool, authenticated: bool) -> Result<Element, DriverError> {
        let attempts = 1 + if idempotent { self.options.retries } else { 0 };
        let mut last = None;
        for attempt in 0..attempts {
            if attempt > 0 {
                std::thread::sleep(self.options.retry_backoff);
            }
            match self.soap.call(url, &req.action, &req.body, authenticated) {
                Ok(el) => return Ok(el),
                Err(e) if e.is_transient() => {
                    tracing::debug!(camera = %self.name, %op, attempt, error = %e, "ONVIF call failed");
                    last = Some(e);
                }
                Err(e) => return Err(driver_error(op, e)),
            }
        }
        Err(driver_error(op, last.unwrap_or(SoapError::Shape { url: url.to_string(), what: "attempt (retries misconfigured)" })))
    }

    fn ptz_call(&mut self, op: PtzOp, req: Request, idempotent: bool) -> Result<Element, DriverError> {
        let url = self.ptz_url.clone();
        self.call(op, &url, &req, idempotent, true)
    }

    /// The media profile token in use.
    pub fn profile_token(&self) -> &str {
        &self.profile
    }

    pub fn calibration(&self) -> &OnvifCalibration {
        &self.calibration
    }

    /// The PTZ configuration read at connect time, if the camera gave one.
    pub fn configuration(&self) -> Option<&PtzConfiguration> {
        self.configuration.as_ref()
    }

    /// The raw GetStatus answer in generic units (for calibrating a camera by hand).
    pub fn status_generic(&mut self) -> Result<CameraStatus, DriverError> {
        self.read_status(PtzOp::Status)
    }

    /// GetStatus on behalf of `op` (errors name the operation the caller asked for).
    fn read_status(&mut self, op: PtzOp) -> Result<CameraStatus, DriverError> {
        let a = self.ptz_call(op, msg::get_status(&self.profile.clone()), true)?;
        msg::status(&a).map_err(|p| DriverError::Protocol { op, detail: format!("GetStatus: {p}") })
    }

    /// Moves by `delta` degrees / zoom factor *ratio* from where the camera is; not retried (a
    /// repeated relative move would go twice as far).
    pub fn move_relative(&mut self, dpan_deg: f64, dtilt_deg: f64, zoom_ratio: f64) -> Result<(), DriverError> {
        let op = PtzOp::MoveRelative;
        let here = self.read_status(op)?.position;
        let now = self.calibration.to_pose(here);
        let target = PtzPose::new(now.pan_deg + dpan_deg, now.tilt_deg + dtilt_deg, now.zoom * zoom_ratio);
        self.limits.check(op, &PtzPose { pan_deg: self.calibration.unwrap_pan(target.pan_deg), ..target })?;
        let (g0, g1) = (self.calibration.to_generic(&now), self.calibration.to_generic(&target));
        let delta = Generic { pan: g1.pan - g0.pan, tilt: g1.tilt - g0.tilt, zoom: g1.zoom - g0.zoom };
        let profile = self.profile.clone();
        self.ptz_call(op, msg::relative_move(&profile, delta, self.options.speed), false)?;
        self.settle.commanded(self.clock.now_s(), Some(PtzPose { pan_deg: wrap_deg(target.pan_deg), ..target }));
        Ok(())
    }

    /// Starts moving at a generic velocity (each −1..1) until [`PtzDriver::stop`] or `timeout`.
    pub fn move_continuous(&mut self, velocity: Generic, timeout: Option<Duration>) -> Result<(), DriverError> {
        let op = PtzOp::MoveContinuous;
        for (field, v) in [("pan_velocity", velocity.pan), ("tilt_velocity", velocity.tilt), ("zoom_velocity", velocity.zoom)] {
            if !v.is_finite() || !(-1.0..=1.0).contains(&v) {
                return Err(DriverError::OutOfRange { op, field, value: v, min: -1.0, max: 1.0 });
            }
        }
        let profile = self.profile.clone();
        self.ptz_call(op, msg::continuous_move(&profile, velocity, timeout), false)?;
        self.settle.commanded(self.clock.now_s(), None);
        Ok(())
    }

    /// The presets stored in the camera, with their poses when the camera reports them.
    pub fn presets(&mut self) -> Result<Vec<(Preset, Option<PtzPose>)>, DriverError> {
        let profile = self.profile.clone();
        let a = self.ptz_call(PtzOp::Preset, msg::get_presets(&profile), true)?;
        self.presets = msg::presets(&a);
        Ok(self.presets.iter().map(|p| (p.clone(), p.position.map(|g| self.calibration.to_pose(g)))).collect())
    }

    /// Starts a move to a stored preset.
    pub fn goto_preset(&mut self, token: &str) -> Result<(), DriverError> {
        let profile = self.profile.clone();
        self.ptz_call(PtzOp::Preset, msg::goto_preset(&profile, token, self.options.speed), true)?;
        let target = self.presets.iter().find(|p| p.token == token).and_then(|p| p.position).map(|g| self.calibration.to_pose(g));
        self.settle.commanded(self.clock.now_s(), target);
        Ok(())
    }

    /// Stores the current pose as a preset named `name`; returns its token.
    pub fn set_preset(&mut self, name: &str) -> Result<String, DriverError> {
        let op = PtzOp::Preset;
        let profile = self.profile.clone();
        let a = self.ptz_call(op, msg::set_preset(&profile, name), false)?;
        msg::preset_token(&a).ok_or_else(|| DriverError::Protocol { op, detail: "SetPresetResponse has no PresetToken".into() })
    }

    /// Makes the current pose the camera's home (refused by cameras with a fixed home).
    pub fn set_home_position(&mut self) -> Result<(), DriverError> {
        let profile = self.profile.clone();
        self.ptz_call(PtzOp::Preset, msg::set_home_position(&profile), true).map(|_| ())
    }
}

impl PtzDriver for OnvifDriver {
    fn name(&self) -> &str {
        &self.name
    }

    fn limits(&self) -> PtzLimits {
        self.limits
    }

    fn move_absolute(&mut self, target: PtzPose) -> Result<(), DriverError> {
        let op = PtzOp::MoveAbsolute;
        self.limits.check(op, &PtzPose { pan_deg: self.calibration.unwrap_pan(target.pan_deg), ..target })?;
        let g = self.calibration.to_generic(&target);
        let profile = self.profile.clone();
        self.ptz_call(op, msg::absolute_move(&profile, g, self.options.speed), true)?;
        self.settle.commanded(self.clock.now_s(), Some(PtzPose { pan_deg: wrap_deg(target.pan_deg), ..target }));
        Ok(())
    }

    fn stop(&mut self) -> Result<(), DriverError> {
        let profile = self.profile.clone();
        self.ptz_call(PtzOp::Stop, msg::stop(&profile), true)?;
        self.settle.commanded(self.clock.now_s(), None);
        Ok(())
    }

    fn status(&mut self) -> Result<PtzStatus, DriverError> {
        let cam = self.status_generic()?;
        let time_s = self.clock.now_s();
        let pose = self.calibration.to_pose(cam.position);
        let moving = self.settle.observe(time_s, pose, &cam, &self.options);
        Ok(PtzStatus { pose, moving, time_s })
    }

    fn home(&mut self) -> Result<(), DriverError> {
        let profile = self.profile.clone();
        self.ptz_call(PtzOp::Home, msg::goto_home_position(&profile, self.options.speed), true)?;
        self.settle.commanded(self.clock.now_s(), None);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn calib() -> OnvifCalibration {
        OnvifCalibration { pan_min_deg: -170.0, pan_max_deg: 170.0, tilt_min_deg: -90.0, tilt_max_deg: 30.0, zoom_max: 4.0, zoom_points: vec![] }
    }

    #[test]
    fn calibration_maps_generic_to_degrees_and_back() {
        let c = calib();
        let p = c.to_pose(Generic { pan: 0.5, tilt: 0.0, zoom: 0.5 });
        assert!((p.pan_deg - 85.0).abs() < 1e-9 && (p.tilt_deg + 30.0).abs() < 1e-9 && (p.zoom - 2.5).abs() < 1e-9, "{p:?}");
        let g = c.to_generic(&PtzPose::new(-170.0, 30.0, 1.0));
        assert_eq!(g, Generic { pan: -1.0, tilt: 1.0, zoom: 0.0 });
        for g in [Generic { pan: -0.3, tilt: 0.7, zoom: 0.9 }, Generic { pan: 1.0, tilt: -1.0, zoom: 0.0 }] {
            let back = c.to_generic(&c.to_pose(g));
            assert!((back.pan - g.pan).abs() < 1e-12 && (back.tilt - g.tilt).abs() < 1e-12 && (back.zoom - g.zoom).abs() < 1e-12);
        }
        // A reversed pan axis and a 0..350° camera (wrapped on output, unwrapped on input).
        let r = OnvifCalibration { pan_min_deg: 350.0, pan_max_deg: 0.0, ..calib() };
        assert!((r.to_pose(Generic { pan: -1.0, tilt: 0.0, zoom: 0.0 }).pan_deg + 10.0).abs() < 1e-9);
        assert!((r.to_generic(&PtzPose::new(-10.0, 0.0, 1.0)).pan + 1.0).abs() < 1e-12);
        // A measured zoom curve.
        let z = OnvifCalibration { zoom_max: 30.0, zoom_points: vec![[0.0, 1.0], [0.5, 4.0], [1.0, 30.0]], ..calib() };
        z.validate().unwrap();
        assert!((z.to_pose(Generic { pan: 0.0, tilt: 0.0, zoom: 0.25 }).zoom - 2.5).abs() < 1e-9);
        assert!((z.to_generic(&PtzPose::new(0.0, 0.0, 17.0)).zoom - 0.75).abs() < 1e-9);
    }

    #[test]
    fn calibration_validation_names_the_field() {
        let err = |c: OnvifCalibration| match c.validate() {
            Err(CalibrationError::Invalid { field, .. }) => field,
            Ok(()) => panic!("{c:?} accepted"),
        };
        assert_eq!(err(OnvifCalibration { zoom_max: 0.5, ..calib() }), "zoom_max");
        assert_eq!(err(OnvifCalibration { tilt_max_deg: -90.0, ..calib() }), "tilt_max_deg");
        assert_eq!(err(OnvifCalibration { pan_max_deg: f64::NAN, ..calib() }), "pan_max_deg");
        assert_eq!(err(OnvifCalibration { pan_min_deg: -200.0, pan_max_deg: 200.0, ..calib() }), "pan_max_deg");
        assert_eq!(err(OnvifCalibration { zoom_points: vec![[0.0, 1.0], [0.5, 0.9], [1.0, 4.0]], ..calib() }), "zoom_points");
        assert_eq!(err(OnvifCalibration { zoom_points: vec![[0.0, 1.0], [1.0, 5.0]], ..calib() }), "zoom_max");
        let l = calib().limits();
        assert_eq!((l.pan, l.tilt_min_deg, l.tilt_max_deg, l.zoom_min, l.zoom_max), (PanRange::Limited { min_deg: -170.0, max_deg: 170.0 }, -90.0, 30.0, 1.0, 4.0));
        let toml_text = "pan_min_deg = -170.0\npan_max_deg = 170.0\ntilt_min_deg = -90.0\ntilt_max_deg = 30.0\nzoom_max = 4.0\nbogus = 1\n";
        let e = toml::from_str::<OnvifCalibration>(toml_text).unwrap_err();
        assert!(e.to_string().contains("bogus"), "{e}");
    }

    fn cam(pt: MoveState) -> CameraStatus {
        CameraStatus { position: Generic { pan: 0.0, tilt: 0.0, zoom: 0.0 }, pan_tilt: pt, zoom: pt, utc_time: None }
    }

    #[test]
    fn settles_at_the_target_or_when_the_position_stops_changing() {
        let o = OnvifOptions::default();
        let w = o.settle_window_s;
        let p = |pan: f64| PtzPose::new(pan, 0.0, 1.0);
        let mut s = Settle::default();
        assert!(!s.observe(0.0, p(0.0), &cam(MoveState::Unknown), &o), "never commanded, still");
        // A move to 10°: moving until the camera reports the target, MoveStatus notwithstanding.
        s.commanded(1.0, Some(p(10.0)));
        assert!(s.observe(1.05, p(0.0), &cam(MoveState::Idle), &o), "not started yet is not settled");
        assert!(s.observe(1.2, p(4.0), &cam(MoveState::Moving), &o));
        assert!(s.observe(1.4, p(9.9), &cam(MoveState::Moving), &o), "within tolerance but still moving");
        assert!(!s.observe(1.45, p(9.9), &cam(MoveState::Moving), &o), "at the target and still: settled");
        assert!(!s.observe(1.5, p(9.9), &cam(MoveState::Moving), &o), "stays settled");
        // A camera that stops short (blocked, or a stop) and says MOVING for ever: settled once its
        // position has not changed for the window.
        s.commanded(2.0, Some(p(50.0)));
        assert!(s.observe(2.1, p(20.0), &cam(MoveState::Moving), &o));
        assert!(s.observe(2.1 + w * 0.9, p(20.0), &cam(MoveState::Moving), &o));
        assert!(!s.observe(2.1 + w * 1.01, p(20.0), &cam(MoveState::Moving), &o));
        // A camera that reports IDLE and does not move: settled after the window since the command.
        s.commanded(5.0, None);
        assert!(s.observe(5.0 + w * 0.5, p(20.0), &cam(MoveState::Idle), &o));
        assert!(!s.observe(5.0 + w * 1.01, p(20.0), &cam(MoveState::Idle), &o));
        // Slow drift below the per-poll threshold still accumulates into "changed".
        s.commanded(10.0, None);
        let mut t = 10.0;
        let mut pan = 20.0;
        let mut moving = true;
        for _ in 0..40 {
            t += 0.02;
            pan += 0.015;
            moving &= s.observe(t, p(pan), &cam(MoveState::Unknown), &o);
        }
        assert!(moving, "a camera creeping at 0.75°/s was judged settled");
        // Someone else moving the camera shows as moving.
        let mut s = Settle::default();
        s.observe(0.0, p(0.0), &cam(MoveState::Unknown), &o);
        assert!(s.observe(0.1, p(3.0), &cam(MoveState::Unknown), &o));
        assert!(!s.observe(0.2, p(3.0), &cam(MoveState::Unknown), &o));
    }

    #[test]
    fn errors_map_to_driver_errors_naming_the_op() {
        let t = driver_error(PtzOp::Status, SoapError::Http(HttpError::Timeout { addr: "a".into(), after_s: 0.5 }));
        assert_eq!(t, DriverError::Timeout { op: PtzOp::Status, after_s: 0.5 });
        let f = driver_error(
            PtzOp::MoveAbsolute,
            SoapError::Fault { code: "ter:InvalidPosition".into(), reason: "out of bounds".into(), http_status: 400 },
        );
        assert_eq!(f, DriverError::Rejected { op: PtzOp::MoveAbsolute, reason: "ter:InvalidPosition: out of bounds".into() });
        let a = driver_error(PtzOp::Home, SoapError::Status { url: "u".into(), status: 401 });
        assert!(matches!(&a, DriverError::Rejected { reason, .. } if reason.contains("password")), "{a}");
        let c = driver_error(PtzOp::Stop, SoapError::Http(HttpError::Io { addr: "a".into(), detail: "reset".into() }));
        assert!(matches!(c, DriverError::Transport { op: PtzOp::Stop, .. }) && c.is_transient());
    }

    #[test]
    fn service_urls_are_re_pointed_at_the_reachable_host() {
        let dev = HttpUrl::parse("http://127.0.0.1:8999/onvif/device_service").unwrap();
        assert_eq!(service_url("http://192.168.1.64/onvif/PTZ", &dev).unwrap().to_string(), "http://127.0.0.1:8999/onvif/PTZ");
        assert_eq!(service_url("http://10.1.1.1:8080/p", &dev).unwrap().to_string(), "http://127.0.0.1:8080/p");
        assert_eq!(service_url("http://127.0.0.1:8999/p", &dev).unwrap().port, 8999);
    }
}
