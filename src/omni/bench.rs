//! `hybridcam bench omni`: times the omni loop at 528x480, single-threaded, next to an OpenCV
//! version of the same image stages measured in the same run (the criterion benches in
//! `benches/omni.rs` share the frames and the baseline from here).
//!
//! Frames: the CDnet highway video resized to 528x480 when its folder is given and readable,
//! otherwise a synthetic fisheye-like sequence (objects circling the centre over a textured,
//! noisy background; periodic, so it can be looped without a jump).

use std::collections::BTreeMap;
use std::time::Instant;

use opencv::core::{self as cvcore, Mat, Point, Size, Vector, CV_32F, CV_8U};
use opencv::imgproc;
use opencv::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use thiserror::Error;

use super::abl::AblParams;
use super::pipeline::{OmniConfig, OmniError, OmniPipeline};
use crate::class::ObjectClass;
use crate::classify::features::HwMode;
use crate::classify::knn::{KnnModel, KnnSample};
use crate::classify::ClassifyError;
use crate::image::{BgrImage, GrayImage};
use crate::track::tracker::{Detection, Tracker, TrackerConfig, TrackerUpdate};
use crate::video::{VideoError, VideoReader};

/// The omni frame size of the paper.
pub const BENCH_W: usize = 528;
pub const BENCH_H: usize = 480;
/// Length of the synthetic cycle (frames); also the warm-up before timing.
pub const SYNTH_PERIOD: usize = 240;

/// Errors of the benchmark run.
#[derive(Debug, Error)]
pub enum BenchError {
    #[error(transparent)]
    Omni(#[from] OmniError),
    #[error(transparent)]
    Video(#[from] VideoError),
    #[error("building the benchmark kNN model: {0}")]
    Model(#[from] ClassifyError),
    #[error("OpenCV baseline: {0}")]
    OpenCv(#[from] opencv::Error),
    #[error("bench: {0}")]
    Input(String),
}

/// What `bench omni --json` prints.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchReport {
    /// "synthetic" or the video path.
    pub source: String,
    pub width: usize,
    pub height: usize,
    pub frames: usize,
    pub abl_mode: String,
    pub fps: f64,
    pub ms_per_frame: f64,
    /// Milliseconds per frame per stage (our loop).
    pub stages: BTreeMap<String, f64>,
    /// The OpenCV loop (bgslibrary-style ABL, morphologyEx, connectedComponentsWithStats,
    /// findContours + minAreaRect, then the same tracker) on the same frames.
    pub baseline_fps: f64,
    pub baseline_ms_per_frame: f64,
    /// fps / baseline_fps.
    pub speedup: f64,
}

/// A deterministic synthetic omni sequence of `SYNTH_PERIOD` frames: 6 objects of car/van/
/// motorbike/pedestrian sizes circle the centre at different radii and speeds (whole turns per
/// period, so frame `SYNTH_PERIOD` equals frame 0), over a smooth texture with noise.
pub fn synthetic_frames(w: usize, h: usize) -> Vec<GrayImage> {
    let mut rng = ChaCha8Rng::seed_from_u64(528_480);
    let base: Vec<f32> = (0..w * h)
        .map(|k| {
            let (x, y) = ((k % w) as f32, (k / w) as f32);
            90.0 + 40.0 * (x / 37.0).sin() * (y / 23.0).cos() + 0.05 * x
        })
        .collect();
    // (radius fraction, turns per period, phase, long, short, grey)
    let objs = [
        (0.30, 1.0, 0.0, 34.0, 16.0, 210.0),
        (0.38, -1.0, 1.5, 44.0, 20.0, 40.0),
        (0.22, 2.0, 3.0, 16.0, 7.0, 230.0),
        (0.42, 1.0, 4.0, 9.0, 9.0, 20.0),
        (0.34, -2.0, 5.0, 30.0, 15.0, 180.0),
        (0.26, 1.0, 2.2, 40.0, 18.0, 30.0),
    ];
    let (cx, cy) = (w as f32 / 2.0, h as f32 / 2.0);
    let rmax = cx.min(cy);
    (0..SYNTH_PERIOD)
        .map(|k| {
            let mut f: Vec<f32> = base.iter().map(|&b| b + rng.gen_range(-4.0f32..4.0)).collect();
            for &(rf, turns, ph, long, short, grey) in &objs {
                let a = ph + turns * std::f32::consts::TAU * k as f32 / SYNTH_PERIOD as f32;
                let (s, c) = a.sin_cos();
                let (ox, oy) = (cx + rf * rmax * c, cy + rf * rmax * s);
                // Long side tangential (a vehicle driving round).
                let (tx, ty) = (-s, c);
                let reach = long / 2.0 + short;
                let (x0, x1) = ((ox - reach).max(0.0) as usize, ((ox + reach) as usize).min(w - 1));
                let (y0, y1) = ((oy - reach).max(0.0) as usize, ((oy + reach) as usize).min(h - 1));
                for y in y0..=y1 {
                    for x in x0..=x1 {
                        let (dx, dy) = (x as f32 + 0.5 - ox, y as f32 + 0.5 - oy);
                        let (u, v) = (dx * tx + dy * ty, -dx * ty + dy * tx);
                        if (u / (long / 2.0)).powi(2) + (v / (short / 2.0)).powi(2) <= 1.0 {
                            f[y * w + x] = grey + rng.gen_range(-6.0f32..6.0);
                        }
                    }
                }
            }
            GrayImage { width: w, height: h, data: f.iter().map(|&v| v.clamp(0.0, 255.0) as u8).collect() }
        })
        .collect()
}

/// Up to `n` frames of a video, grey, resized to `w` x `h` (see [`video_frames_bgr`]).
pub fn video_frames(source: &str, n: usize, w: usize, h: usize) -> Result<Vec<GrayImage>, BenchError> {
    Ok(video_frames_bgr(source, n, w, h)?.iter().map(BgrImage::to_gray).collect())
}

/// Up to `n` frames of a video in colour, resized to `w` x `h` with OpenCV's bilinear `resize`.
pub fn video_frames_bgr(source: &str, n: usize, w: usize, h: usize) -> Result<Vec<BgrImage>, BenchError> {
    let mut reader = VideoReader::open(source)?;
    let mut bgr = BgrImage::new(0, 0);
    let mut out = Vec::new();
    let mut small = Mat::default();
    while out.len() < n && reader.read_bgr(&mut bgr)? {
        let m = Mat::new_rows_cols_with_data(bgr.height as i32, (bgr.width * 3) as i32, &bgr.data)?;
        let m = m.reshape(3, bgr.height as i32)?;
        imgproc::resize(&m, &mut small, Size::new(w as i32, h as i32), 0.0, 0.0, imgproc::INTER_LINEAR)?;
        out.push(BgrImage { width: w, height: h, data: small.data_bytes()?.to_vec() });
    }
    if out.is_empty() {
        return Err(BenchError::Input(format!("{source}: no frames")));
    }
    Ok(out)
}

/// Grey frames as colour ones (each channel the grey value): the synthetic sequence for the
/// colour background model, which costs the same whatever the colours.
fn grey_as_bgr(frames: &[GrayImage]) -> Vec<BgrImage> {
    frames
        .iter()
        .map(|g| BgrImage { width: g.width, height: g.height, data: g.data.iter().flat_map(|&v| [v, v, v]).collect() })
        .collect()
}

/// A kNN model with the paper's training-set sizes (96 motorcycles, 125 cars, 100 vans,
/// 102 pedestrians) drawn around plausible feature means, so the k-d tree costs what a real
/// one does. Used when no trained model is given.
pub fn synthetic_model(hw_mode: HwMode) -> Result<KnnModel, ClassifyError> {
    let mut rng = ChaCha8Rng::seed_from_u64(423);
    let spec = [
        (ObjectClass::Motorcycle, 96, [180.0, 0.55, 0.8]),
        (ObjectClass::Car, 125, [550.0, 0.5, 0.6]),
        (ObjectClass::Van, 100, [900.0, 0.45, 0.75]),
        (ObjectClass::Pedestrian, 102, [90.0, 0.6, 2.0]),
    ];
    let mut samples = Vec::new();
    for (class, n, mean) in spec {
        for _ in 0..n {
            let features = [
                mean[0] * rng.gen_range(0.7..1.3),
                (mean[1] + rng.gen_range(-0.1..0.1f64)).clamp(0.0, 0.99),
                mean[2] * rng.gen_range(0.8..1.2),
                150.0 * rng.gen_range(0.5..1.5),
            ];
            samples.push(KnnSample { features, class });
        }
    }
    KnnModel::train(&samples, 5, hw_mode)
}

/// The omni image stages done with OpenCV the way a plain OpenCV program does them
/// (bgslibrary's ABL on float images, `morphologyEx` open + close, `connectedComponentsWithStats`,
/// `findContours` + `minAreaRect` per kept blob), then our tracker on the resulting detections.
pub struct OpencvBaseline {
    alpha: f64,
    threshold: f64,
    min_area: i32,
    kernel: Mat,
    bg: Option<Mat>,
    f32_in: Mat,
    f32_bg: Mat,
    diff: Mat,
    diff8: Mat,
    mask: Mat,
    opened: Mat,
    cleaned: Mat,
    labels: Mat,
    stats: Mat,
    centroids: Mat,
    contours: Vector<Vector<Point>>,
    tracker: Tracker,
    dets: Vec<Detection>,
    update: TrackerUpdate,
}

impl OpencvBaseline {
    pub fn new(abl: &AblParams, min_area: u32, tracker: TrackerConfig) -> Result<Self, BenchError> {
        let kernel = imgproc::get_structuring_element(imgproc::MORPH_RECT, Size::new(3, 3), Point::new(-1, -1))?;
        Ok(Self {
            alpha: abl.alpha,
            threshold: abl.threshold,
            min_area: min_area as i32,
            kernel,
            bg: None,
            f32_in: Mat::default(),
            f32_bg: Mat::default(),
            diff: Mat::default(),
            diff8: Mat::default(),
            mask: Mat::default(),
            opened: Mat::default(),
            cleaned: Mat::default(),
            labels: Mat::default(),
            stats: Mat::default(),
            centroids: Mat::default(),
            contours: Vector::new(),
            tracker: Tracker::new(tracker).map_err(|e| BenchError::Input(e.to_string()))?,
            dets: Vec::new(),
            update: TrackerUpdate::default(),
        })
    }

    /// bgslibrary's ABL step on `frame` (CV_8UC1) into the raw mask.
    pub fn abl(&mut self, frame: &Mat) -> Result<(), BenchError> {
        let s = 1.0 / 255.0;
        frame.convert_to(&mut self.f32_in, CV_32F, s, 0.0)?;
        let bg = match &mut self.bg {
            Some(b) => b,
            None => self.bg.insert(frame.try_clone()?),
        };
        bg.convert_to(&mut self.f32_bg, CV_32F, s, 0.0)?;
        cvcore::absdiff(&self.f32_in, &self.f32_bg, &mut self.diff)?;
        self.diff.convert_to(&mut self.diff8, CV_8U, 255.0, 0.0)?;
        imgproc::threshold(&self.diff8, &mut self.mask, self.threshold, 255.0, imgproc::THRESH_BINARY)?;
        let mut upd = Mat::default();
        cvcore::add_weighted(&self.f32_in, self.alpha, &self.f32_bg, 1.0 - self.alpha, 0.0, &mut upd, -1)?;
        upd.convert_to(bg, CV_8U, 255.0, 0.0)?;
        Ok(())
    }

    /// Opening + closing and the labelled components of `mask`; returns the component count
    /// (background included, as OpenCV counts).
    pub fn cleanup_and_label(&mut self, mask: &Mat) -> Result<i32, BenchError> {
        let border = imgproc::morphology_default_border_value()?;
        let anchor = Point::new(-1, -1);
        imgproc::morphology_ex(mask, &mut self.opened, imgproc::MORPH_OPEN, &self.kernel, anchor, 1, cvcore::BORDER_CONSTANT, border)?;
        imgproc::morphology_ex(&self.opened, &mut self.cleaned, imgproc::MORPH_CLOSE, &self.kernel, anchor, 1, cvcore::BORDER_CONSTANT, border)?;
        Ok(imgproc::connected_components_with_stats(&self.cleaned, &mut self.labels, &mut self.stats, &mut self.centroids, 8, cvcore::CV_32S)?)
    }

    /// The whole baseline frame; returns the number of live tracks.
    pub fn process(&mut self, frame: &Mat) -> Result<usize, BenchError> {
        self.abl(frame)?;
        let mask = std::mem::take(&mut self.mask);
        let r = self.cleanup_and_label(&mask);
        self.mask = mask;
        r?;
        imgproc::find_contours(&self.cleaned, &mut self.contours, imgproc::RETR_EXTERNAL, imgproc::CHAIN_APPROX_SIMPLE, Point::new(0, 0))?;
        self.dets.clear();
        for c in self.contours.iter() {
            if imgproc::contour_area(&c, false)? < self.min_area as f64 {
                continue;
            }
            let r = imgproc::min_area_rect(&c)?;
            let b = imgproc::bounding_rect(&c)?;
            let center = crate::geom::Point2::new(r.center.x as f64, r.center.y as f64);
            let bbox = crate::geom::Rect::new(b.x as f64, b.y as f64, b.width as f64, b.height as f64);
            self.dets.push(Detection { centroid: center, bbox, area: (r.size.width * r.size.height) as u32, payload: self.dets.len() });
        }
        self.tracker.update_into(&self.dets, &mut self.update);
        Ok(self.update.tracks.len())
    }

    /// The cleaned mask of the last frame.
    pub fn cleaned(&self) -> &Mat {
        &self.cleaned
    }
}

/// Builds `CV_8UC1` Mats of `frames` (copies, outside any timed region).
pub fn to_mats(frames: &[GrayImage]) -> Result<Vec<Mat>, BenchError> {
    frames
        .iter()
        .map(|f| {
            let m = Mat::new_rows_cols_with_data(f.height as i32, f.width as i32, &f.data)?;
            Ok(m.try_clone()?)
        })
        .collect()
}

/// Options of [`run`].
#[derive(Debug, Clone, Copy)]
pub struct BenchOptions<'a> {
    /// Timed frames (after a warm-up of one cycle of the input).
    pub frames: usize,
    pub abl: AblParams,
    /// A video to resize to 528x480 instead of the synthetic sequence.
    pub video: Option<&'a str>,
    /// A trained model (else [`synthetic_model`]).
    pub model: Option<&'a KnnModel>,
}

/// Times our loop and the OpenCV loop on the same frames, one thread each, one after the other.
pub fn run(opts: &BenchOptions) -> Result<BenchReport, BenchError> {
    let (bgr, frames, source) = match opts.video {
        Some(v) => {
            let bgr = video_frames_bgr(v, SYNTH_PERIOD, BENCH_W, BENCH_H)?;
            let grey = bgr.iter().map(BgrImage::to_gray).collect();
            (bgr, grey, v.to_string())
        }
        None => {
            let grey = synthetic_frames(BENCH_W, BENCH_H);
            (grey_as_bgr(&grey), grey, "synthetic".to_string())
        }
    };
    // Colour frames for the colour model, grey ones (converted outside the timing) otherwise.
    let colour = opts.abl.colour;
    let own;
    let model = match opts.model {
        Some(m) => m,
        None => {
            own = synthetic_model(HwMode::ImageAxes)?;
            &own
        }
    };
    let mut cfg = OmniConfig::for_size(BENCH_W, BENCH_H);
    cfg.abl = opts.abl;
    let n = opts.frames.max(1);

    let mut pipe = OmniPipeline::new(cfg, model)?;
    let step = |pipe: &mut OmniPipeline, k: usize| -> Result<(), OmniError> {
        if colour {
            pipe.process_bgr(&bgr[k % bgr.len()]).map(|_| ())
        } else {
            pipe.process_gray(&frames[k % frames.len()]).map(|_| ())
        }
    };
    for k in 0..frames.len() {
        step(&mut pipe, k)?;
    }
    let warm = *pipe.stage_times();
    let t = Instant::now();
    for k in 0..n {
        step(&mut pipe, k)?;
    }
    let ours_s = t.elapsed().as_secs_f64();
    let st = *pipe.stage_times();

    let mats = to_mats(&frames)?;
    let mut base = OpencvBaseline::new(&AblParams::exact(), cfg.cleanup.min_area, cfg.tracker)?;
    for m in &mats {
        base.process(m)?;
    }
    // The baseline is slower; time fewer frames of it when many are asked for.
    let nb = n.clamp(1, 2 * SYNTH_PERIOD);
    let t = Instant::now();
    for k in 0..nb {
        base.process(&mats[k % mats.len()])?;
    }
    let base_s = t.elapsed().as_secs_f64();

    let per = |a: u64, b: u64| (a - b) as f64 / 1e6 / n as f64;
    let mut stages = BTreeMap::new();
    stages.insert("abl".to_string(), per(st.abl_ns, warm.abl_ns));
    stages.insert("cleanup".to_string(), per(st.cleanup_ns, warm.cleanup_ns));
    stages.insert("blobs".to_string(), per(st.blobs_ns, warm.blobs_ns));
    stages.insert("tracker".to_string(), per(st.tracker_ns, warm.tracker_ns));
    stages.insert("features_knn_region".to_string(), per(st.classify_ns, warm.classify_ns));
    let fps = n as f64 / ours_s;
    let baseline_fps = nb as f64 / base_s;
    Ok(BenchReport {
        source,
        width: BENCH_W,
        height: BENCH_H,
        frames: n,
        abl_mode: if colour { format!("{} (colour)", opts.abl.mode) } else { opts.abl.mode.to_string() },
        fps,
        ms_per_frame: 1e3 * ours_s / n as f64,
        stages,
        baseline_fps,
        baseline_ms_per_frame: 1e3 * base_s / nb as f64,
        speedup: fps / baseline_fps,
    })
}
