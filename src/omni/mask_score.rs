//! Scoring foreground masks against CDnet-style ground truth (precision, recall, F-measure).
//!
//! CDnet ground-truth labels: 0 static, 50 hard shadow (both negative), 85 outside the region of
//! interest and 170 unknown motion (both ignored), 255 motion (positive). A region-of-interest
//! image (non-zero = inside) may restrict the scored pixels further.

use thiserror::Error;

use crate::image::GrayImage;

/// Errors of mask scoring; each names the image and both sizes.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ScoreError {
    #[error("{what} is {got_w}x{got_h}, but the mask is {mask_w}x{mask_h}")]
    SizeMismatch { what: &'static str, mask_w: usize, mask_h: usize, got_w: usize, got_h: usize },
}

/// Pixel counts of a mask against ground truth, summed over any number of frames.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MaskCounts {
    pub tp: u64,
    pub fp: u64,
    pub fn_: u64,
    pub tn: u64,
}

impl MaskCounts {
    /// Adds one frame: `mask` non-zero = foreground; `gt` in CDnet labels; `roi` non-zero = scored.
    pub fn add(&mut self, mask: &GrayImage, gt: &GrayImage, roi: Option<&GrayImage>) -> Result<(), ScoreError> {
        let check = |what, im: &GrayImage| {
            if (im.width, im.height) != (mask.width, mask.height) || im.data.len() != mask.data.len() {
                Err(ScoreError::SizeMismatch {
                    what,
                    mask_w: mask.width,
                    mask_h: mask.height,
                    got_w: im.width,
                    got_h: im.height,
                })
            } else {
                Ok(())
            }
        };
        check("ground truth", gt)?;
        if let Some(r) = roi {
            check("ROI", r)?;
        }
        for (k, (&m, &g)) in mask.data.iter().zip(&gt.data).enumerate() {
            if g == 85 || g == 170 || roi.is_some_and(|r| r.data[k] == 0) {
                continue;
            }
            match (m != 0, g == 255) {
                (true, true) => self.tp += 1,
                (true, false) => self.fp += 1,
                (false, true) => self.fn_ += 1,
                (false, false) => self.tn += 1,
            }
        }
        Ok(())
    }
    /// TP / (TP + FP); 0 when nothing was detected.
    pub fn precision(&self) -> f64 {
        ratio(self.tp, self.tp + self.fp)
    }
    /// TP / (TP + FN); 0 when there was nothing to detect.
    pub fn recall(&self) -> f64 {
        ratio(self.tp, self.tp + self.fn_)
    }
    /// 2PR / (P + R); 0 when both are 0.
    pub fn f_measure(&self) -> f64 {
        let (p, r) = (self.precision(), self.recall());
        if p + r == 0.0 {
            0.0
        } else {
            2.0 * p * r / (p + r)
        }
    }
}

fn ratio(a: u64, b: u64) -> f64 {
    if b == 0 {
        0.0
    } else {
        a as f64 / b as f64
    }
}

/// Scores a sequence of (mask, ground truth) frames inside an optional ROI; returns the summed
/// counts (call [`MaskCounts::f_measure`] on them).
pub fn mask_f_measure<'a, I>(frames: I, roi: Option<&GrayImage>) -> Result<MaskCounts, ScoreError>
where
    I: IntoIterator<Item = (&'a GrayImage, &'a GrayImage)>,
{
    let mut c = MaskCounts::default();
    for (m, g) in frames {
        c.add(m, g, roi)?;
    }
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn img(w: usize, data: &[u8]) -> GrayImage {
        GrayImage { width: w, height: data.len() / w, data: data.to_vec() }
    }

    #[test]
    fn hand_counted_frame() {
        let mask = img(3, &[255, 255, 0, 0, 255, 0]);
        let gt = img(3, &[255, 50, 255, 0, 170, 85]);
        let c = mask_f_measure([(&mask, &gt)], None).unwrap();
        assert_eq!(c, MaskCounts { tp: 1, fp: 1, fn_: 1, tn: 1 });
        assert!((c.f_measure() - 0.5).abs() < 1e-12);
        let roi = img(3, &[255, 0, 255, 255, 255, 255]);
        let c = mask_f_measure([(&mask, &gt)], Some(&roi)).unwrap();
        assert_eq!(c, MaskCounts { tp: 1, fp: 0, fn_: 1, tn: 1 });
        assert!((c.f_measure() - 2.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn size_mismatch_names_the_image() {
        let e = mask_f_measure([(&img(2, &[0; 4]), &img(4, &[0; 4]))], None).unwrap_err();
        assert_eq!(e.to_string(), "ground truth is 4x1, but the mask is 2x2");
    }
}
