//! The zoom law: how far to zoom in on an object given its size in the omni image.
//!
//! With `x` the area of the object's upright bounding rectangle in the omni image (px²), the paper
//! sets `zoom = max_zoom` for `x < a_t`, else `max(1, max_zoom·(1 − (x − a_t)/(a_1 − a_t)))`. Far
//! objects are small in the omni image and need the most zoom. `a_t` and `a_1` depend on the site
//! (mount heights, lenses), so they are fitted from samples: objects at several distances and the
//! zoom that frames each of them ([`ZoomLaw::fit`]).

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Errors of fitting or validating a zoom law.
#[derive(Debug, Error, PartialEq)]
pub enum ZoomError {
    #[error("zoom law: {0}")]
    Invalid(String),
    #[error("zoom fit: {0}")]
    Fit(String),
}

/// The paper's piecewise-linear zoom law.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZoomLaw {
    pub max_zoom: f64,
    /// Below this bbox area (px²) the camera zooms fully in.
    pub a_t_px2: f64,
    /// The area at which the linear part reaches zero (so zoom is clamped to 1 before it).
    pub a_1_px2: f64,
}

/// One zoom calibration sample: omni bbox area and the zoom that framed the object.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ZoomSample {
    pub area_px2: f64,
    pub zoom: f64,
}

impl ZoomLaw {
    /// The paper's defaults: max 24x, a_t = 200 px², a_1 = 1000 px².
    pub fn paper_default() -> Self {
        Self { max_zoom: 24.0, a_t_px2: 200.0, a_1_px2: 1000.0 }
    }

    pub fn validate(&self) -> Result<(), ZoomError> {
        if !(self.max_zoom.is_finite() && self.max_zoom >= 1.0) {
            return Err(ZoomError::Invalid(format!("max_zoom {} must be ≥ 1", self.max_zoom)));
        }
        if !(self.a_t_px2.is_finite() && self.a_t_px2 >= 0.0 && self.a_1_px2.is_finite() && self.a_1_px2 > self.a_t_px2) {
            return Err(ZoomError::Invalid(format!("need 0 ≤ a_t ({}) < a_1 ({})", self.a_t_px2, self.a_1_px2)));
        }
        Ok(())
    }

    /// The zoom for an omni bbox area in px².
    pub fn zoom(&self, area_px2: f64) -> f64 {
        if area_px2.is_nan() || area_px2 < self.a_t_px2 {
            return self.max_zoom; // an unknown size is treated as far away
        }
        (self.max_zoom * (1.0 - (area_px2 - self.a_t_px2) / (self.a_1_px2 - self.a_t_px2))).max(1.0)
    }

    /// Least-squares fit of `a_t` and `a_1` (with `max_zoom` fixed by the camera) to samples, in
    /// log-zoom so that a 10 % error at 2x weighs as much as one at 20x. A coarse grid over
    /// (a_t, a_1) followed by local refinement: the law is piecewise, so the error surface has
    /// kinks that gradient methods handle badly, and the search is cheap (two parameters).
    pub fn fit(samples: &[ZoomSample], max_zoom: f64) -> Result<Self, ZoomError> {
        let good: Vec<ZoomSample> =
            samples.iter().copied().filter(|s| s.area_px2.is_finite() && s.area_px2 > 0.0 && s.zoom.is_finite() && s.zoom >= 1.0).collect();
        if good.len() < 3 {
            return Err(ZoomError::Fit(format!("{} usable samples (area > 0, zoom ≥ 1); need at least 3", good.len())));
        }
        if !(max_zoom.is_finite() && max_zoom >= 1.0) {
            return Err(ZoomError::Fit(format!("max_zoom {max_zoom} must be ≥ 1")));
        }
        let cost = |a_t: f64, a_1: f64| -> f64 {
            let law = ZoomLaw { max_zoom, a_t_px2: a_t, a_1_px2: a_1 };
            good.iter().map(|s| (law.zoom(s.area_px2).ln() - s.zoom.min(max_zoom).ln()).powi(2)).sum()
        };
        let max_area = good.iter().map(|s| s.area_px2).fold(0.0, f64::max);
        let span = max_area * 4.0;
        let (mut best_t, mut best_1, mut best) = (0.0, span, f64::INFINITY);
        let n = 60;
        for it in 0..=n {
            let a_t = span * it as f64 / n as f64 * 0.5;
            for i1 in 1..=n {
                let a_1 = a_t + span * i1 as f64 / n as f64;
                let c = cost(a_t, a_1);
                if c < best {
                    (best_t, best_1, best) = (a_t, a_1, c);
                }
            }
        }
        let mut step = span / n as f64;
        while step > 1e-3 {
            let mut improved = false;
            for (dt, d1) in [(step, 0.0), (-step, 0.0), (0.0, step), (0.0, -step), (step, step), (-step, -step)] {
                let (t, o) = (best_t + dt, best_1 + d1);
                if t >= 0.0 && o > t + 1e-6 {
                    let c = cost(t, o);
                    if c < best {
                        (best_t, best_1, best) = (t, o, c);
                        improved = true;
                    }
                }
            }
            if !improved {
                step *= 0.5;
            }
        }
        let law = ZoomLaw { max_zoom, a_t_px2: best_t, a_1_px2: best_1 };
        law.validate()?;
        Ok(law)
    }

    /// Root-mean-square log-zoom error of the law on samples (how well it fits).
    pub fn rms_log_error(&self, samples: &[ZoomSample]) -> f64 {
        let n = samples.len().max(1) as f64;
        (samples.iter().map(|s| (self.zoom(s.area_px2).ln() - s.zoom.max(1.0).min(self.max_zoom).ln()).powi(2)).sum::<f64>() / n).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_law_pieces() {
        let l = ZoomLaw::paper_default();
        assert_eq!(l.zoom(50.0), 24.0);
        assert_eq!(l.zoom(200.0), 24.0);
        assert!((l.zoom(600.0) - 12.0).abs() < 1e-12);
        assert_eq!(l.zoom(990.0), 1.0);
        assert_eq!(l.zoom(5000.0), 1.0);
        assert_eq!(l.zoom(f64::NAN), 24.0);
        assert!(ZoomLaw { max_zoom: 24.0, a_t_px2: 10.0, a_1_px2: 5.0 }.validate().is_err());
    }

    #[test]
    fn fit_recovers_a_known_law() {
        let truth = ZoomLaw { max_zoom: 20.0, a_t_px2: 150.0, a_1_px2: 1400.0 };
        let samples: Vec<ZoomSample> = (1..60).map(|i| {
            let a = i as f64 * 25.0;
            ZoomSample { area_px2: a, zoom: truth.zoom(a) }
        }).collect();
        let fit = ZoomLaw::fit(&samples, 20.0).unwrap();
        assert!(fit.rms_log_error(&samples) < 1e-3, "{fit:?}");
        assert!((fit.a_t_px2 - 150.0).abs() < 5.0 && (fit.a_1_px2 - 1400.0).abs() < 10.0, "{fit:?}");
        assert!(ZoomLaw::fit(&samples[..2], 20.0).is_err());
    }
}
