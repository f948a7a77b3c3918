//! The simulated site's omni camera as a [`FrameSource`] (what the omni loop rendered itself
//! before sources existed): clocked at the scenario's rate, with ground truth.

use super::{CameraHealth, CameraState, FrameInfo, FrameSource, Next, SourceError};
use crate::image::BgrImage;
use crate::sim::truth::FrameTruth;
use crate::sim::Simulator;

/// Renders the omni view of one [`Simulator`]; never fails, never ends.
pub struct SimSource {
    sim: Simulator,
    frames: u64,
}

impl SimSource {
    pub fn new(sim: Simulator) -> Self {
        Self { sim, frames: 0 }
    }
}

impl FrameSource for SimSource {
    fn clocked_fps(&self) -> Option<f64> {
        Some(self.sim.fps())
    }

    /// Steps the world to frame `want` (or renders the current frame again when `want` is behind
    /// it: the simulator cannot go back).
    fn next_frame(&mut self, want: u64, out: &mut BgrImage) -> Result<Next, SourceError> {
        while self.sim.frame_index() < want {
            self.sim.step();
        }
        self.sim.render_omni(out);
        self.frames += 1;
        Ok(Next::Frame(FrameInfo { index: self.sim.frame_index(), t_s: self.sim.time_s() }))
    }

    fn describe(&self) -> String {
        "simulator".into()
    }

    fn health(&self) -> CameraHealth {
        let state = if self.frames > 0 { CameraState::Up } else { CameraState::Connecting { attempt: 1 } };
        CameraHealth { source: self.describe(), state, ..Default::default() }
    }

    fn truth(&self) -> Option<FrameTruth> {
        Some(self.sim.truth())
    }
}
