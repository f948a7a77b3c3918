//! The PTZ driver trait and its implementations.
//!
//! A driver is *transport*: it moves one camera and reports where it is. Policy (what to look at,
//! when) lives in `ptz`. The trait is synchronous on purpose: the PTZ actor owns its driver on its
//! own thread, and real drivers bound every call with a timeout ([`DriverError::Timeout`]).
//!
//! Commands outside [`PtzLimits`] are rejected with [`DriverError::OutOfRange`], never silently
//! clamped: a clamped pose would point the camera somewhere the caller did not ask for, and the
//! caller (the LUT / zoom law) is the one that can decide what to do instead.

pub mod http;
pub mod onvif;
pub mod onvif_msg;
pub mod reconnect;
pub mod sim;
pub mod soap;
pub mod wsse;
pub mod xml;

use serde::{Deserialize, Serialize};
use std::fmt;
use thiserror::Error;

/// A PTZ pose in hybridcam's units: pan and tilt in degrees (pan clockwise seen from above, tilt up,
/// 0 = horizontal), zoom as a magnification factor (1 = widest).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PtzPose {
    pub pan_deg: f64,
    pub tilt_deg: f64,
    pub zoom: f64,
}

impl PtzPose {
    pub fn new(pan_deg: f64, tilt_deg: f64, zoom: f64) -> Self {
        Self { pan_deg, tilt_deg, zoom }
    }

    /// True when `other` is within `tol_deg` in pan (the short way round) and tilt, and within
    /// `zoom_rel_tol` relative difference in zoom.
    pub fn approx_eq(&self, other: &PtzPose, tol_deg: f64, zoom_rel_tol: f64) -> bool {
        crate::geom::angle_diff_deg(self.pan_deg, other.pan_deg).abs() <= tol_deg
            && (self.tilt_deg - other.tilt_deg).abs() <= tol_deg
            && (self.zoom - other.zoom).abs() <= zoom_rel_tol * other.zoom.abs().max(f64::MIN_POSITIVE)
    }
}

/// What the driver reports about the camera at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PtzStatus {
    /// Current pose; pan wrapped to (−180, 180].
    pub pose: PtzPose,
    /// True from the moment a move is accepted until the camera has settled (including the command
    /// latency before it starts): frames taken meanwhile are not to be trusted as still frames.
    pub moving: bool,
    /// When the pose was valid, seconds since the run started.
    pub time_s: f64,
}

/// Pan range of a camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum PanRange {
    /// Endless rotation: any finite pan is accepted (and wrapped to (−180, 180]).
    Continuous,
    /// A mechanical range in degrees, `min_deg ≤ pan ≤ max_deg`.
    Limited { min_deg: f64, max_deg: f64 },
}

/// The poses a camera accepts. Checked by [`PtzLimits::check`] before any command is sent.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PtzLimits {
    pub pan: PanRange,
    pub tilt_min_deg: f64,
    pub tilt_max_deg: f64,
    pub zoom_min: f64,
    pub zoom_max: f64,
}

impl PtzLimits {
    /// Rejects a non-finite or out-of-range pose with [`DriverError::OutOfRange`] naming the field.
    pub fn check(&self, op: PtzOp, pose: &PtzPose) -> Result<(), DriverError> {
        let (pan_min, pan_max) = match self.pan {
            PanRange::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
            PanRange::Limited { min_deg, max_deg } => (min_deg, max_deg),
        };
        let fields = [
            ("pan_deg", pose.pan_deg, pan_min, pan_max),
            ("tilt_deg", pose.tilt_deg, self.tilt_min_deg, self.tilt_max_deg),
            ("zoom", pose.zoom, self.zoom_min, self.zoom_max),
        ];
        for (field, value, min, max) in fields {
            // `contains` is false for NaN bounds too, which must be rejected as well.
            if !value.is_finite() || !(min..=max).contains(&value) {
                return Err(DriverError::OutOfRange { op, field, value, min, max });
            }
        }
        Ok(())
    }
}

/// The driver operation an error belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PtzOp {
    Connect,
    MoveAbsolute,
    Stop,
    Status,
    Home,
    /// ONVIF RelativeMove (driver-specific, outside the trait).
    MoveRelative,
    /// ONVIF ContinuousMove (driver-specific, outside the trait).
    MoveContinuous,
    /// Listing, going to or storing presets and the home position.
    Preset,
}

impl fmt::Display for PtzOp {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            PtzOp::Connect => "connect",
            PtzOp::MoveAbsolute => "move_absolute",
            PtzOp::Stop => "stop",
            PtzOp::Status => "status",
            PtzOp::Home => "home",
            PtzOp::MoveRelative => "move_relative",
            PtzOp::MoveContinuous => "move_continuous",
            PtzOp::Preset => "preset",
        })
    }
}

/// Everything a PTZ driver can fail with. Every message names the operation and the problem.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum DriverError {
    /// The camera did not answer in time; the command may or may not have taken effect.
    #[error("PTZ {op}: no answer after {after_s:.2} s")]
    Timeout { op: PtzOp, after_s: f64 },
    /// The camera answered and refused the command (busy, locked by another user, …).
    #[error("PTZ {op}: rejected by the camera: {reason}")]
    Rejected { op: PtzOp, reason: String },
    /// The connection failed (socket, HTTP) — worth a reconnect.
    #[error("PTZ {op}: transport error: {detail}")]
    Transport { op: PtzOp, detail: String },
    /// The command asked for a pose outside [`PtzLimits`]; nothing was sent.
    #[error("PTZ {op}: {field} = {value} is outside [{min}, {max}]")]
    OutOfRange { op: PtzOp, field: &'static str, value: f64, min: f64, max: f64 },
    /// No session with the camera (never connected or connection dropped).
    #[error("PTZ {op}: not connected")]
    NotConnected { op: PtzOp },
    /// The camera answered with something the driver cannot understand.
    #[error("PTZ {op}: protocol error: {detail}")]
    Protocol { op: PtzOp, detail: String },
}

impl DriverError {
    /// The operation that failed.
    pub fn op(&self) -> PtzOp {
        match self {
            DriverError::Timeout { op, .. }
            | DriverError::Rejected { op, .. }
            | DriverError::Transport { op, .. }
            | DriverError::OutOfRange { op, .. }
            | DriverError::NotConnected { op }
            | DriverError::Protocol { op, .. } => *op,
        }
    }

    /// True for failures a retry may fix (timeouts, transport); false for commands that will fail
    /// again unchanged (out of range, rejected, protocol).
    pub fn is_transient(&self) -> bool {
        matches!(
            self,
            DriverError::Timeout { .. } | DriverError::Transport { .. } | DriverError::NotConnected { .. }
        )
    }
}

/// One PTZ camera. Synchronous: the PTZ actor owns the driver on its own thread.
pub trait PtzDriver: Send {
    /// A short name for logs and the dashboard ("sim", "onvif 10.0.0.5").
    fn name(&self) -> &str;
    /// The poses this camera accepts.
    fn limits(&self) -> PtzLimits;
    /// Starts a move to `target` and returns once the camera accepted it (not when it arrives).
    /// Poses outside [`PtzDriver::limits`] fail with [`DriverError::OutOfRange`]; pan moves the
    /// short way round on a continuous-pan camera.
    fn move_absolute(&mut self, target: PtzPose) -> Result<(), DriverError>;
    /// Stops any motion where the camera is (decelerating as the mechanics must).
    fn stop(&mut self) -> Result<(), DriverError>;
    /// The current pose and whether the camera is still moving.
    fn status(&mut self) -> Result<PtzStatus, DriverError>;
    /// Starts a move to the camera's home pose.
    fn home(&mut self) -> Result<(), DriverError>;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> PtzLimits {
        PtzLimits { pan: PanRange::Continuous, tilt_min_deg: -90.0, tilt_max_deg: 30.0, zoom_min: 1.0, zoom_max: 24.0 }
    }

    #[test]
    fn limits_reject_out_of_range_and_nan_naming_the_field() {
        let l = limits();
        assert!(l.check(PtzOp::MoveAbsolute, &PtzPose::new(370.0, -90.0, 24.0)).is_ok());
        let e = l.check(PtzOp::MoveAbsolute, &PtzPose::new(0.0, 45.0, 2.0)).unwrap_err();
        assert_eq!(
            e,
            DriverError::OutOfRange { op: PtzOp::MoveAbsolute, field: "tilt_deg", value: 45.0, min: -90.0, max: 30.0 }
        );
        assert_eq!(e.to_string(), "PTZ move_absolute: tilt_deg = 45 is outside [-90, 30]");
        let e = l.check(PtzOp::Home, &PtzPose::new(f64::NAN, 0.0, 2.0)).unwrap_err();
        assert!(matches!(e, DriverError::OutOfRange { field: "pan_deg", .. }));
        let e = l.check(PtzOp::Home, &PtzPose::new(0.0, 0.0, 0.5)).unwrap_err();
        assert!(matches!(e, DriverError::OutOfRange { field: "zoom", .. }));
        let lim = PtzLimits { pan: PanRange::Limited { min_deg: -170.0, max_deg: 170.0 }, ..l };
        assert!(lim.check(PtzOp::MoveAbsolute, &PtzPose::new(175.0, 0.0, 1.0)).is_err());
    }

    #[test]
    fn pose_approx_eq_uses_short_pan_difference() {
        let a = PtzPose::new(179.5, 0.0, 10.0);
        assert!(a.approx_eq(&PtzPose::new(-179.8, 0.1, 10.1), 1.0, 0.02));
        assert!(!a.approx_eq(&PtzPose::new(-178.0, 0.0, 10.0), 1.0, 0.02));
        assert!(!a.approx_eq(&PtzPose::new(179.5, 0.0, 11.0), 1.0, 0.02));
    }
}
