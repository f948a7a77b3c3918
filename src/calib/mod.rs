//! Calibration on the simulated site, the installer's way: the spatial-mapping LUT samples
//! ([`grid`]) and the zoom-law samples ([`zoom`]).
//!
//! Both drive the simulated PTZ through the [`PtzDriver`] trait (a [`SimPtzDriver`] on a
//! [`SimClock`]) and look at the PTZ *images*, exactly as a helper program would drive a real
//! camera; the simulator's geometry is used only where an installer would use a tape measure or
//! the omni image (where a grid pixel lies on the ground), and by `lut check` to score the result.

pub mod grid;
pub mod zoom;

use crate::clock::SimClock;
use crate::driver::sim::{PtzMechanics, SimPtzDriver};
use crate::driver::{DriverError, PtzDriver, PtzPose, PtzStatus};
use crate::image::BgrImage;
use crate::sim::{SimError, Simulator};
use std::sync::{Arc, Mutex};
use thiserror::Error;

/// Errors of the calibration runs.
#[derive(Debug, Error)]
pub enum CalibError {
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The PTZ refused or failed a command (names the operation).
    #[error("calibration: {0}")]
    Driver(#[from] DriverError),
    #[error("calibration: the PTZ did not settle within {limit_s} s of simulated time after a move to {pose:?}")]
    NoSettle { pose: PtzPose, limit_s: f64 },
    #[error("calibration: invalid parameter {name}: {reason}")]
    Param { name: &'static str, reason: String },
    #[error("calibration: {0}")]
    Lut(#[from] crate::mapping::lut::LutError),
    #[error("calibration: {0}")]
    Zoom(#[from] crate::mapping::zoom::ZoomError),
    #[error("calibration: {0}")]
    Foreground(#[from] crate::ptz::foreground::ForegroundError),
}

/// The simulated site with its PTZ behind the driver trait, advanced in lockstep one frame period
/// at a time: what a calibration helper sees of a real camera (commands, status, frames).
pub struct SimPtzSession {
    pub sim: Simulator,
    pub clock: SimClock,
    pub driver: SimPtzDriver,
    mech: Arc<Mutex<PtzMechanics>>,
    frame: BgrImage,
    /// Frames rendered so far (the cost of a calibration).
    pub renders: u64,
}

impl SimPtzSession {
    /// Wraps a simulator; the PTZ starts at the scenario's home pose with its dynamics.
    pub fn new(sim: Simulator) -> Result<Self, CalibError> {
        let clock = SimClock::new(sim.time_s());
        let driver = SimPtzDriver::builder(clock.clone())
            .dynamics(sim.scenario().ptz_dynamics())
            .home(sim.ptz_home())
            .build()
            .map_err(SimError::from)?;
        let mech = driver.mechanics_handle();
        Ok(Self { sim, clock, driver, mech, frame: BgrImage::new(0, 0), renders: 0 })
    }

    /// Advances the world and the clock by one frame period.
    pub fn step(&mut self) {
        self.sim.step();
        self.clock.set(self.sim.time_s());
    }

    /// Commands a move and steps frames until the driver reports it settled.
    pub fn goto(&mut self, pose: PtzPose) -> Result<PtzStatus, CalibError> {
        self.driver.move_absolute(pose)?;
        let limit_s = 30.0;
        let t0 = self.sim.time_s();
        loop {
            self.step();
            let st = self.driver.status()?;
            if !st.moving {
                return Ok(st);
            }
            if self.sim.time_s() - t0 > limit_s {
                return Err(CalibError::NoSettle { pose, limit_s });
            }
        }
    }

    /// Renders the PTZ frame of the current instant at the pose the mechanics are in.
    pub fn render_ptz(&mut self) -> &BgrImage {
        let (open, close) = {
            let mut m = self.mech.lock().unwrap_or_else(|e| e.into_inner());
            self.sim.exposure_poses(&mut m)
        };
        self.sim.render_ptz(open, close, &mut self.frame);
        self.renders += 1;
        &self.frame
    }

    /// The last rendered PTZ frame.
    pub fn frame(&self) -> &BgrImage {
        &self.frame
    }
}

/// The installer's pinhole model of the PTZ (from its data sheet: image size and horizontal field
/// of view at 1x): the pan/tilt that brings image point `px` of a frame taken at `pose` to the
/// image centre. Exact for a pan-tilt head without roll; used to turn a marker's pixel offset into
/// a pose correction.
pub fn pose_centring(pose: PtzPose, px: crate::geom::Point2, width: usize, height: usize, hfov_1x_deg: f64) -> (f64, f64) {
    let f = (width as f64 / 2.0) / (hfov_1x_deg.to_radians() / 2.0).tan() * pose.zoom;
    let (cx, cy) = ((px.x - width as f64 / 2.0) / f, (px.y - height as f64 / 2.0) / f);
    let (p, t) = (pose.pan_deg.to_radians(), pose.tilt_deg.to_radians());
    // Head frame: pan p clockwise from above, tilt t up; forward, right (horizontal), down.
    let fwd = [t.cos() * p.cos(), -t.cos() * p.sin(), t.sin()];
    let right = [-p.sin(), -p.cos(), 0.0];
    let down = [
        fwd[1] * right[2] - fwd[2] * right[1],
        fwd[2] * right[0] - fwd[0] * right[2],
        fwd[0] * right[1] - fwd[1] * right[0],
    ];
    let d: Vec<f64> = (0..3).map(|k| fwd[k] + cx * right[k] + cy * down[k]).collect();
    let pan = (-d[1]).atan2(d[0]).to_degrees();
    let tilt = d[2].atan2((d[0] * d[0] + d[1] * d[1]).sqrt()).to_degrees();
    (crate::geom::wrap_deg(pan), tilt)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Point2;
    use crate::sim::camera::PtzRig;
    use nalgebra::Vector3;

    #[test]
    fn centring_matches_the_simulated_camera() {
        let rig = PtzRig { position: Vector3::new(1.5, 13.0, 4.5), pan_zero_azimuth_deg: 90.0, hfov_deg: 55.0, width: 1024, height: 768, zoom_min: 1.0, zoom_max: 24.0 };
        let pose = PtzPose::new(-30.0, -20.0, 3.0);
        let cam = rig.camera(pose);
        for px in [Point2::new(100.0, 700.0), Point2::new(900.5, 20.0), Point2::new(512.0, 384.0)] {
            let (pan, tilt) = pose_centring(pose, px, 1024, 768, 55.0);
            let target = cam.position + cam.unproject(px) * 20.0;
            let (tp, tt) = rig.aim(&target);
            assert!((pan - tp).abs() < 1e-9 && (tilt - tt).abs() < 1e-9, "{px:?}: {pan},{tilt} vs {tp},{tt}");
        }
    }
}
