//! `hybridcam bench ptz`: times the PTZ loop's per-frame work (MOG2 → largest blob → crop → HOG
//! → SVM, both SVMs and the H/W decider as [`super::pipeline::PtzPipeline`] does for its hybrid
//! votes) on simulated 1024x768 PTZ frames, one thread, beside a baseline measured in the same
//! run: the same loop with MOG2 at full resolution (what a plain OpenCV program does).
//!
//! Frames: the default scenario's PTZ at its home pose (still, so MOG2 runs on every frame),
//! rendered before timing and played forwards then backwards so the loop has no jump.

use crate::classify::svm::{PtzClassifier, PtzExtractors, PtzRoute};
use crate::classify::ClassifyError;
use crate::classify::crop_fast::WindowCropper;
use crate::classify::hog::{crop_window_mat, gray_crop, gray_mat, HogBackend};
use crate::image::{BgrImage, GrayImage};
use crate::geom::Rect;
use crate::ptz::foreground::{ForegroundError, ForegroundParams, ForegroundResult, PtzForeground};
use crate::sim::scenario::Scenario;
use crate::sim::{SimError, Simulator};
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};
use thiserror::Error;

/// Errors of the PTZ benchmark.
#[derive(Debug, Error)]
pub enum PtzBenchError {
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Foreground(#[from] ForegroundError),
    #[error(transparent)]
    Classify(#[from] ClassifyError),
    #[error("bench ptz: OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
}

/// What `bench ptz --json` prints.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PtzBenchReport {
    pub width: usize,
    pub height: usize,
    pub frames: usize,
    pub fps: f64,
    pub ms_per_frame: f64,
    /// Milliseconds per frame per stage: mog2 (shrink + MOG2 + opening + components), crop
    /// (both windows cut from the colour frame), hog (both windows), svm (decider + both SVMs).
    pub stages: BTreeMap<String, f64>,
    /// Frames whose largest blob was classified.
    pub classified_frames: usize,
    /// Crop + HOG + SVM per classified blob (both routes), ms.
    pub ms_per_crop: f64,
    /// The same loop with MOG2 at full resolution.
    pub baseline_fps: f64,
    pub baseline_ms_per_frame: f64,
    pub baseline_classified_frames: usize,
    pub speedup: f64,
    /// Our loop with OpenCV's HOG instead of ours (the HOG baseline), same frames.
    pub opencv_hog_fps: f64,
    pub opencv_hog_ms_per_crop: f64,
    /// Our loop with the reference crop (grey region copy, OpenCV pad + resize) instead of the
    /// fused one (the crop baseline), same frames.
    pub opencv_crop_fps: f64,
    pub opencv_crop_ms_per_crop: f64,
}

/// How the loop cuts the HOG windows out of the colour frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CropPath {
    /// [`WindowCropper`]: one pass from the colour frame.
    Fused,
    /// [`gray_crop`] then [`crop_window_mat`] (OpenCV's `copyMakeBorder` + `resize`).
    OpenCv,
}

/// `n` still PTZ frames of the scenario at its home pose (after `skip_s` of traffic).
pub fn ptz_frames(scenario: Scenario, n: usize, skip_s: f64) -> Result<Vec<BgrImage>, PtzBenchError> {
    let mut sim = Simulator::new(scenario)?;
    for _ in 0..(skip_s * sim.fps()).round() as u64 {
        sim.step();
    }
    let home = sim.ptz_home();
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let mut f = BgrImage::new(0, 0);
        sim.render_ptz(home, home, &mut f);
        out.push(f);
        sim.step();
    }
    Ok(out)
}

/// The timed loop: one per configuration, state kept across frames as in the PTZ loop.
pub struct PtzFrameLoop<'m> {
    fg: PtzForeground,
    ex: PtzExtractors,
    models: &'m PtzClassifier,
    path: CropPath,
    cropper: WindowCropper,
    grey: GrayImage,
    /// Time per stage: mog2, crop, hog, svm.
    pub times: [Duration; 4],
    pub classified: usize,
}

impl<'m> PtzFrameLoop<'m> {
    pub fn new(params: ForegroundParams, models: &'m PtzClassifier) -> Result<Self, PtzBenchError> {
        Self::with_hog(params, models, HogBackend::Ours)
    }

    /// With the HOG of `hog` (OpenCV's for the HOG baseline).
    pub fn with_hog(params: ForegroundParams, models: &'m PtzClassifier, hog: HogBackend) -> Result<Self, PtzBenchError> {
        Self::with_paths(params, models, hog, CropPath::Fused)
    }

    /// With the HOG of `hog` and the crop of `path`.
    pub fn with_paths(params: ForegroundParams, models: &'m PtzClassifier, hog: HogBackend, path: CropPath) -> Result<Self, PtzBenchError> {
        Ok(Self {
            fg: PtzForeground::new(params)?,
            ex: PtzExtractors::with_backend(hog)?,
            models,
            path,
            cropper: WindowCropper::new(),
            grey: GrayImage::new(0, 0),
            times: [Duration::ZERO; 4],
            classified: 0,
        })
    }

    /// One still frame; returns the classes the two SVMs gave its largest blob, if any.
    pub fn process(&mut self, frame: &BgrImage) -> Result<Option<[crate::class::ObjectClass; 2]>, PtzBenchError> {
        let t0 = Instant::now();
        let r = self.fg.feed(frame, false)?;
        let t1 = Instant::now();
        self.times[0] += t1 - t0;
        let ForegroundResult::Ready { blob: Some(b) } = r else { return Ok(None) };
        let (mut crop_t, mut hog_t) = (Duration::ZERO, Duration::ZERO);
        // The reference converts the region both windows read once, as the loop used to.
        let local = match self.path {
            CropPath::Fused => b.bbox,
            CropPath::OpenCv => {
                let windows = [PtzRoute::PedestrianMotorcycle.window(), PtzRoute::CarVan.window()];
                let local = gray_crop(frame, b.bbox, &windows, &mut self.grey)?;
                crop_t += t1.elapsed();
                local
            }
        };
        let pm = self.window_hog(frame, local, PtzRoute::PedestrianMotorcycle, &mut crop_t, &mut hog_t)?;
        let cv = self.window_hog(frame, local, PtzRoute::CarVan, &mut crop_t, &mut hog_t)?;
        let t3 = Instant::now();
        let _route = self.models.decider.route(b.bbox.h / b.bbox.w.max(1e-9));
        let a = self.models.pedestrian_motorcycle.predict(&pm)?.0;
        let c = self.models.car_van.predict(&cv)?.0;
        let t4 = Instant::now();
        self.times[1] += crop_t;
        self.times[2] += hog_t;
        self.times[3] += t4 - t3;
        self.classified += 1;
        Ok(Some([a, c]))
    }

    /// `route`'s descriptor of `bbox` (for [`CropPath::OpenCv`] in the grey region's pixels),
    /// adding the crop's and the HOG's time.
    fn window_hog(&mut self, frame: &BgrImage, bbox: Rect, route: PtzRoute, crop_t: &mut Duration, hog_t: &mut Duration) -> Result<Vec<f32>, PtzBenchError> {
        let t0 = Instant::now();
        let window = route.window();
        let v = match self.path {
            CropPath::Fused => {
                let win = self.cropper.crop(frame, bbox, window)?;
                let t1 = Instant::now();
                *crop_t += t1 - t0;
                let v = self.ex.for_route(route).compute_bytes(win)?;
                *hog_t += t1.elapsed();
                v
            }
            CropPath::OpenCv => {
                let win = crop_window_mat(&gray_mat(&self.grey)?, bbox, window)?;
                let t1 = Instant::now();
                *crop_t += t1 - t0;
                let v = self.ex.for_route(route).compute_window(&win)?;
                *hog_t += t1.elapsed();
                v
            }
        };
        Ok(v)
    }
}

/// Index of the `k`-th frame of a forwards-then-backwards play of `n` frames.
pub fn ping_pong(k: usize, n: usize) -> usize {
    if n < 2 {
        return 0;
    }
    let p = k % (2 * n - 2);
    if p < n {
        p
    } else {
        2 * n - 2 - p
    }
}

/// Runs `frames` timed frames of `lp` over `input` (after one warm-up pass); returns seconds.
fn time_loop(lp: &mut PtzFrameLoop, input: &[BgrImage], frames: usize) -> Result<f64, PtzBenchError> {
    for f in input {
        lp.process(f)?;
    }
    lp.times = [Duration::ZERO; 4];
    lp.classified = 0;
    let t = Instant::now();
    for k in 0..frames {
        lp.process(&input[ping_pong(k, input.len())])?;
    }
    Ok(t.elapsed().as_secs_f64())
}

/// Times our loop (MOG2 at `params.downscale`), the full-resolution baseline and our loop with
/// OpenCV's HOG on the same frames, one thread, one after the other.
pub fn run(input: &[BgrImage], models: &PtzClassifier, params: ForegroundParams, frames: usize) -> Result<PtzBenchReport, PtzBenchError> {
    opencv::core::set_num_threads(1)?;
    let n = frames.max(1);
    let mut ours = PtzFrameLoop::new(params, models)?;
    let ours_s = time_loop(&mut ours, input, n)?;
    let mut base = PtzFrameLoop::new(ForegroundParams { downscale: 1, ..params }, models)?;
    let base_s = time_loop(&mut base, input, n)?;
    let mut cv_hog = PtzFrameLoop::with_hog(params, models, HogBackend::OpenCv)?;
    let cv_hog_s = time_loop(&mut cv_hog, input, n)?;
    let mut cv_crop = PtzFrameLoop::with_paths(params, models, HogBackend::Ours, CropPath::OpenCv)?;
    let cv_crop_s = time_loop(&mut cv_crop, input, n)?;
    let ms = |d: Duration| d.as_secs_f64() * 1e3 / n as f64;
    let stages = ["mog2", "crop", "hog", "svm"].iter().zip(ours.times).map(|(k, d)| (k.to_string(), ms(d))).collect();
    let crop_ms = |lp: &PtzFrameLoop| (lp.times[1] + lp.times[2] + lp.times[3]).as_secs_f64() * 1e3 / lp.classified.max(1) as f64;
    let (w, h) = input.first().map_or((0, 0), |f| (f.width, f.height));
    Ok(PtzBenchReport {
        width: w,
        height: h,
        frames: n,
        fps: n as f64 / ours_s,
        ms_per_frame: ours_s * 1e3 / n as f64,
        stages,
        classified_frames: ours.classified,
        ms_per_crop: crop_ms(&ours),
        baseline_fps: n as f64 / base_s,
        baseline_ms_per_frame: base_s * 1e3 / n as f64,
        baseline_classified_frames: base.classified,
        speedup: base_s / ours_s,
        opencv_hog_fps: n as f64 / cv_hog_s,
        opencv_hog_ms_per_crop: crop_ms(&cv_hog),
        opencv_crop_fps: n as f64 / cv_crop_s,
        opencv_crop_ms_per_crop: crop_ms(&cv_crop),
    })
}

#[cfg(test)]
mod tests {
    use super::ping_pong;

    #[test]
    fn ping_pong_plays_forwards_then_backwards() {
        let v: Vec<usize> = (0..8).map(|k| ping_pong(k, 4)).collect();
        assert_eq!(v, [0, 1, 2, 3, 2, 1, 0, 1]);
        assert_eq!(ping_pong(5, 1), 0);
    }
}
