//! Running the system on the simulated site in lockstep: render a frame, process it, compare with
//! the simulator's ground truth, as fast as the machine allows (no real clock involved).
//!
//! Two uses: [`dataset`] extracts labelled training samples for the kNN from the omni loop's own
//! blobs (so training sees exactly what classification will see), and [`omni_eval`] scores the
//! whole omni loop (tracking, counting, classification) for `hybridcam eval`.

pub mod dataset;
pub mod hybrid_eval;
pub mod omni_eval;
pub mod ptz_dataset;
pub mod report;

use crate::omni::pipeline::OmniConfig;
use crate::sim::{SimError, Simulator};
use thiserror::Error;

/// Errors of lockstep runs.
#[derive(Debug, Error)]
pub enum LockstepError {
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error("omni loop: {0}")]
    Omni(#[from] crate::omni::pipeline::OmniError),
    #[error("omni blobs: {0}")]
    Blobs(#[from] crate::omni::blobs::BlobError),
    #[error("ABL: {0}")]
    Abl(#[from] crate::omni::abl::AblError),
    #[error("scoring: {0}")]
    Eval(#[from] crate::eval::EvalError),
    #[error("PTZ loop: {0}")]
    PtzLoop(#[from] crate::ptz::pipeline::PtzLoopError),
    #[error("{what}: {reason}")]
    Invalid { what: &'static str, reason: String },
}

/// The omni loop's configuration for a simulated site: the calibration values (fisheye centre,
/// road-normal direction) come from the site, as an installer would measure them.
pub fn omni_config_for(sim: &Simulator) -> OmniConfig {
    let s = sim.scenario();
    let mut cfg = OmniConfig::for_size(s.omni.width as usize, s.omni.height as usize);
    cfg.center = sim.omni_center();
    cfg.road_normal_deg = sim.road_normal_deg();
    cfg
}

/// Number of frames in `seconds` of a scenario (at least 1).
pub fn frames_for(sim: &Simulator, seconds: f64) -> Result<u64, LockstepError> {
    if !(seconds.is_finite() && seconds > 0.0) {
        return Err(LockstepError::Invalid { what: "seconds", reason: format!("{seconds} must be a positive number") });
    }
    Ok(((seconds * sim.fps()).round() as u64).max(1))
}
