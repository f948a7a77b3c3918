//! Per-track box-size model: what a track's box should look like when this frame's blob does not
//! show the whole object.
//!
//! Background subtraction often returns only part of an object for a frame or two (a car whose
//! paint matches the road, a pedestrian's legs lost to the opening). Reporting that blob's box as
//! the track's box is a miss *and* a false positive under IoU scoring, and it drags the Kalman
//! filter off the object. A track therefore keeps a smoothed width and height of its object; an
//! axis of a detection's box that is much shorter than the model is replaced by the model's
//! extent, placed as close to the prediction as the detection allows (containing it). The model
//! follows the size changes of the fisheye (objects grow towards the image centre) by an
//! exponential update on the axes that agree, and gives in to a detection that disagrees for
//! several frames in a row (the object really changed, e.g. it is now partly hidden).

use crate::geom::Rect;

/// One axis of [`BoxModel::fit`]: a short detection is filled out to the kept `size` (placed as
/// near the predicted centre as the detection allows, [`place_axis`]); otherwise it stands
/// and, unless it is much longer than the kept size, updates it by `alpha`.
fn fit_axis(size: &mut f64, pred_centre: f64, (det_lo, det_len): (f64, f64), short: bool, long: bool, alpha: f64) -> (f64, f64) {
    if short {
        return (place_axis(pred_centre - *size / 2.0, *size, det_lo, det_lo + det_len), *size);
    }
    if !long {
        *size += alpha * (det_len - *size);
    }
    (det_lo, det_len)
}

/// Placement of an interval of length `len` with respect to a detected interval `[d0, d1]`:
/// inside it when it fits, containing it otherwise, in both cases as near to `start` as possible.
pub fn place_axis(start: f64, len: f64, d0: f64, d1: f64) -> f64 {
    if len <= d1 - d0 {
        start.clamp(d0, d1 - len)
    } else {
        start.clamp(d1 - len, d0)
    }
}

/// How [`BoxModel::fit`] judges a detection (the tracker's configuration, validated there).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitParams {
    /// An extent shorter than this share of the model's is partial, longer than its inverse
    /// times the model's is oversized; in (0, 1).
    pub tolerance: f64,
    /// An extent shorter than this share of the model's (< `tolerance`) is not a partial blob of
    /// the object but a piece of a blob that held more than it (a merge that split up): the
    /// detection replaces the model at once.
    pub min_share: f64,
    /// Rate (0, 1] of the exponential update from agreeing extents.
    pub alpha: f64,
    /// Consecutive disagreeing frames after which the detection replaces the model.
    pub max_disagreements: u32,
}

/// Smoothed width and height of one tracked object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxModel {
    pub w: f64,
    pub h: f64,
    /// Consecutive frames whose detection disagreed with the model on some axis.
    pub disagreements: u32,
}

/// What [`BoxModel::fit`] made of one detection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fitted {
    /// The box to report for the object.
    pub bbox: Rect,
    /// Whether some axis of the detection was replaced by the model's extent.
    pub corrected: bool,
}

impl BoxModel {
    /// A model that starts from a detection's box.
    pub fn new(bbox: &Rect) -> Self {
        Self { w: bbox.w, h: bbox.h, disagreements: 0 }
    }

    /// Follows an agreeing box without correcting anything (tentative tracks, whose model is
    /// not established yet).
    pub fn observe(&mut self, bbox: &Rect, alpha: f64) {
        self.w += alpha * (bbox.w - self.w);
        self.h += alpha * (bbox.h - self.h);
    }

    /// Fits detection box `det` given the predicted box `pred` (the track's box moved by the
    /// filter's prediction). Per axis, with `m` the model's extent and `d` the detected one:
    /// - `tolerance·m ≤ d ≤ m/tolerance`: the detection agrees; it is reported and updates the
    ///   model with rate `alpha`;
    /// - `d < tolerance·m` (a partial blob): the model's extent is reported, placed by
    ///   [`place_axis`] from the predicted box's start (centred on the predicted centre) so that
    ///   it contains the detection;
    /// - `d > m/tolerance`: the detection is reported (cutting it back to the model was wrong
    ///   twice as often as right on the simulated site: objects grow fast while they come out
    ///   from behind another), but it does not update the model, which would then complete
    ///   every later blob to the size of a merge.
    ///
    /// A detection that disagrees on some axis for more than `max_disagreements` frames in a row
    /// is taken whole and becomes the model (the object really changed size), and so is one with
    /// an extent under `min_share` of the model's.
    pub fn fit(&mut self, det: &Rect, pred: &Rect, p: &FitParams) -> Fitted {
        let (tolerance, alpha) = (p.tolerance, p.alpha);
        let (short_w, short_h) = (det.w < tolerance * self.w, det.h < tolerance * self.h);
        let (long_w, long_h) = (det.w * tolerance > self.w, det.h * tolerance > self.h);
        let piece = det.w < p.min_share * self.w || det.h < p.min_share * self.h;
        if short_w || short_h || long_w || long_h {
            self.disagreements = self.disagreements.saturating_add(1);
            if piece || self.disagreements > p.max_disagreements {
                *self = Self::new(det);
                return Fitted { bbox: *det, corrected: false };
            }
        } else {
            self.disagreements = 0;
        }
        let c = pred.center();
        let (x, w) = fit_axis(&mut self.w, c.x, (det.x, det.w), short_w, long_w, alpha);
        let (y, h) = fit_axis(&mut self.h, c.y, (det.y, det.h), short_h, long_h, alpha);
        Fitted { bbox: Rect::new(x, y, w, h), corrected: short_w || short_h }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(max_disagreements: u32) -> FitParams {
        FitParams { tolerance: 0.7, min_share: 0.4, alpha: 0.5, max_disagreements }
    }

    #[test]
    fn place_axis_inside_or_containing_nearest_to_start() {
        // Fits: stays inside [10, 30].
        assert_eq!(place_axis(5.0, 8.0, 10.0, 30.0), 10.0);
        assert_eq!(place_axis(15.0, 8.0, 10.0, 30.0), 15.0);
        assert_eq!(place_axis(28.0, 8.0, 10.0, 30.0), 22.0);
        // Too long: contains [10, 14].
        assert_eq!(place_axis(0.0, 10.0, 10.0, 14.0), 4.0);
        assert_eq!(place_axis(8.0, 10.0, 10.0, 14.0), 8.0);
        assert_eq!(place_axis(20.0, 10.0, 10.0, 14.0), 10.0);
    }

    #[test]
    fn partial_detection_is_completed_around_it_and_model_kept() {
        let mut m = BoxModel::new(&Rect::new(0.0, 0.0, 20.0, 30.0));
        // Only the lower half of the object was detected; prediction centred at (12, 16).
        let pred = Rect::new(2.0, 1.0, 20.0, 30.0);
        let f = m.fit(&Rect::new(3.0, 17.0, 19.0, 14.0), &pred, &params(3));
        assert!(f.corrected);
        // x agreed (19 vs 20): taken from the detection; y completed to 30 px containing [17, 31].
        assert_eq!(f.bbox, Rect::new(3.0, 1.0, 19.0, 30.0));
        assert_eq!((m.w, m.h), (19.5, 30.0));
        assert_eq!(m.disagreements, 1);
    }

    #[test]
    fn longer_detection_is_reported_but_does_not_grow_the_model() {
        let mut m = BoxModel::new(&Rect::new(0.0, 0.0, 10.0, 10.0));
        let d = Rect::new(0.0, 0.0, 25.0, 11.0);
        let f = m.fit(&d, &Rect::new(-1.0, 0.0, 10.0, 10.0), &params(3));
        assert_eq!(f, Fitted { bbox: d, corrected: false });
        assert_eq!((m.w, m.h, m.disagreements), (10.0, 10.5, 1));
    }

    #[test]
    fn persistent_disagreement_replaces_the_model() {
        let mut m = BoxModel::new(&Rect::new(0.0, 0.0, 20.0, 20.0));
        let small = Rect::new(0.0, 0.0, 10.0, 10.0);
        for _ in 0..2 {
            assert!(m.fit(&small, &Rect::new(0.0, 0.0, 20.0, 20.0), &params(2)).corrected);
        }
        let f = m.fit(&small, &Rect::new(0.0, 0.0, 20.0, 20.0), &params(2));
        assert!(!f.corrected);
        assert_eq!(f.bbox, small);
        assert_eq!((m.w, m.h, m.disagreements), (10.0, 10.0, 0));
    }

    #[test]
    fn a_much_smaller_piece_replaces_the_model_at_once() {
        let mut m = BoxModel::new(&Rect::new(0.0, 0.0, 40.0, 20.0));
        let piece = Rect::new(25.0, 0.0, 15.0, 20.0);
        let f = m.fit(&piece, &Rect::new(0.0, 0.0, 40.0, 20.0), &params(5));
        assert_eq!(f, Fitted { bbox: piece, corrected: false });
        assert_eq!((m.w, m.h), (15.0, 20.0));
    }

    #[test]
    fn agreeing_detection_is_taken_and_smooths_the_model() {
        let mut m = BoxModel::new(&Rect::new(0.0, 0.0, 20.0, 20.0));
        let d = Rect::new(5.0, 5.0, 22.0, 18.0);
        let f = m.fit(&d, &Rect::new(0.0, 0.0, 20.0, 20.0), &params(2));
        assert_eq!(f, Fitted { bbox: d, corrected: false });
        assert_eq!((m.w, m.h), (21.0, 19.0));
    }
}
