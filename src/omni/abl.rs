//! Adaptive Background Learning (ABL) background subtraction on 8-bit grey frames.
//!
//! Two modes share one API:
//! - [`AblMode::Exact`] reproduces bgslibrary's `AdaptiveBackgroundLearning` bit for bit (the
//!   reference of the paper). bgslibrary keeps an 8-bit background and per frame computes, with
//!   OpenCV: `If = I·f32(1/255)`, `Bf = B·f32(1/255)` (`convertTo(CV_32F)`), the mask
//!   `threshold(round(|If − Bf|·255), 15, THRESH_BINARY)` (strictly greater), and the update
//!   `B ← round_half_even(f32(α·If + (1−α)·Bf)·255)` where the weighted sum is OpenCV's
//!   `addWeighted` on `CV_32F`, evaluated in f64 with the double weights and stored as f32.
//!   The new byte depends only on the two old bytes, so it is a 256×256 table; the diff byte is
//!   exactly `|I − B|` (checked over all 65,536 pairs in the tests), so the mask is an integer
//!   compare. Both loops are branch-free and auto-vectorise (the table lookup is a scalar gather).
//! - [`AblMode::Site`] is what the site runs by default. Exact mode leaves a ghost trail behind
//!   every passing vehicle (the 8-bit background is contaminated at α and needs ~20 frames to fall
//!   back under the threshold) and cannot follow slow illumination drift (a change with
//!   α·diff < 0.5 rounds away every frame). Site mode keeps an f32 background, learns background
//!   pixels at `alpha` and foreground pixels at the much smaller `alpha_fg` (selective update, so a
//!   car never paints itself into the background), optionally removes the global brightness offset
//!   between frame and background (the median signed difference, so drift and auto-exposure steps
//!   do not light up the whole frame), and optionally raises the threshold to `noise_k` times the
//!   measured noise. The parameters of [`AblParams::site`] were chosen by measurement on real
//!   footage (CDnet highway), see its doc and `abl_site_study` in `tests/omni_pipeline.rs`.
//!   With `colour` set, site mode also runs on colour frames ([`Abl::apply_bgr`]): one background
//!   per channel, a pixel foreground where *any* channel differs by more than the threshold. A car
//!   whose grey level happens to match the road is invisible in grey and plain in colour; on the
//!   simulated site this halves the fragmented and missed objects (see [`AblParams::site_colour`]).

use std::fmt;
use std::str::FromStr;

use thiserror::Error;

use crate::image::{BgrImage, GrayImage};
#[cfg(doc)]
use crate::omni::blobs::CleanupParams;

/// Errors of background subtraction; each names the sizes or the field at fault.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum AblError {
    /// A frame of a different size than the first one (the model is per pixel).
    #[error("frame size changed: model is {expected_w}x{expected_h}, frame is {got_w}x{got_h}")]
    SizeChanged { expected_w: usize, expected_h: usize, got_w: usize, got_h: usize },
    /// A frame with no pixels.
    #[error("empty frame ({width}x{height})")]
    EmptyFrame { width: usize, height: usize },
    /// A frame whose buffer length does not match its width × height.
    #[error("frame buffer holds {len} bytes, but {width}x{height} with {channels} channel(s) needs {}", width * height * channels)]
    BadBuffer { width: usize, height: usize, channels: usize, len: usize },
    /// A parameter outside its valid range.
    #[error("invalid ABL parameter {field} = {value}: {why}")]
    InvalidParam { field: &'static str, value: f64, why: &'static str },
    /// An unknown mode name.
    #[error("unknown ABL mode {0:?} (expected \"exact\" or \"site\")")]
    UnknownMode(String),
    /// A frame with other channels than the model was seeded with (grey vs colour), or a colour
    /// frame for a model not configured for colour.
    #[error("frame has {got} channel(s), the background model {expected}")]
    Channels { expected: usize, got: usize },
}

/// Which background model runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AblMode {
    /// bgslibrary-exact 8-bit model (the paper's reference).
    Exact,
    /// Float background with selective update (the site default).
    #[default]
    Site,
}

impl FromStr for AblMode {
    type Err = AblError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "exact" => Ok(AblMode::Exact),
            "site" => Ok(AblMode::Site),
            _ => Err(AblError::UnknownMode(s.to_string())),
        }
    }
}

impl fmt::Display for AblMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            AblMode::Exact => "exact",
            AblMode::Site => "site",
        })
    }
}

/// ABL parameters. `alpha` and `threshold` mean the same in both modes; the other fields are
/// used by [`AblMode::Site`] only.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AblParams {
    pub mode: AblMode,
    /// Learning rate of background pixels, in (0, 1].
    pub alpha: f64,
    /// A pixel is foreground where `|I − B| > threshold` (grey levels).
    pub threshold: f64,
    /// Site: learning rate of pixels currently classed foreground, in [0, alpha].
    pub alpha_fg: f64,
    /// Site: remove the frame-wide median of `I − B` before thresholding (global drift).
    pub global_offset: bool,
    /// Site: effective threshold = max(threshold, noise_k · σ), σ the measured noise of `I − B`;
    /// 0 disables.
    pub noise_k: f64,
    /// Site: a pixel foreground for more than this many frames in a row is taken into the
    /// background at once (0 disables). Selective update alone never absorbs a *ghost* — the
    /// road revealed where an object stood in the first frame, or where a parked car left — so
    /// such blobs would live for `1/alpha_fg` frames; no moving road user covers one pixel for
    /// seconds, so a few seconds is safe (a stopped vehicle joins the background after that time,
    /// as it should).
    pub absorb_after_frames: u32,
    /// Site: colour frames given to [`Abl::apply_bgr`] are compared per channel (module doc);
    /// grey frames still work through [`Abl::apply`]. Exact mode is grey only.
    pub colour: bool,
}

impl AblParams {
    /// bgslibrary's defaults: α = 0.05, threshold 15, 8-bit background.
    pub fn exact() -> Self {
        Self {
            mode: AblMode::Exact,
            alpha: 0.05,
            threshold: 15.0,
            alpha_fg: 0.05,
            global_offset: false,
            noise_k: 0.0,
            absorb_after_frames: 0,
            colour: false,
        }
    }

    /// The site defaults, chosen by measurement: CDnet 2012 highway (real footage, 320x240),
    /// frames 470..1700 inside the ROI, 85/170 ignored, clean-up = [`CleanupParams::default`]
    /// (3x3 open + close, min area 40); [`crate::omni::bgs_eval::score_cdnet`] re-runs it and
    /// `abl_site_study` (tests/omni_pipeline.rs, `--ignored`) prints the whole grid.
    ///
    /// | variant (threshold 15)                        | raw F  | cleaned F | cleaned P / R   |
    /// |-----------------------------------------------|--------|-----------|-----------------|
    /// | exact (bgslibrary, α 0.05, 8-bit)             | 0.585  | 0.634     | 0.511 / 0.836   |
    /// | float bg, α 0.05, learn all                   | 0.586  | 0.638     | 0.513 / 0.845   |
    /// | float, α 0.05, + global offset                | 0.594  | 0.647     | 0.524 / 0.847   |
    /// | float, α 0.05, α_fg 0.005, offset             | 0.742  | 0.845     | 0.790 / 0.910   |
    /// | float, α 0.05, α_fg 0, offset                 | 0.781  | 0.894     | 0.872 / 0.917   |
    /// | float, α 0.02, α_fg 0.002, offset             | 0.767  | 0.889     | 0.863 / 0.917   |
    /// | float, α 0.02, α_fg 0.002, offset, noise_k 5  | 0.796  | 0.883     | 0.889 / 0.877   |
    /// | **float, α 0.01, α_fg 0.001, offset** (site)  | 0.762  | **0.896** | 0.875 / 0.919   |
    /// | float, α 0.01, α_fg 0.001, offset, noise_k 5  | 0.786  | 0.875     | 0.878 / 0.871   |
    /// | float, α 0.005, α_fg 0.0005, offset           | 0.747  | 0.894     | 0.869 / 0.920   |
    ///
    /// Selective update is what matters (+0.25 cleaned F: the ghost trails go); the global offset
    /// adds a little; the noise-adaptive threshold raises raw F but costs recall after clean-up, so
    /// it is off. α_fg = 0 scores about the same but would never absorb a stopped vehicle or a
    /// local lighting change, so foreground keeps a tenth of α.
    pub fn site() -> Self {
        Self {
            mode: AblMode::Site,
            alpha: 0.01,
            threshold: 15.0,
            alpha_fg: 0.001,
            global_offset: true,
            noise_k: 0.0,
            absorb_after_frames: 75,
            colour: false,
        }
    }

    /// [`AblParams::site`] on colour frames (module doc). Not the default because it costs about
    /// 3.5x the ABL time of grey (three float planes; `hybridcam bench omni --abl site-colour`);
    /// on the simulated site it raises MOTA from ~0.48 to ~0.64 (seeds 201/202, 120 s) and on CDnet
    /// highway the cleaned F from 0.923 to 0.949, but the omni and hybrid classification figures
    /// stay where they are (README, "Background subtraction").
    pub fn site_colour() -> Self {
        Self { colour: true, ..Self::site() }
    }

    /// The defaults of a mode.
    pub fn for_mode(mode: AblMode) -> Self {
        match mode {
            AblMode::Exact => Self::exact(),
            AblMode::Site => Self::site(),
        }
    }

    /// Checks the ranges (called by [`Abl::new`]).
    pub fn validate(&self) -> Result<(), AblError> {
        let bad = |field, value, why| Err(AblError::InvalidParam { field, value, why });
        if !(self.alpha > 0.0 && self.alpha <= 1.0) {
            return bad("alpha", self.alpha, "must be in (0, 1]");
        }
        if !(self.threshold >= 0.0 && self.threshold < 255.0) {
            return bad("threshold", self.threshold, "must be in [0, 255)");
        }
        if self.mode == AblMode::Exact && self.threshold.fract() != 0.0 {
            return bad("threshold", self.threshold, "exact mode thresholds whole grey levels");
        }
        if !(self.alpha_fg >= 0.0 && self.alpha_fg <= self.alpha) {
            return bad("alpha_fg", self.alpha_fg, "must be in [0, alpha]");
        }
        if !(self.noise_k >= 0.0 && self.noise_k.is_finite()) {
            return bad("noise_k", self.noise_k, "must be finite and >= 0");
        }
        if self.mode == AblMode::Exact && self.colour {
            return bad("colour", 1.0, "exact mode (bgslibrary's ABL) is grey only");
        }
        Ok(())
    }
}

/// bgslibrary's background update for one pixel: `(I, B) → B'`, computed the way OpenCV does
/// (`convertTo` to f32 with scale 1/255 in f32, `addWeighted` in f64 with f32 inputs and f32
/// output, `convertTo` to u8 with scale 255 in f32, round half to even, saturate).
/// `fused` selects the FMA evaluation of `addWeighted` (OpenCV's AVX2 path) instead of
/// multiply-then-add (SSE2 path / scalar tail); the two give the same byte for α = 0.05 (tested).
pub fn bgs_update_byte(i: u8, b: u8, alpha: f64, fused: bool) -> u8 {
    let scale = (1.0f64 / 255.0) as f32;
    let fi = i as f32 * scale;
    let fb = b as f32 * scale;
    let beta = 1.0 - alpha;
    let w = if fused {
        (fi as f64).mul_add(alpha, (fb as f64).mul_add(beta, 0.0))
    } else {
        fi as f64 * alpha + fb as f64 * beta + 0.0
    };
    let v = (w as f32 * 255.0f32).round_ties_even();
    v.clamp(0.0, 255.0) as u8
}

/// bgslibrary's foreground byte before thresholding: `round_half_even(|If − Bf|·255)`.
pub fn bgs_diff_byte(i: u8, b: u8) -> u8 {
    let scale = (1.0f64 / 255.0) as f32;
    let d = (i as f32 * scale - b as f32 * scale).abs();
    (d * 255.0f32).round_ties_even().clamp(0.0, 255.0) as u8
}

/// Background model state per mode.
#[derive(Debug, Clone)]
enum Model {
    /// Not seeded yet (no frame seen).
    Empty,
    Exact { bg: Vec<u8> },
    /// `age`: consecutive foreground frames per pixel (for ghost absorption).
    Site { bg: Vec<f32>, age: Vec<u16> },
    /// As `Site` with one background plane per channel (B, G, R, `bg[c·n..(c+1)·n]`), planar so
    /// the per-pixel step vectorises; `row`: one frame row split into its three channels.
    SiteColour { bg: Vec<f32>, age: Vec<u16>, scratch: RowScratch },
}

impl Model {
    /// Channels of the frames the model was seeded with (None before the first frame).
    fn channels(&self) -> Option<usize> {
        match self {
            Model::Empty => None,
            Model::Exact { .. } | Model::Site { .. } => Some(1),
            Model::SiteColour { .. } => Some(3),
        }
    }
}

/// The ABL background subtractor. Buffers are allocated on the first frame only.
#[derive(Debug, Clone)]
pub struct Abl {
    params: AblParams,
    /// Exact mode: `lut[(I << 8) | B]` = new background byte.
    lut: Vec<u8>,
    /// Exact mode with α = 0.05: the update is computed arithmetically (see [`exact_step_fast`]);
    /// set only after checking it against the table for all 65,536 pairs.
    fast: bool,
    model: Model,
    width: usize,
    height: usize,
    /// Site: histogram scratch for the median estimates (signed diff, |diff|).
    hist: Vec<u32>,
    /// Site: global offset and noise threshold used on the last frame (for diagnostics).
    last_offset: f32,
    last_threshold: f32,
}

impl Abl {
    /// A fresh model; the first frame given to [`Abl::apply`] becomes the background.
    pub fn new(params: AblParams) -> Result<Self, AblError> {
        params.validate()?;
        let lut = if params.mode == AblMode::Exact {
            let mut lut = vec![0u8; 65536];
            for i in 0..=255u8 {
                for b in 0..=255u8 {
                    lut[(i as usize) << 8 | b as usize] = bgs_update_byte(i, b, params.alpha, false);
                }
            }
            lut
        } else {
            Vec::new()
        };
        let fast = params.mode == AblMode::Exact && fast_path_agrees(&lut);
        Ok(Self {
            params,
            lut,
            fast,
            model: Model::Empty,
            width: 0,
            height: 0,
            hist: vec![0; 512],
            last_offset: 0.0,
            last_threshold: params.threshold as f32,
        })
    }

    pub fn params(&self) -> &AblParams {
        &self.params
    }

    /// Forgets the background; the next frame seeds it again (e.g. after a camera move).
    pub fn reset(&mut self) {
        self.model = Model::Empty;
    }

    /// Site mode: the global offset and effective threshold used on the last frame.
    pub fn last_offset_and_threshold(&self) -> (f32, f32) {
        (self.last_offset, self.last_threshold)
    }

    /// The current background as 8 bits (rounded in site mode), e.g. for display.
    pub fn background_into(&self, out: &mut GrayImage) {
        out.width = self.width;
        out.height = self.height;
        out.data.resize(self.width * self.height, 0);
        match &self.model {
            Model::Empty => out.data.fill(0),
            Model::Exact { bg } => out.data.copy_from_slice(bg),
            Model::Site { bg, .. } => {
                for (o, b) in out.data.iter_mut().zip(bg) {
                    *o = b.round().clamp(0.0, 255.0) as u8;
                }
            }
            Model::SiteColour { bg, .. } => {
                let n = out.data.len();
                for (k, o) in out.data.iter_mut().enumerate() {
                    let px = [bg[k], bg[n + k], bg[2 * n + k]].map(|v| v.round().clamp(0.0, 255.0) as u8);
                    *o = crate::image::gray_of(&px);
                }
            }
        }
    }

    /// Checks a frame of `channels` channels against the model (size, buffer, kind) and sizes
    /// `mask` to it.
    fn check_frame(&self, w: usize, h: usize, len: usize, channels: usize, mask: &mut GrayImage) -> Result<(), AblError> {
        if w == 0 || h == 0 {
            return Err(AblError::EmptyFrame { width: w, height: h });
        }
        if len != w * h * channels {
            return Err(AblError::BadBuffer { width: w, height: h, channels, len });
        }
        if let Some(expected) = self.model.channels() {
            if expected != channels {
                return Err(AblError::Channels { expected, got: channels });
            }
            if (w, h) != (self.width, self.height) {
                return Err(AblError::SizeChanged { expected_w: self.width, expected_h: self.height, got_w: w, got_h: h });
            }
        }
        mask.width = w;
        mask.height = h;
        mask.data.resize(w * h, 0);
        Ok(())
    }

    /// A colour frame the way the configured model takes it: compared in colour when `colour` is
    /// set, else converted to grey (OpenCV's `COLOR_BGR2GRAY`) into `grey` first.
    pub fn apply_frame(&mut self, frame: &BgrImage, grey: &mut GrayImage, mask: &mut GrayImage) -> Result<(), AblError> {
        if self.params.colour {
            self.apply_bgr(frame, mask)
        } else {
            frame.to_gray_into(grey);
            self.apply(grey, mask)
        }
    }

    /// As [`Abl::apply`] for a colour frame (site mode with `colour` set; module doc). The first
    /// frame decides: a model seeded with grey frames refuses colour ones and vice versa.
    pub fn apply_bgr(&mut self, frame: &BgrImage, mask: &mut GrayImage) -> Result<(), AblError> {
        if !self.params.colour {
            return Err(AblError::Channels { expected: 1, got: 3 });
        }
        let (w, h) = (frame.width, frame.height);
        self.check_frame(w, h, frame.data.len(), 3, mask)?;
        let px = &frame.data[..];
        let n = w * h;
        let Model::SiteColour { bg, age, scratch } = &mut self.model else {
            self.width = w;
            self.height = h;
            let bg = (0..3).flat_map(|c| px.iter().skip(c).step_by(3).map(|&v| v as f32)).collect();
            self.model = Model::SiteColour { bg, age: vec![0; n], scratch: RowScratch::default() };
            mask.data.fill(0);
            return Ok(());
        };
        let p = &self.params;
        if p.global_offset || p.noise_k > 0.0 {
            split_sampled_rows(px, w, &mut scratch.sampled);
        }
        let mut offset = [0.0f32; 3];
        if p.global_offset {
            for (c, o) in offset.iter_mut().enumerate() {
                *o = median_signed_diff(sampled_channel_rows(&scratch.sampled, &bg[c * n..(c + 1) * n], w, c), &mut self.hist);
            }
        }
        let mut t = p.threshold as f32;
        if p.noise_k > 0.0 {
            let sigma = (0..3)
                .map(|c| noise_sigma(sampled_channel_rows(&scratch.sampled, &bg[c * n..(c + 1) * n], w, c), offset[c], &mut self.hist))
                .fold(0.0f32, f32::max);
            t = t.max(p.noise_k as f32 * sigma);
        }
        self.last_offset = offset.iter().sum::<f32>() / 3.0;
        self.last_threshold = t;
        let step = ColourStep::new(offset, t, p);
        let (b0, rest) = bg.split_at_mut(n);
        let (b1, b2) = rest.split_at_mut(n);
        let rows = px.chunks_exact(3 * w).zip(mask.data.chunks_exact_mut(w)).zip(age.chunks_exact_mut(w));
        let planes = b0.chunks_exact_mut(w).zip(b1.chunks_exact_mut(w)).zip(b2.chunks_exact_mut(w));
        let mut split = std::mem::take(&mut scratch.channels);
        split.resize(3 * w, 0);
        for (((prow, mrow), arow), ((r0, r1), r2)) in rows.zip(planes) {
            let (p0, rest) = split.split_at_mut(w);
            let (p1, p2) = rest.split_at_mut(w);
            split_row(prow, p0, p1, p2);
            step.row(p0, p1, p2, r0, r1, r2, arow, mrow);
        }
        scratch.channels = split;
        Ok(())
    }

    /// Classifies `frame` into `mask` (0 / 255, resized to the frame) and learns it.
    pub fn apply(&mut self, frame: &GrayImage, mask: &mut GrayImage) -> Result<(), AblError> {
        let (w, h) = (frame.width, frame.height);
        self.check_frame(w, h, frame.data.len(), 1, mask)?;
        let px = &frame.data[..];
        match &mut self.model {
            Model::Empty => {
                self.width = w;
                self.height = h;
                self.model = match self.params.mode {
                    AblMode::Exact => {
                        // bgslibrary copies the frame, then (same call) already learns it once.
                        let mut bg = px.to_vec();
                        learn_exact(&self.lut, px, &mut bg);
                        Model::Exact { bg }
                    }
                    AblMode::Site => Model::Site { bg: px.iter().map(|&v| v as f32).collect(), age: vec![0; px.len()] },
                };
                mask.data.fill(0);
            }
            Model::Exact { bg } => {
                // The threshold was validated to a whole number in [0, 255).
                let t = self.params.threshold as u8;
                if self.fast {
                    exact_step_fast(&self.lut, px, bg, t, &mut mask.data);
                } else {
                    threshold_absdiff(px, bg, t, &mut mask.data);
                    learn_exact(&self.lut, px, bg);
                }
            }
            Model::Site { bg, age } => {
                let p = &self.params;
                let offset = if p.global_offset { median_signed_diff(sampled_rows(px, bg, w), &mut self.hist) } else { 0.0 };
                let mut t = p.threshold as f32;
                if p.noise_k > 0.0 {
                    let sigma = noise_sigma(sampled_rows(px, bg, w), offset, &mut self.hist);
                    t = t.max(p.noise_k as f32 * sigma);
                }
                self.last_offset = offset;
                self.last_threshold = t;
                site_step(px, bg, offset, t, p.alpha as f32, p.alpha_fg as f32, &mut mask.data);
                if p.absorb_after_frames > 0 {
                    absorb_ghosts(px, bg, age, p.absorb_after_frames.min(u16::MAX as u32 - 1) as u16, &mask.data);
                }
            }
            Model::SiteColour { .. } => return Err(AblError::Channels { expected: 3, got: 1 }),
        }
        Ok(())
    }
}

/// `mask = 255 where |I − B| > t else 0` (bytes; vectorises).
fn threshold_absdiff(px: &[u8], bg: &[u8], t: u8, mask: &mut [u8]) {
    for ((m, &i), &b) in mask.iter_mut().zip(px).zip(bg) {
        *m = if i.abs_diff(b) > t { 255 } else { 0 };
    }
}

/// `B ← lut[I, B]` for every pixel; unrolled by 8 so the loads overlap.
fn learn_exact(lut: &[u8], px: &[u8], bg: &mut [u8]) {
    let lut: &[u8; 65536] = match lut.try_into() {
        Ok(l) => l,
        Err(_) => return, // only built in exact mode, always 65,536 entries
    };
    let mut bc = bg.chunks_exact_mut(8);
    let mut pc = px.chunks_exact(8);
    for (b8, p8) in (&mut bc).zip(&mut pc) {
        for k in 0..8 {
            b8[k] = lut[(p8[k] as usize) << 8 | b8[k] as usize];
        }
    }
    for (b, &p) in bc.into_remainder().iter_mut().zip(pc.remainder()) {
        *b = lut[(p as usize) << 8 | *b as usize];
    }
}

/// Pixels per block of the fast exact step (one vector-friendly fixed-size loop).
const FAST_BLOCK: usize = 32;

/// The α = 0.05 update without the table: away from ties, bgslibrary's byte is
/// `B + round(d / 20)` with `d = I − B`, i.e. `B + floor((d + 270) / 20) − 13`, and the division by
/// 20 is an exact 16-bit multiply-high for these operands. At ties (`d ≡ 10 mod 20`) the float
/// rounding decides, so those pixels (rare: a few % of moving-object pixels) take the table.
#[inline(always)]
fn fast_update(i: u8, b: u8) -> (u8, bool) {
    let e = (i as i16 - b as i16 + 270) as u16; // 15 ..= 525
    let q = ((e as u32 * 3277) >> 16) as u16; // floor(e / 20)
    let tie = e == q * 20;
    ((b as i16 + q as i16 - 13) as u8, tie)
}

/// Whether [`fast_update`] equals the table on every non-tie pair (true for α = 0.05 only).
fn fast_path_agrees(lut: &[u8]) -> bool {
    (0..65536usize).all(|k| {
        let (i, b) = ((k >> 8) as u8, k as u8);
        let (v, tie) = fast_update(i, b);
        tie || lut.get(k) == Some(&v)
    })
}

/// Exact-mode mask and update in one pass, blocks of [`FAST_BLOCK`] pixels: the arithmetic
/// update and the mask vectorise; blocks holding a tie patch those pixels from the table.
fn exact_step_fast(lut: &[u8], px: &[u8], bg: &mut [u8], t: u8, mask: &mut [u8]) {
    let Ok(lut) = <&[u8; 65536]>::try_from(lut) else { return };
    let mut bc = bg.chunks_exact_mut(FAST_BLOCK);
    let mut pc = px.chunks_exact(FAST_BLOCK);
    let mut mc = mask.chunks_exact_mut(FAST_BLOCK);
    for ((b, p), m) in (&mut bc).zip(&mut pc).zip(&mut mc) {
        let mut old = [0u8; FAST_BLOCK];
        old.copy_from_slice(b);
        let mut ties = 0u8;
        for k in 0..FAST_BLOCK {
            let (i, ob) = (p[k], old[k]);
            m[k] = if i.abs_diff(ob) > t { 255 } else { 0 };
            let (v, tie) = fast_update(i, ob);
            b[k] = v;
            ties |= tie as u8;
        }
        if ties != 0 {
            for k in 0..FAST_BLOCK {
                if fast_update(p[k], old[k]).1 {
                    b[k] = lut[(p[k] as usize) << 8 | old[k] as usize];
                }
            }
        }
    }
    let (b, p, m) = (bc.into_remainder(), pc.remainder(), mc.into_remainder());
    threshold_absdiff(p, b, t, m);
    learn_exact(lut, p, b);
}

/// One site-mode step: mask against the offset-corrected background, then selective update.
fn site_step(px: &[u8], bg: &mut [f32], offset: f32, t: f32, a_bg: f32, a_fg: f32, mask: &mut [u8]) {
    for ((m, &i), b) in mask.iter_mut().zip(px).zip(bg.iter_mut()) {
        // Follow the global brightness offset for every pixel, then learn the residual.
        let bb = *b + offset;
        let d = i as f32 - bb;
        let fg = d.abs() > t;
        *m = if fg { 255 } else { 0 };
        let a = if fg { a_fg } else { a_bg };
        *b = bb + a * d;
    }
}

/// Counts consecutive foreground frames per pixel and resets the background of pixels that have
/// been foreground for longer than `after` frames to the current frame (ghost absorption).
fn absorb_ghosts(px: &[u8], bg: &mut [f32], age: &mut [u16], after: u16, mask: &[u8]) {
    for (((a, b), &i), &m) in age.iter_mut().zip(bg.iter_mut()).zip(px).zip(mask) {
        if m == 0 {
            *a = 0;
        } else if *a >= after {
            *b = i as f32;
            *a = 0;
        } else {
            *a += 1;
        }
    }
}

/// One colour site-mode frame's constants, applied row by row ([`ColourStep::row`]).
struct ColourStep {
    offset: [f32; 3],
    t: f32,
    a_bg: f32,
    a_fg: f32,
    /// Ghost absorption after this many foreground frames (None: off).
    absorb_after: Option<u16>,
}

/// The frame row split into its B, G, R planes (reused between rows and frames).
#[derive(Debug, Clone, Default)]
struct RowScratch {
    channels: Vec<u8>,
    /// The rows the global statistics sample, split the same way.
    sampled: Vec<u8>,
}

impl ColourStep {
    fn new(offset: [f32; 3], t: f32, p: &AblParams) -> Self {
        Self {
            offset,
            t,
            a_bg: p.alpha as f32,
            a_fg: p.alpha_fg as f32,
            absorb_after: (p.absorb_after_frames > 0).then(|| p.absorb_after_frames.min(u16::MAX as u32 - 1) as u16),
        }
    }

    /// [`site_step`] then [`absorb_ghosts`] for one row of three channel planes: foreground where
    /// any channel differs by more than `t`, every channel learning at the rate the pixel's class
    /// gives. Each plane is its own argument (not an array of slices) so the compiler knows they
    /// do not alias and vectorises the loop.
    #[allow(clippy::too_many_arguments)]
    fn row(&self, p0: &[u8], p1: &[u8], p2: &[u8], b0: &mut [f32], b1: &mut [f32], b2: &mut [f32], age: &mut [u16], mask: &mut [u8]) {
        let n = mask.len();
        let (p0, p1, p2, b0, b1, b2) = (&p0[..n], &p1[..n], &p2[..n], &mut b0[..n], &mut b1[..n], &mut b2[..n]);
        let ([o0, o1, o2], t) = (self.offset, self.t);
        for x in 0..n {
            let (c0, c1, c2) = (b0[x] + o0, b1[x] + o1, b2[x] + o2);
            let (d0, d1, d2) = (p0[x] as f32 - c0, p1[x] as f32 - c1, p2[x] as f32 - c2);
            // Three compares, not `f32::max` (its NaN rule keeps the loop scalar).
            let fg = (d0.abs() > t) | (d1.abs() > t) | (d2.abs() > t);
            mask[x] = if fg { 255 } else { 0 };
            let a = if fg { self.a_fg } else { self.a_bg };
            b0[x] = c0 + a * d0;
            b1[x] = c1 + a * d1;
            b2[x] = c2 + a * d2;
        }
        let Some(after) = self.absorb_after else { return };
        for x in 0..n.min(age.len()) {
            if mask[x] == 0 {
                age[x] = 0;
            } else if age[x] >= after {
                (b0[x], b1[x], b2[x]) = (p0[x] as f32, p1[x] as f32, p2[x] as f32);
                age[x] = 0;
            } else {
                age[x] += 1;
            }
        }
    }
}

/// Rows sampled by the global statistics (every 8th row keeps them cheap and still robust).
const STAT_ROW_STEP: usize = 8;

/// (frame row, background row) of the rows the global statistics sample, grey.
fn sampled_rows<'a>(px: &'a [u8], bg: &'a [f32], w: usize) -> impl Iterator<Item = (&'a [u8], &'a [f32])> + 'a {
    px.chunks_exact(w).step_by(STAT_ROW_STEP).zip(bg.chunks_exact(w).step_by(STAT_ROW_STEP))
}

/// The sampled rows of an interleaved B, G, R frame as three planes (B rows, then G, then R).
fn split_sampled_rows(px: &[u8], w: usize, out: &mut Vec<u8>) {
    let rows = px.len() / (3 * w);
    let sampled = rows.div_ceil(STAT_ROW_STEP);
    out.resize(3 * sampled * w, 0);
    let (o0, rest) = out.split_at_mut(sampled * w);
    let (o1, o2) = rest.split_at_mut(sampled * w);
    let planes = o0.chunks_exact_mut(w).zip(o1.chunks_exact_mut(w)).zip(o2.chunks_exact_mut(w));
    for (row, ((r0, r1), r2)) in px.chunks_exact(3 * w).step_by(STAT_ROW_STEP).zip(planes) {
        split_row(row, r0, r1, r2);
    }
}

/// One interleaved B, G, R row into its three channel rows.
fn split_row(row: &[u8], r0: &mut [u8], r1: &mut [u8], r2: &mut [u8]) {
    for (((v, a), b), c) in row.chunks_exact(3).zip(r0.iter_mut()).zip(r1.iter_mut()).zip(r2.iter_mut()) {
        (*a, *b, *c) = (v[0], v[1], v[2]);
    }
}

/// Channel `c`'s (frame row, background row) of the sampled rows: `sampled` from
/// [`split_sampled_rows`], `plane` the channel's background plane.
fn sampled_channel_rows<'a>(sampled: &'a [u8], plane: &'a [f32], w: usize, c: usize) -> impl Iterator<Item = (&'a [u8], &'a [f32])> + 'a {
    let per_plane = sampled.len() / 3;
    sampled[c * per_plane..(c + 1) * per_plane].chunks_exact(w).zip(plane.chunks_exact(w).step_by(STAT_ROW_STEP))
}

/// Median of `I − B` over the sampled (frame row, background row) pairs, at 1-level resolution
/// (histogram of rounded values).
fn median_signed_diff<'a>(rows: impl Iterator<Item = (&'a [u8], &'a [f32])>, hist: &mut [u32]) -> f32 {
    hist.fill(0);
    let mut n = 0u32;
    for (prow, brow) in rows {
        for (&i, &b) in prow.iter().zip(brow) {
            // Bin k holds d in [k − 255.5, k − 254.5); truncating a positive value is floor, and
            // avoids a libm `round` call per pixel.
            let d = (i as f32 - b + 255.5).clamp(0.0, 510.0) as usize;
            if let Some(h) = hist.get_mut(d) {
                *h += 1;
                n += 1;
            }
        }
    }
    median_bin(hist, n) as f32 - 255.0
}

/// Robust noise σ of `I − B − offset` over the sampled (frame row, background row) pairs:
/// 1.4826 · median |·|.
fn noise_sigma<'a>(rows: impl Iterator<Item = (&'a [u8], &'a [f32])>, offset: f32, hist: &mut [u32]) -> f32 {
    hist.fill(0);
    let mut n = 0u32;
    // Half-level bins: |d| in [k/2, (k+1)/2) goes to bin k.
    for (prow, brow) in rows {
        for (&i, &b) in prow.iter().zip(brow) {
            let d = ((i as f32 - b - offset).abs() * 2.0).min(511.0) as usize;
            if let Some(h) = hist.get_mut(d) {
                *h += 1;
                n += 1;
            }
        }
    }
    let m = (median_bin(hist, n) as f32 + 0.5) * 0.5;
    1.4826 * m
}

/// Index of the bin holding the median of `n` counted samples.
fn median_bin(hist: &[u32], n: u32) -> usize {
    let half = n.div_ceil(2);
    let mut acc = 0u32;
    for (k, &c) in hist.iter().enumerate() {
        acc += c;
        if acc >= half && acc > 0 {
            return k;
        }
    }
    hist.len() / 2
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lut_equals_formula_for_every_pair_and_both_opencv_paths() {
        let abl = Abl::new(AblParams::exact()).unwrap();
        for i in 0..=255u8 {
            for b in 0..=255u8 {
                let slow = bgs_update_byte(i, b, 0.05, false);
                assert_eq!(abl.lut[(i as usize) << 8 | b as usize], slow, "I={i} B={b}");
                assert_eq!(bgs_update_byte(i, b, 0.05, true), slow, "FMA path I={i} B={b}");
            }
        }
    }

    #[test]
    fn fast_exact_step_equals_table_path() {
        let abl = Abl::new(AblParams::exact()).unwrap();
        assert!(abl.fast, "α = 0.05 must take the arithmetic path");
        let mut slow_p = AblParams::exact();
        slow_p.alpha = 0.07;
        assert!(!Abl::new(slow_p).unwrap().fast, "other α use the table");
        // Every (I, B) pair once, in a length that leaves a remainder block.
        let n = 65536 + 7;
        let px: Vec<u8> = (0..n).map(|k| (k >> 8) as u8).collect();
        let bg0: Vec<u8> = (0..n).map(|k| k as u8).collect();
        let (mut bg_fast, mut bg_slow) = (bg0.clone(), bg0.clone());
        let (mut m_fast, mut m_slow) = (vec![0u8; n], vec![0u8; n]);
        exact_step_fast(&abl.lut, &px, &mut bg_fast, 15, &mut m_fast);
        threshold_absdiff(&px, &bg_slow.clone(), 15, &mut m_slow);
        learn_exact(&abl.lut, &px, &mut bg_slow);
        assert_eq!(m_fast, m_slow);
        assert_eq!(bg_fast, bg_slow);
    }

    #[test]
    fn bgs_diff_byte_is_integer_absdiff_for_every_pair() {
        for i in 0..=255u8 {
            for b in 0..=255u8 {
                assert_eq!(bgs_diff_byte(i, b), i.abs_diff(b), "I={i} B={b}");
            }
        }
    }

    #[test]
    fn update_byte_hand_values() {
        // 0.05·255 = 12.75 → 13; 0.95·100 + 0.05·200 = 105 exactly (float error decides ties).
        assert_eq!(bgs_update_byte(255, 0, 0.05, false), 13);
        assert_eq!(bgs_update_byte(200, 100, 0.05, false), 105);
        // A difference with α·diff < 0.5 is never absorbed (the drift problem of exact mode).
        assert_eq!(bgs_update_byte(109, 100, 0.05, false), 100);
        assert_eq!(bgs_update_byte(111, 100, 0.05, false), 101);
    }

    #[test]
    fn first_frame_mask_is_empty_then_strictly_greater_than_threshold() {
        let mut abl = Abl::new(AblParams::exact()).unwrap();
        let mut f = GrayImage::new(4, 1);
        f.data = vec![100; 4];
        let mut m = GrayImage::new(0, 0);
        abl.apply(&f, &mut m).unwrap();
        assert_eq!(m.data, vec![0; 4]);
        f.data = vec![115, 116, 84, 85];
        abl.apply(&f, &mut m).unwrap();
        assert_eq!(m.data, vec![0, 255, 255, 0]);
    }

    #[test]
    fn size_change_and_empty_frames_are_errors_naming_sizes() {
        let mut abl = Abl::new(AblParams::site()).unwrap();
        let mut m = GrayImage::new(0, 0);
        let e = abl.apply(&GrayImage::new(0, 5), &mut m).unwrap_err();
        assert_eq!(e, AblError::EmptyFrame { width: 0, height: 5 });
        abl.apply(&GrayImage::new(8, 6), &mut m).unwrap();
        let e = abl.apply(&GrayImage::new(6, 8), &mut m).unwrap_err();
        assert_eq!(e.to_string(), "frame size changed: model is 8x6, frame is 6x8");
    }

    #[test]
    fn mode_parses_and_params_validate() {
        assert_eq!("exact".parse::<AblMode>().unwrap(), AblMode::Exact);
        assert_eq!(" Site ".parse::<AblMode>().unwrap(), AblMode::Site);
        assert!("mog".parse::<AblMode>().is_err());
        let mut p = AblParams::site();
        p.alpha_fg = 0.5;
        assert!(matches!(Abl::new(p), Err(AblError::InvalidParam { field: "alpha_fg", .. })));
        let mut p = AblParams::exact();
        p.threshold = 15.5;
        assert!(Abl::new(p).is_err());
    }

    #[test]
    fn site_mode_absorbs_a_first_frame_ghost_after_the_set_time() {
        let empty = GrayImage { width: 16, height: 8, data: vec![100; 128] };
        let mut with_object = empty.clone();
        for x in 4..8 {
            with_object.set(x, 3, 200);
        }
        let fg = |abl: &mut Abl, f: &GrayImage| {
            let mut m = GrayImage::new(0, 0);
            abl.apply(f, &mut m).unwrap();
            m.data.iter().filter(|&&v| v == 255).count()
        };
        let mut kept = Abl::new(AblParams { absorb_after_frames: 0, ..AblParams::site() }).unwrap();
        let mut absorbing = Abl::new(AblParams { absorb_after_frames: 10, ..AblParams::site() }).unwrap();
        fg(&mut kept, &with_object);
        fg(&mut absorbing, &with_object);
        for frame in 1..=30 {
            let (a, b) = (fg(&mut kept, &empty), fg(&mut absorbing, &empty));
            assert_eq!(a, 4, "without absorption the ghost stays (frame {frame})");
            assert_eq!(b, if frame <= 11 { 4 } else { 0 }, "frame {frame}");
        }
    }

    #[test]
    fn site_mode_follows_global_drift_without_false_positives() {
        let mut abl = Abl::new(AblParams::site()).unwrap();
        let mut f = GrayImage::new(64, 64);
        let mut m = GrayImage::new(0, 0);
        for k in 0..300 {
            let level = 60.0 + 0.3 * k as f32; // 90 levels over 300 frames
            for (idx, p) in f.data.iter_mut().enumerate() {
                *p = (level + ((idx * 7919) % 5) as f32).round() as u8;
            }
            abl.apply(&f, &mut m).unwrap();
            assert!(m.data.iter().all(|&v| v == 0), "false positives at frame {k}");
        }
    }

    /// A red object on a green background of the same grey level (0.299·R ≈ 0.587·G).
    fn same_grey_scene(with_object: bool) -> BgrImage {
        let mut f = BgrImage::new(16, 8);
        for y in 0..8 {
            for x in 0..16 {
                let red = with_object && (4..8).contains(&x) && y == 3;
                f.set(x, y, if red { [0, 0, 200] } else { [0, 102, 0] });
            }
        }
        f
    }

    #[test]
    fn colour_mode_sees_an_object_of_the_background_grey_level() {
        assert_eq!(same_grey_scene(true).to_gray().data, same_grey_scene(false).to_gray().data, "same grey");
        let count = |m: &GrayImage| m.data.iter().filter(|&&v| v == 255).count();
        let mut m = GrayImage::new(0, 0);
        let mut colour = Abl::new(AblParams::site_colour()).unwrap();
        let mut grey = Abl::new(AblParams::site()).unwrap();
        colour.apply_bgr(&same_grey_scene(false), &mut m).unwrap();
        grey.apply(&same_grey_scene(false).to_gray(), &mut m).unwrap();
        colour.apply_bgr(&same_grey_scene(true), &mut m).unwrap();
        assert_eq!(count(&m), 4, "colour finds the object");
        grey.apply(&same_grey_scene(true).to_gray(), &mut m).unwrap();
        assert_eq!(count(&m), 0, "grey cannot");
        // The object's pixels learn at alpha_fg, the rest at alpha: the background stays green.
        let mut bg = GrayImage::new(0, 0);
        colour.background_into(&mut bg);
        assert_eq!(bg.get(5, 3), same_grey_scene(false).to_gray().get(5, 3));
    }

    #[test]
    fn colour_and_grey_frames_do_not_mix_in_one_model() {
        let mut m = GrayImage::new(0, 0);
        let mut abl = Abl::new(AblParams::site_colour()).unwrap();
        abl.apply_bgr(&same_grey_scene(false), &mut m).unwrap();
        let e = abl.apply(&GrayImage::new(16, 8), &mut m).unwrap_err();
        assert_eq!(e.to_string(), "frame has 1 channel(s), the background model 3");
        let mut grey_only = Abl::new(AblParams::site()).unwrap();
        assert_eq!(grey_only.apply_bgr(&same_grey_scene(false), &mut m).unwrap_err(), AblError::Channels { expected: 1, got: 3 });
        // A grey frame still seeds a colour-capable model (a grey video source).
        let mut abl = Abl::new(AblParams::site_colour()).unwrap();
        abl.apply(&GrayImage::new(16, 8), &mut m).unwrap();
        assert!(abl.apply_bgr(&same_grey_scene(false), &mut m).is_err());
        let short = BgrImage { width: 16, height: 8, data: vec![0; 16 * 8] };
        let e = Abl::new(AblParams::site_colour()).unwrap().apply_bgr(&short, &mut m).unwrap_err();
        assert_eq!(e.to_string(), "frame buffer holds 128 bytes, but 16x8 with 3 channel(s) needs 384");
        assert!(matches!(Abl::new(AblParams { colour: true, ..AblParams::exact() }), Err(AblError::InvalidParam { field: "colour", .. })));
    }

    #[test]
    fn colour_mode_follows_drift_and_absorbs_ghosts_like_grey_mode() {
        let mut abl = Abl::new(AblParams { absorb_after_frames: 10, ..AblParams::site_colour() }).unwrap();
        let mut m = GrayImage::new(0, 0);
        let mut f = BgrImage::new(32, 32);
        for k in 0..200 {
            let level = 60.0 + 0.4 * k as f32;
            for (idx, p) in f.data.iter_mut().enumerate() {
                *p = (level + ((idx * 7919) % 5) as f32 + (idx % 3) as f32 * 20.0).round() as u8;
            }
            abl.apply_bgr(&f, &mut m).unwrap();
            assert!(m.data.iter().all(|&v| v == 0), "false positives at frame {k}");
        }
        // A first-frame object leaves a ghost that goes after the set time.
        let mut abl = Abl::new(AblParams { absorb_after_frames: 10, ..AblParams::site_colour() }).unwrap();
        abl.apply_bgr(&same_grey_scene(true), &mut m).unwrap();
        let counts: Vec<usize> = (0..14)
            .map(|_| {
                abl.apply_bgr(&same_grey_scene(false), &mut m).unwrap();
                m.data.iter().filter(|&&v| v == 255).count()
            })
            .collect();
        assert_eq!(counts, [4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 0, 0, 0]);
    }

    #[test]
    fn median_bin_of_known_histogram() {
        assert_eq!(median_bin(&[1, 1, 5, 1], 8), 2);
        assert_eq!(median_bin(&[0, 0, 0], 0), 1);
    }
}
