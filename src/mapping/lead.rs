//! Lead: where to aim a slow PTZ so the object is in view when the camera gets there.
//!
//! Two laws, selectable for comparison ([`LeadMode`]):
//! - **Paper**: `X_ptz = X_k + ΔX_k·(1 + β(θ))`, `X_k` the Kalman position, `ΔX_k` its per-frame
//!   displacement, `β(θ)` largest at θ = 0 and falling linearly to 0 at |θ| = 120°. It leads by about
//!   one frame whatever the camera's actual speed, so it lags behind a PTZ that needs half a second.
//! - **Delay**: predict the track to *now + the time the PTZ needs to get there*, that time measured
//!   from the driver ([`DelayEstimator`]: latency + distance / speed, fitted from observed moves, as
//!   Frigate calibrates its motors). The time depends on the distance, which depends on the aim
//!   point, so [`LeadMode::aim`] iterates the prediction to its fixed point (it converges quickly because
//!   the PTZ is much faster in angle than the objects are).

use crate::geom::Point2;
use serde::{Deserialize, Serialize};

/// Which lead law to use.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LeadMode {
    /// Aim at the Kalman position.
    None,
    /// The paper's `X + ΔX·(1 + β(θ))` with β(0) = `beta_max`.
    Paper { beta_max: f64 },
    /// Predict to now + the PTZ's measured command-to-settle time for the move (+ `extra_s`, e.g.
    /// half the classification window so the object crosses the middle of the view).
    Delay { extra_s: f64 },
}

impl LeadMode {
    /// The paper's β(θ): `beta_max` at θ = 0, linear to 0 at |θ| = 120°, 0 beyond.
    pub fn beta(beta_max: f64, theta_deg: f64) -> f64 {
        beta_max * (1.0 - theta_deg.abs() / 120.0).max(0.0)
    }

    /// The omni position to aim at for a track at `pos` moving `vel_px_per_frame`, at angle
    /// `theta_deg`, frames at `fps`. `move_time_s(p)` returns the time the PTZ needs to reach the
    /// pose for omni point `p` from where it is now (only called in `Delay` mode).
    pub fn aim(
        &self,
        pos: Point2,
        vel_px_per_frame: Point2,
        theta_deg: f64,
        fps: f64,
        mut move_time_s: impl FnMut(Point2) -> f64,
    ) -> Point2 {
        let ahead = |frames: f64| Point2::new(pos.x + vel_px_per_frame.x * frames, pos.y + vel_px_per_frame.y * frames);
        match *self {
            LeadMode::None => pos,
            LeadMode::Paper { beta_max } => ahead(1.0 + Self::beta(beta_max, theta_deg)),
            LeadMode::Delay { extra_s } => {
                let mut p = pos;
                for _ in 0..12 {
                    let t = move_time_s(p).max(0.0) + extra_s;
                    let next = ahead(t * fps);
                    let moved = next.dist(p);
                    p = next;
                    if moved < 0.05 {
                        break;
                    }
                }
                p
            }
        }
    }
}

/// Learns how long the PTZ takes from command to settled: `t = latency + distance / speed`, with
/// `distance` the largest of |Δpan| and |Δtilt| in degrees, fitted by least squares over the moves
/// it has seen. Until it has seen two moves of different length it uses the prior it was built with.
///
/// It also learns the *response latency* (command to the first reported motion), which is what a
/// camera that is already moving with its target pays per command: the intercept of the settle
/// fit also holds the acceleration and braking of a move from rest, which a followed target's
/// steady re-commands do not repeat ([`DelayEstimator::follow_horizon_s`]).
#[derive(Debug, Clone, PartialEq)]
pub struct DelayEstimator {
    prior_latency_s: f64,
    prior_s_per_deg: f64,
    /// Running sums for the linear regression t = a + b·d.
    n: f64,
    sd: f64,
    st: f64,
    sdd: f64,
    sdt: f64,
    /// Response latencies seen (count, sum).
    nr: f64,
    sr: f64,
}

impl DelayEstimator {
    pub fn new(prior_latency_s: f64, prior_speed_deg_s: f64) -> Self {
        Self { prior_latency_s, prior_s_per_deg: 1.0 / prior_speed_deg_s.max(1e-6), n: 0.0, sd: 0.0, st: 0.0, sdd: 0.0, sdt: 0.0, nr: 0.0, sr: 0.0 }
    }

    /// Records one observed response: seconds from a command (sent at rest) to the first motion.
    pub fn observe_response(&mut self, latency_s: f64) {
        if latency_s.is_finite() && latency_s >= 0.0 {
            self.nr += 1.0;
            self.sr += latency_s;
        }
    }

    pub fn responses_seen(&self) -> usize {
        self.nr as usize
    }

    /// Mean response latency seen; before any, the settle fit's intercept (an upper bound).
    pub fn response_latency_s(&self) -> f64 {
        if self.nr >= 1.0 {
            self.sr / self.nr
        } else {
            self.coefficients().0
        }
    }

    /// How far ahead to predict a followed target when re-commanding a camera `distance_deg` away
    /// from the aim: the response latency plus the travel time of the gap at the fitted speed.
    pub fn follow_horizon_s(&self, distance_deg: f64) -> f64 {
        self.response_latency_s() + self.coefficients().1 * distance_deg.abs()
    }

    /// Records one observed move: its angular distance and the seconds from command to settled.
    pub fn observe(&mut self, distance_deg: f64, settle_s: f64) {
        if !(distance_deg.is_finite() && settle_s.is_finite() && settle_s >= 0.0) {
            return;
        }
        self.n += 1.0;
        self.sd += distance_deg;
        self.st += settle_s;
        self.sdd += distance_deg * distance_deg;
        self.sdt += distance_deg * settle_s;
    }

    pub fn moves_seen(&self) -> usize {
        self.n as usize
    }

    /// Current (latency_s, s_per_deg) estimate.
    pub fn coefficients(&self) -> (f64, f64) {
        let var = self.n * self.sdd - self.sd * self.sd;
        if self.n >= 2.0 && var > 1e-9 * self.n * self.n {
            let b = ((self.n * self.sdt - self.sd * self.st) / var).max(0.0);
            let a = ((self.st - b * self.sd) / self.n).max(0.0);
            (a, b)
        } else if self.n >= 1.0 {
            // One length seen: keep the prior speed, fit the latency to what was seen.
            let a = ((self.st - self.prior_s_per_deg * self.sd) / self.n).max(0.0);
            (a, self.prior_s_per_deg)
        } else {
            (self.prior_latency_s, self.prior_s_per_deg)
        }
    }

    /// Predicted command-to-settle time for a move of `distance_deg`.
    pub fn predict_s(&self, distance_deg: f64) -> f64 {
        let (a, b) = self.coefficients();
        a + b * distance_deg.abs()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_beta_and_aim() {
        assert_eq!(LeadMode::beta(2.0, 0.0), 2.0);
        assert_eq!(LeadMode::beta(2.0, 60.0), 1.0);
        assert_eq!(LeadMode::beta(2.0, -150.0), 0.0);
        let p = LeadMode::Paper { beta_max: 2.0 }.aim(Point2::new(10.0, 10.0), Point2::new(1.0, -0.5), 0.0, 25.0, |_| 0.0);
        assert_eq!(p, Point2::new(13.0, 8.5));
        assert_eq!(LeadMode::None.aim(Point2::new(1.0, 2.0), Point2::new(5.0, 5.0), 0.0, 25.0, |_| 1.0), Point2::new(1.0, 2.0));
    }

    #[test]
    fn delay_lead_predicts_to_settle_time() {
        // Constant 0.4 s move time at 25 fps → 10 frames ahead.
        let p = LeadMode::Delay { extra_s: 0.0 }.aim(Point2::new(0.0, 0.0), Point2::new(2.0, 0.0), 0.0, 25.0, |_| 0.4);
        assert!((p.x - 20.0).abs() < 1e-9);
        // Move time growing with distance converges to the fixed point t = 0.1 + 0.01·x, x = 2·25·t.
        let p = LeadMode::Delay { extra_s: 0.0 }.aim(Point2::new(0.0, 0.0), Point2::new(2.0, 0.0), 0.0, 25.0, |q| 0.1 + 0.01 * q.x);
        let t = 0.1 / (1.0 - 0.5);
        assert!((p.x - 50.0 * t).abs() < 0.1, "{p:?}");
    }

    #[test]
    fn estimator_fits_latency_and_speed() {
        let mut e = DelayEstimator::new(0.5, 50.0);
        assert!((e.predict_s(50.0) - 1.5).abs() < 1e-12, "prior");
        for d in [5.0, 10.0, 20.0, 40.0] {
            e.observe(d, 0.15 + d / 120.0);
        }
        let (a, b) = e.coefficients();
        assert!((a - 0.15).abs() < 1e-9 && (b - 1.0 / 120.0).abs() < 1e-9, "{a} {b}");
        e.observe(f64::NAN, 1.0);
        assert_eq!(e.moves_seen(), 4);
    }

    #[test]
    fn follow_horizon_uses_the_response_latency_once_seen() {
        let mut e = DelayEstimator::new(0.5, 50.0);
        for d in [5.0, 40.0] {
            e.observe(d, 0.35 + d / 100.0);
        }
        // No response seen yet: the settle intercept stands in.
        assert!((e.follow_horizon_s(10.0) - (0.35 + 0.1)).abs() < 1e-9);
        e.observe_response(0.14);
        e.observe_response(0.16);
        e.observe_response(-1.0);
        assert_eq!(e.responses_seen(), 2);
        assert!((e.follow_horizon_s(10.0) - (0.15 + 0.1)).abs() < 1e-9, "{}", e.follow_horizon_s(10.0));
        assert!((e.follow_horizon_s(-10.0) - e.follow_horizon_s(10.0)).abs() < 1e-12);
    }
}
