//! The PTZ driver trait and its implementations.

use serde::{Deserialize, Serialize};

/// A PTZ pose in hybridcam's units: pan and tilt in degrees (pan clockwise seen from above, tilt up,
/// 0 = horizontal), zoom as a magnification factor (1 = widest).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PtzPose {
    pub pan_deg: f64,
    pub tilt_deg: f64,
    pub zoom: f64,
}
