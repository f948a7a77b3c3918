//! Foreground on PTZ frames: OpenCV MOG2 (shadows excluded) → largest blob → its upright box.
//!
//! A PTZ frame is only comparable with the previous one while the camera holds still, so frames
//! taken while it moves are never fed to MOG2; the model restarts on the first still frame after a
//! move (a fresh model whose first frame is the background) and warms up for a few frames before its
//! blobs count, because a fresh model flags noise and the just-revealed background.
//!
//! MOG2 runs on a frame shrunk by `downscale` (box average): at 1024x768 full-resolution MOG2 costs
//! ~10 ms a frame, at 1/4 scale well under 1 ms, and the box only needs to be accurate to a few
//! pixels because its crop is resized to 120 px high for HOG anyway.

use crate::geom::Rect;
use crate::image::BgrImage;
use opencv::core::{Mat, Point, Ptr, Size, BORDER_CONSTANT, CV_32S};
use opencv::prelude::*;
use opencv::video::BackgroundSubtractorMOG2;
use opencv::{imgproc, video};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Errors of the PTZ foreground stage.
#[derive(Debug, Error)]
pub enum ForegroundError {
    #[error("PTZ foreground: invalid parameter {name}: {reason}")]
    Param { name: &'static str, reason: String },
    #[error("PTZ foreground: frame {frame}: {reason}")]
    Frame { frame: u64, reason: String },
    #[error("PTZ foreground: OpenCV: {0}")]
    OpenCv(String),
}

impl From<opencv::Error> for ForegroundError {
    fn from(e: opencv::Error) -> Self {
        ForegroundError::OpenCv(e.message)
    }
}

/// MOG2 and blob parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ForegroundParams {
    pub history: i32,
    /// MOG2's squared Mahalanobis distance for a pixel to be foreground (OpenCV's 16). 9, for
    /// a dark car on dark asphalt, and 25 both lost right answers on the simulated site
    /// (README, "Tried after the speed-up").
    pub var_threshold: f64,
    /// Still frames after a restart before blobs are reported.
    pub warmup_frames: u32,
    /// Smallest blob (in full-resolution px²) that counts.
    pub min_area_px: f64,
    /// Integer shrink factor for MOG2 (1 = full resolution).
    pub downscale: usize,
    /// MOG2 learning rate after the restart frame (which initialises the model); negative:
    /// OpenCV's automatic 1/min(frames, history). The automatic rate is 1/n for a young
    /// model, so an object that enters the view n frames after a restart is absorbed into the
    /// background within a few frames (blob fragments); a fixed rate of 1/history keeps the
    /// restart frame's background and still follows slow light changes. Measured around it
    /// (README, "Tried after the speed-up"): lower rates keep the ghost of an object that stood
    /// in the restart frame longer, higher ones take a passing vehicle into the background;
    /// 0.001 and 0.0025 lost 3–4 right answers on seeds 201–204, 0.01 lost 2 there (level on
    /// 205–208), 0.02 lost more.
    pub learning_rate: f64,
    /// MOG2's shadow threshold τ (0, 1]: a pixel darker than the background by a factor in
    /// [τ, 1] with the same chromaticity is marked shadow and dropped. OpenCV's 0.5 also drops
    /// much of a black, grey or silver vehicle seen against grey asphalt, and its dark windows
    /// (van blobs of H/W 0.23–0.26 against 0.41–0.47 true on seed 204). It stays at 0.5: on the
    /// simulated site (seeds 201–204, 120 s) 0.7 gave 196 objects with a PTZ vote and 169 right,
    /// 0.85 191 and 167, against 201 and 171 — the vehicle keeps more of its blob, but its
    /// ground shadow joins it. With models retrained on 0.7 blobs (`dataset-ptz
    /// --shadow-threshold`), 0.7 gave 175 of 179 right against 179 of 183 at 0.5 with the
    /// current models (README). A site with darker shadows or vehicles may want it higher.
    pub shadow_threshold: f64,
    /// Side (full-resolution px, rounded to whole downscaled px) of the square closing
    /// (dilate, then erode) after the opening; 0: none. MOG2 keeps only the parts of a dark or
    /// pale vehicle that differ from the asphalt (windows, roof, wheels), as separate blobs,
    /// and the largest alone has the wrong shape for the car/van SVM. At 16 px the classified
    /// blobs overlap their object's true box better (mean IoU, seeds 201–208: vans 0.73 → 0.77,
    /// cars 0.79 → 0.82, motorcycles 0.74 → 0.85; pedestrians 0.94 → 0.89) and the hybrid
    /// answers gain; the PTZ-only route loses, because a motorcycle's blob, true-shaped now,
    /// sits nearer the H/W decider's threshold (README, "Closing the PTZ mask"). 12 px changed
    /// little; 20 px joined neighbouring objects. The shipped PTZ models were trained on blobs
    /// closed the same way (`dataset-ptz` uses these parameters; training/README).
    pub close_px: f64,
}

impl Default for ForegroundParams {
    fn default() -> Self {
        Self { history: 200, var_threshold: 16.0, warmup_frames: 5, min_area_px: 600.0, downscale: 4, learning_rate: 1.0 / 200.0, shadow_threshold: 0.5, close_px: 16.0 }
    }
}

impl ForegroundParams {
    pub fn validate(&self) -> Result<(), ForegroundError> {
        let bad = |name, reason: &str| Err(ForegroundError::Param { name, reason: reason.into() });
        if self.history < 1 {
            return bad("history", "must be ≥ 1");
        }
        if !(self.var_threshold.is_finite() && self.var_threshold > 0.0) {
            return bad("var_threshold", "must be > 0");
        }
        if !(1..=16).contains(&self.downscale) {
            return bad("downscale", "must be in 1..=16");
        }
        if !(self.learning_rate.is_finite() && self.learning_rate <= 1.0) {
            return bad("learning_rate", "must be ≤ 1 (negative: automatic)");
        }
        if !(self.shadow_threshold.is_finite() && self.shadow_threshold > 0.0 && self.shadow_threshold <= 1.0) {
            return bad("shadow_threshold", "must be in (0, 1]");
        }
        if !(self.min_area_px.is_finite() && self.min_area_px >= 0.0) {
            return bad("min_area_px", "must be ≥ 0");
        }
        if !(self.close_px.is_finite() && (0.0..=256.0).contains(&self.close_px)) {
            return bad("close_px", "must be in [0, 256]");
        }
        Ok(())
    }
}

/// What one frame gave.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ForegroundResult {
    /// The camera was moving: the frame was not used.
    SkippedMoving,
    /// The model is warming up after a restart.
    WarmingUp { remaining: u32 },
    /// The largest blob (full-resolution box and area), if any reached `min_area_px`.
    Ready { blob: Option<PtzBlob> },
}

/// The largest foreground blob of a PTZ frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PtzBlob {
    pub bbox: Rect,
    pub area_px: f64,
}

/// MOG2 foreground for one PTZ camera. Holds OpenCV objects: keep it on one thread.
pub struct PtzForeground {
    params: ForegroundParams,
    mog: Ptr<BackgroundSubtractorMOG2>,
    needs_restart: bool,
    still_frames: u32,
    frames: u64,
    small: BgrImage,
    mask: Mat,
    /// The foreground (no shadows) before clean-up; kept to reuse its buffer.
    fg: Mat,
    clean: Mat,
    kernel: Mat,
    /// The closing's kernel (`close_px`), if any.
    close_kernel: Option<Mat>,
    labels: Mat,
    stats: Mat,
    centroids: Mat,
    /// Every blob of the last ready frame that reached `min_area_px`, largest first.
    blobs: Vec<PtzBlob>,
}

impl PtzForeground {
    pub fn new(params: ForegroundParams) -> Result<Self, ForegroundError> {
        params.validate()?;
        let kernel = imgproc::get_structuring_element(imgproc::MORPH_RECT, Size::new(3, 3), Point::new(-1, -1))?;
        let side = (params.close_px / params.downscale as f64).round() as i32;
        let close_kernel = if side > 0 { Some(imgproc::get_structuring_element(imgproc::MORPH_RECT, Size::new(side, side), Point::new(-1, -1))?) } else { None };
        Ok(Self {
            params,
            mog: Self::mog2(&params)?,
            needs_restart: true,
            still_frames: 0,
            frames: 0,
            small: BgrImage::new(0, 0),
            mask: Mat::default(),
            fg: Mat::default(),
            clean: Mat::default(),
            kernel,
            close_kernel,
            labels: Mat::default(),
            stats: Mat::default(),
            centroids: Mat::default(),
            blobs: Vec::new(),
        })
    }

    fn mog2(p: &ForegroundParams) -> Result<Ptr<BackgroundSubtractorMOG2>, ForegroundError> {
        let mut mog = video::create_background_subtractor_mog2(p.history, p.var_threshold, true)?;
        mog.set_shadow_threshold(p.shadow_threshold)?;
        Ok(mog)
    }

    pub fn params(&self) -> &ForegroundParams {
        &self.params
    }

    /// Forces a restart on the next still frame (e.g. after the zoom changed).
    pub fn restart(&mut self) {
        self.needs_restart = true;
    }

    /// Every blob of the last frame that returned [`ForegroundResult::Ready`], largest first
    /// (several objects can cross a still view at once).
    pub fn blobs(&self) -> &[PtzBlob] {
        &self.blobs
    }

    /// The cleaned foreground mask of the last used frame (downscaled).
    pub fn cleaned_mask(&self) -> &Mat {
        &self.clean
    }

    /// Feeds one frame; `camera_moving` is the driver's word for the exposure of this frame.
    pub fn feed(&mut self, frame: &BgrImage, camera_moving: bool) -> Result<ForegroundResult, ForegroundError> {
        let index = self.frames;
        self.frames += 1;
        self.blobs.clear();
        if camera_moving {
            self.needs_restart = true;
            return Ok(ForegroundResult::SkippedMoving);
        }
        let d = self.params.downscale;
        if frame.width < d || frame.height < d || frame.data.len() != frame.width * frame.height * 3 {
            return Err(ForegroundError::Frame { frame: index, reason: format!("{}x{} frame is too small or malformed", frame.width, frame.height) });
        }
        shrink_box(frame, d, &mut self.small);
        let small = crate::video::bgr_to_mat(&self.small)?;
        use opencv::video::BackgroundSubtractorTrait;
        if self.needs_restart {
            self.needs_restart = false;
            self.still_frames = 0;
            self.mog = Self::mog2(&self.params)?;
            BackgroundSubtractorTrait::apply(&mut self.mog, &small, &mut self.mask, -1.0)?;
            return Ok(ForegroundResult::WarmingUp { remaining: self.params.warmup_frames });
        }
        BackgroundSubtractorTrait::apply(&mut self.mog, &small, &mut self.mask, self.params.learning_rate)?;
        self.still_frames += 1;
        // MOG2 marks shadows 127 and foreground 255: keep only the foreground.
        imgproc::threshold(&self.mask, &mut self.fg, 200.0, 255.0, imgproc::THRESH_BINARY)?;
        let border = imgproc::morphology_default_border_value()?;
        imgproc::morphology_ex(&self.fg, &mut self.clean, imgproc::MORPH_OPEN, &self.kernel, Point::new(-1, -1), 1, BORDER_CONSTANT, border)?;
        if let Some(k) = &self.close_kernel {
            imgproc::morphology_ex(&self.clean, &mut self.fg, imgproc::MORPH_CLOSE, k, Point::new(-1, -1), 1, BORDER_CONSTANT, border)?;
            std::mem::swap(&mut self.fg, &mut self.clean);
        }
        if self.still_frames <= self.params.warmup_frames {
            return Ok(ForegroundResult::WarmingUp { remaining: self.params.warmup_frames + 1 - self.still_frames });
        }
        let n = imgproc::connected_components_with_stats(&self.clean, &mut self.labels, &mut self.stats, &mut self.centroids, 8, CV_32S)?;
        let scale = d as f64;
        self.blobs.clear();
        for label in 1..n {
            let s = |c| self.stats.at_2d::<i32>(label, c).map(|v| *v as f64);
            let area_px = s(imgproc::CC_STAT_AREA)? * scale * scale;
            if area_px >= self.params.min_area_px {
                let (x, y, w, h) = (s(imgproc::CC_STAT_LEFT)?, s(imgproc::CC_STAT_TOP)?, s(imgproc::CC_STAT_WIDTH)?, s(imgproc::CC_STAT_HEIGHT)?);
                self.blobs.push(PtzBlob { bbox: Rect::new(x * scale, y * scale, w * scale, h * scale), area_px });
            }
        }
        // Largest first (the stable sort keeps label order among equals).
        self.blobs.sort_by(|a, b| b.area_px.total_cmp(&a.area_px));
        Ok(ForegroundResult::Ready { blob: self.blobs.first().copied() })
    }
}

/// Box-average shrink by an integer factor (the last partial rows/columns are dropped).
fn shrink_box(src: &BgrImage, d: usize, out: &mut BgrImage) {
    let (w, h) = (src.width / d, src.height / d);
    out.width = w;
    out.height = h;
    out.data.resize(w * h * 3, 0);
    let mut acc = vec![0u32; w * 3];
    let norm = (d * d) as u32;
    for oy in 0..h {
        acc.fill(0);
        for sy in oy * d..oy * d + d {
            let row = &src.data[sy * src.width * 3..(sy * src.width + w * d) * 3];
            for (ox, px) in row.chunks_exact(3 * d).enumerate() {
                let a = &mut acc[ox * 3..ox * 3 + 3];
                for p in px.chunks_exact(3) {
                    a[0] += p[0] as u32;
                    a[1] += p[1] as u32;
                    a[2] += p[2] as u32;
                }
            }
        }
        let orow = &mut out.data[oy * w * 3..(oy + 1) * w * 3];
        for (o, a) in orow.iter_mut().zip(&acc) {
            *o = ((a + norm / 2) / norm) as u8;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(obj_x: Option<usize>) -> BgrImage {
        let mut img = BgrImage::new(256, 192);
        for y in 0..192 {
            for x in 0..256 {
                let v = ((x * 7 + y * 13) % 40 + 80) as u8;
                img.set(x, y, [v, v, v]);
            }
        }
        if let Some(ox) = obj_x {
            for y in 60..140 {
                for x in ox..ox + 40 {
                    img.set(x, y, [230, 240, 250]);
                }
            }
        }
        img
    }

    #[test]
    fn skips_moving_frames_warms_up_and_finds_the_object() {
        let mut fg = PtzForeground::new(ForegroundParams { downscale: 2, warmup_frames: 4, min_area_px: 100.0, ..Default::default() }).unwrap();
        assert_eq!(fg.feed(&scene(None), true).unwrap(), ForegroundResult::SkippedMoving);
        for _ in 0..4 {
            assert!(matches!(fg.feed(&scene(None), false).unwrap(), ForegroundResult::WarmingUp { .. }));
        }
        assert!(matches!(fg.feed(&scene(None), false).unwrap(), ForegroundResult::WarmingUp { remaining: 1 }));
        assert_eq!(fg.feed(&scene(None), false).unwrap(), ForegroundResult::Ready { blob: None });
        let ForegroundResult::Ready { blob: Some(b) } = fg.feed(&scene(Some(100)), false).unwrap() else { panic!("no blob") };
        assert!((b.bbox.x - 100.0).abs() <= 2.0 && (b.bbox.w - 40.0).abs() <= 4.0 && (b.bbox.h - 80.0).abs() <= 4.0, "{b:?}");
        // A move restarts the model.
        assert_eq!(fg.feed(&scene(Some(100)), true).unwrap(), ForegroundResult::SkippedMoving);
        assert!(matches!(fg.feed(&scene(Some(100)), false).unwrap(), ForegroundResult::WarmingUp { .. }));
    }

    /// Area of the object's blob after it entered 10 frames after a restart and stood for 12.
    fn blob_after_standing(learning_rate: f64) -> f64 {
        let mut fg = PtzForeground::new(ForegroundParams { downscale: 2, warmup_frames: 4, min_area_px: 100.0, learning_rate, ..Default::default() }).unwrap();
        for _ in 0..10 {
            fg.feed(&scene(None), false).unwrap();
        }
        let mut last = 0.0;
        for _ in 0..12 {
            last = match fg.feed(&scene(Some(100)), false).unwrap() {
                ForegroundResult::Ready { blob } => blob.map_or(0.0, |b| b.area_px),
                other => panic!("{other:?}"),
            };
        }
        last
    }

    #[test]
    fn a_fixed_learning_rate_keeps_an_object_that_entered_after_the_restart() {
        // 40 x 80 px object: whole with the fixed rate; the young model's automatic 1/n rate
        // has absorbed most of it.
        let fixed = blob_after_standing(1.0 / 200.0);
        assert!(fixed > 0.9 * 3200.0, "{fixed}");
        let auto = blob_after_standing(-1.0);
        assert!(auto < 0.5 * fixed, "{auto} vs {fixed}");
        assert!(PtzForeground::new(ForegroundParams { learning_rate: 2.0, ..Default::default() }).is_err());
    }

    /// Area of the blob of a grey object 0.6 times as bright as its grey background, which MOG2
    /// calls a shadow when the threshold is below 0.6.
    fn dark_object_blob(shadow_threshold: f64) -> f64 {
        let flat = |obj: bool| {
            let mut img = BgrImage::new(128, 96);
            for y in 0..96 {
                for x in 0..128 {
                    let v = if obj && (40..80).contains(&x) && (20..70).contains(&y) { 90 } else { 150 };
                    img.set(x, y, [v, v, v]);
                }
            }
            img
        };
        let mut fg = PtzForeground::new(ForegroundParams { downscale: 2, warmup_frames: 2, min_area_px: 100.0, shadow_threshold, ..Default::default() }).unwrap();
        for _ in 0..6 {
            fg.feed(&flat(false), false).unwrap();
        }
        match fg.feed(&flat(true), false).unwrap() {
            ForegroundResult::Ready { blob } => blob.map_or(0.0, |b| b.area_px),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn the_shadow_threshold_decides_whether_a_dark_object_is_a_shadow() {
        assert_eq!(dark_object_blob(0.5), 0.0, "OpenCV's 0.5 takes a 0.6x darker object for a shadow");
        assert!(dark_object_blob(0.7) > 0.9 * 2000.0, "{}", dark_object_blob(0.7));
        for bad in [0.0, 1.2, f64::NAN] {
            assert!(PtzForeground::new(ForegroundParams { shadow_threshold: bad, ..Default::default() }).is_err(), "{bad}");
        }
    }

    /// Blobs of an object MOG2 sees as two parts (a roof 80 x 20 px and a wheel band 80 x 16
    /// px below it, 8 px apart), at a closing of `close_px`.
    fn two_part_object_blobs(close_px: f64) -> Vec<Rect> {
        let mut fg = PtzForeground::new(ForegroundParams { downscale: 2, warmup_frames: 2, min_area_px: 100.0, close_px, ..Default::default() }).unwrap();
        for _ in 0..6 {
            fg.feed(&scene(None), false).unwrap();
        }
        let mut img = scene(None);
        for (y0, y1) in [(60, 80), (88, 104)] {
            for y in y0..y1 {
                for x in 100..180 {
                    img.set(x, y, [230, 240, 250]);
                }
            }
        }
        assert!(matches!(fg.feed(&img, false).unwrap(), ForegroundResult::Ready { .. }));
        fg.blobs().iter().map(|b| b.bbox).collect()
    }

    #[test]
    fn a_closing_joins_the_parts_of_one_object_into_one_box() {
        let apart = two_part_object_blobs(0.0);
        assert_eq!(apart.len(), 2, "{apart:?}");
        let joined = two_part_object_blobs(12.0);
        assert_eq!(joined.len(), 1, "{joined:?}");
        let b = joined[0];
        assert!((b.x - 100.0).abs() <= 2.0 && (b.w - 80.0).abs() <= 4.0 && (b.y - 60.0).abs() <= 2.0 && (b.h - 44.0).abs() <= 4.0, "{b:?}");
        for bad in [-1.0, 1e6, f64::NAN] {
            assert!(PtzForeground::new(ForegroundParams { close_px: bad, ..Default::default() }).is_err(), "{bad}");
        }
    }

    #[test]
    fn shrink_averages_blocks() {
        let mut img = BgrImage::new(4, 2);
        img.set(0, 0, [4, 8, 12]);
        let mut out = BgrImage::new(0, 0);
        shrink_box(&img, 2, &mut out);
        assert_eq!((out.width, out.height), (2, 1));
        assert_eq!(out.get(0, 0), [1, 2, 3]);
        assert!(PtzForeground::new(ForegroundParams { downscale: 0, ..Default::default() }).is_err());
    }
}
