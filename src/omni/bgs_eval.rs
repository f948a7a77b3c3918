//! Scoring the background subtraction on a CDnet sequence (F-measure of raw and cleaned masks).
//!
//! A CDnet folder holds `input.avi` (or `input/in%06d.jpg`), `groundtruth/gt%06d.png` (number =
//! 0-based frame + 1), `ROI.bmp` and `temporalROI.txt` (first and last scored frame numbers).
//! [`CdnetSequence::load`] reads it once so many parameter sets can be scored quickly
//! ([`CdnetSequence::score`]); [`score_cdnet`] does both for one set (what the CLI calls).

use std::path::{Path, PathBuf};

use serde::Serialize;
use thiserror::Error;

use super::abl::{Abl, AblError, AblParams};
use super::blobs::{BlobError, BlobExtractor, CleanupParams};
use super::mask_score::{MaskCounts, ScoreError};
use crate::image::{BgrImage, GrayImage};
use crate::video::{read_gray, VideoError, VideoReader};

/// Errors of CDnet scoring; each names the file or frame.
#[derive(Debug, Error)]
pub enum BgsEvalError {
    #[error(transparent)]
    Video(#[from] VideoError),
    #[error("{path}: {why}")]
    Layout { path: PathBuf, why: String },
    #[error("frame {frame}: {source}")]
    Abl { frame: usize, source: AblError },
    #[error("frame {frame}: {source}")]
    Blob { frame: usize, source: BlobError },
    #[error("frame {frame}: {source}")]
    Score { frame: usize, source: ScoreError },
}

/// Per-pixel truth after the ROI and the ignore labels are folded in.
const NEG: u8 = 0;
const POS: u8 = 1;
const SKIP: u8 = 2;

/// A CDnet sequence in memory: colour frames and the scored frames' folded truth.
#[derive(Debug, Clone)]
pub struct CdnetSequence {
    pub dir: PathBuf,
    /// Colour frames; grey models get them converted as the omni loop converts them.
    pub frames: Vec<BgrImage>,
    /// 0-based index of the first scored frame.
    pub first_scored: usize,
    /// Folded truth (0 negative, 1 positive, 2 ignored) of frames `first_scored..`.
    truth: Vec<Vec<u8>>,
}

/// F-measure figures of one parameter set on one sequence.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CdnetScores {
    pub frames_scored: usize,
    pub raw_f: f64,
    pub raw_precision: f64,
    pub raw_recall: f64,
    pub cleaned_f: f64,
    pub cleaned_precision: f64,
    pub cleaned_recall: f64,
}

fn layout(path: &Path, why: impl Into<String>) -> BgsEvalError {
    BgsEvalError::Layout { path: path.to_path_buf(), why: why.into() }
}

impl CdnetSequence {
    /// Reads `dir` (see the module doc). The temporal ROI's last frame is clipped to the video.
    pub fn load(dir: &Path) -> Result<Self, BgsEvalError> {
        let troi = dir.join("temporalROI.txt");
        let text = std::fs::read_to_string(&troi).map_err(|e| layout(&troi, e.to_string()))?;
        let nums: Vec<usize> = text.split_whitespace().filter_map(|t| t.parse().ok()).collect();
        let [first, last] = nums[..] else {
            return Err(layout(&troi, format!("expected two frame numbers, found {text:?}")));
        };
        if first == 0 || last < first {
            return Err(layout(&troi, format!("bad frame range {first}..{last}")));
        }
        let roi_path = dir.join("ROI.bmp");
        let roi = read_gray(&roi_path)?;
        let video = dir.join("input.avi");
        let source = if video.exists() {
            video.to_string_lossy().into_owned()
        } else {
            dir.join("input/in%06d.jpg").to_string_lossy().into_owned()
        };
        let mut reader = VideoReader::open(&source)?;
        let mut bgr = BgrImage::new(0, 0);
        let mut frames = Vec::new();
        while frames.len() < last && reader.read_bgr(&mut bgr)? {
            frames.push(bgr.clone());
        }
        let Some(f0) = frames.first() else {
            return Err(layout(Path::new(&source), "no frames"));
        };
        if (roi.width, roi.height) != (f0.width, f0.height) {
            return Err(layout(
                &roi_path,
                format!("is {}x{}, the frames are {}x{}", roi.width, roi.height, f0.width, f0.height),
            ));
        }
        let first_scored = first - 1;
        let mut truth = Vec::new();
        for k in first_scored..frames.len() {
            let gp = dir.join(format!("groundtruth/gt{:06}.png", k + 1));
            let gt = read_gray(&gp)?;
            if (gt.width, gt.height) != (roi.width, roi.height) {
                return Err(layout(&gp, format!("is {}x{}, the ROI is {}x{}", gt.width, gt.height, roi.width, roi.height)));
            }
            truth.push(
                gt.data
                    .iter()
                    .zip(&roi.data)
                    .map(|(&g, &r)| match (g, r) {
                        (_, 0) | (85, _) | (170, _) => SKIP,
                        (255, _) => POS,
                        _ => NEG,
                    })
                    .collect(),
            );
        }
        Ok(Self { dir: dir.to_path_buf(), frames, first_scored, truth })
    }

    /// Runs ABL with `params` and the clean-up from the first frame and scores the raw and
    /// cleaned masks of the scored frames.
    pub fn score(&self, params: &AblParams, cleanup: &CleanupParams) -> Result<CdnetScores, BgsEvalError> {
        let mut abl = Abl::new(*params).map_err(|source| BgsEvalError::Abl { frame: 0, source })?;
        let mut ex = BlobExtractor::new(*cleanup).map_err(|source| BgsEvalError::Blob { frame: 0, source })?;
        let (mut mask, mut grey) = (GrayImage::new(0, 0), GrayImage::new(0, 0));
        let (mut raw, mut cleaned) = (MaskCounts::default(), MaskCounts::default());
        for (k, f) in self.frames.iter().enumerate() {
            abl.apply_frame(f, &mut grey, &mut mask).map_err(|source| BgsEvalError::Abl { frame: k, source })?;
            if k < self.first_scored {
                continue;
            }
            ex.extract(&mask).map_err(|source| BgsEvalError::Blob { frame: k, source })?;
            let truth = &self.truth[k - self.first_scored];
            if truth.len() != mask.data.len() {
                return Err(BgsEvalError::Score {
                    frame: k,
                    source: ScoreError::SizeMismatch {
                        what: "ground truth",
                        mask_w: mask.width,
                        mask_h: mask.height,
                        got_w: truth.len(),
                        got_h: 1,
                    },
                });
            }
            count(&mask.data, truth, &mut raw);
            count(&ex.cleaned_mask().data, truth, &mut cleaned);
        }
        Ok(CdnetScores {
            frames_scored: self.truth.len(),
            raw_f: raw.f_measure(),
            raw_precision: raw.precision(),
            raw_recall: raw.recall(),
            cleaned_f: cleaned.f_measure(),
            cleaned_precision: cleaned.precision(),
            cleaned_recall: cleaned.recall(),
        })
    }
}

/// F-measure figures of masks written to files (e.g. by `hybridcam detect --masks-out`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MaskFileScores {
    pub frames_scored: usize,
    pub f_measure: f64,
    pub precision: f64,
    pub recall: f64,
}

impl CdnetSequence {
    /// Scores the masks `masks_dir/%06d.png` (0-based frame index) of the scored frames.
    pub fn score_mask_files(&self, masks_dir: &Path) -> Result<MaskFileScores, BgsEvalError> {
        let mut c = MaskCounts::default();
        for (j, truth) in self.truth.iter().enumerate() {
            let k = self.first_scored + j;
            let path = masks_dir.join(format!("{k:06}.png"));
            let mask = read_gray(&path)?;
            if mask.data.len() != truth.len() {
                return Err(layout(&path, format!("is {}x{}, the ground truth has {} pixels", mask.width, mask.height, truth.len())));
            }
            count(&mask.data, truth, &mut c);
        }
        Ok(MaskFileScores { frames_scored: self.truth.len(), f_measure: c.f_measure(), precision: c.precision(), recall: c.recall() })
    }
}

fn count(mask: &[u8], truth: &[u8], c: &mut MaskCounts) {
    let mut n = [[0u64; 3]; 2];
    for (&m, &t) in mask.iter().zip(truth) {
        n[(m != 0) as usize][t as usize] += 1;
    }
    c.tp += n[1][POS as usize];
    c.fp += n[1][NEG as usize];
    c.fn_ += n[0][POS as usize];
    c.tn += n[0][NEG as usize];
}

/// Loads the CDnet sequence in `dir` and scores one parameter set (for the CLI).
pub fn score_cdnet(dir: &Path, params: &AblParams, cleanup: &CleanupParams) -> Result<CdnetScores, BgsEvalError> {
    CdnetSequence::load(dir)?.score(params, cleanup)
}
