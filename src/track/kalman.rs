//! Constant-velocity Kalman filter on image centroids.
//!
//! State `[x, y, vx, vy]`: position in pixels, velocity in **pixels per frame**. One step of the
//! filter is one omni frame, so the tracker never needs timestamps and the lead term of DESIGN §3
//! (ΔX_k = per-frame displacement) reads the velocity directly. The measurement is the centroid
//! `[x, y]`. Process noise is the discrete white-noise-acceleration model: an unknown acceleration
//! of standard deviation `accel_std` (px/frame²) acts on each axis independently during a frame.
//! All matrices are fixed-size (`Matrix4`, `Matrix2`, …): predict and update never allocate.

use nalgebra::{Matrix2, Matrix2x4, Matrix4, Matrix4x2, Vector2, Vector4};
use serde::{Deserialize, Serialize};

use crate::geom::Point2;

/// Noise parameters of [`KalmanCv`], all standard deviations in pixel units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CvNoise {
    /// Standard deviation of the unmodelled acceleration, px/frame².
    pub accel_std: f64,
    /// Standard deviation of a measured centroid, px (blob centroids jitter by a few pixels).
    pub measurement_std: f64,
    /// Standard deviation of the velocity of a newborn track, px/frame (its velocity is unknown:
    /// it starts at 0 with this spread, so the first matches set it).
    pub initial_velocity_std: f64,
}

impl Default for CvNoise {
    fn default() -> Self {
        Self { accel_std: 0.5, measurement_std: 2.0, initial_velocity_std: 10.0 }
    }
}

/// Constant-velocity Kalman filter (state x, y in px; vx, vy in px/frame).
#[derive(Debug, Clone, PartialEq)]
pub struct KalmanCv {
    x: Vector4<f64>,
    p: Matrix4<f64>,
    q: Matrix4<f64>,
    r: Matrix2<f64>,
}

/// Transition over one frame.
fn transition() -> Matrix4<f64> {
    Matrix4::new(
        1.0, 0.0, 1.0, 0.0, //
        0.0, 1.0, 0.0, 1.0, //
        0.0, 0.0, 1.0, 0.0, //
        0.0, 0.0, 0.0, 1.0,
    )
}

/// Measurement matrix: we observe the position only.
fn observation() -> Matrix2x4<f64> {
    Matrix2x4::new(
        1.0, 0.0, 0.0, 0.0, //
        0.0, 1.0, 0.0, 0.0,
    )
}

impl KalmanCv {
    /// A filter at `position` with zero velocity; position variance = measurement variance.
    pub fn new(position: Point2, noise: CvNoise) -> Self {
        let r2 = noise.measurement_std * noise.measurement_std;
        let v2 = noise.initial_velocity_std * noise.initial_velocity_std;
        let a2 = noise.accel_std * noise.accel_std;
        // Discrete white-noise acceleration with dt = 1 frame: G = [1/2, 1]ᵀ per axis, Q = G Gᵀ σ².
        let (q_pp, q_pv, q_vv) = (0.25 * a2, 0.5 * a2, a2);
        let q = Matrix4::new(
            q_pp, 0.0, q_pv, 0.0, //
            0.0, q_pp, 0.0, q_pv, //
            q_pv, 0.0, q_vv, 0.0, //
            0.0, q_pv, 0.0, q_vv,
        );
        Self {
            x: Vector4::new(position.x, position.y, 0.0, 0.0),
            p: Matrix4::from_diagonal(&Vector4::new(r2, r2, v2, v2)),
            q,
            r: Matrix2::from_diagonal(&Vector2::new(r2, r2)),
        }
    }

    /// Advances the state by one frame.
    pub fn predict(&mut self) {
        let f = transition();
        self.x = f * self.x;
        self.p = f * self.p * f.transpose() + self.q;
    }

    /// Innovation covariance S = H P Hᵀ + R of a measurement made now.
    fn innovation_cov(&self) -> Matrix2<f64> {
        let h = observation();
        h * self.p * h.transpose() + self.r
    }

    /// Corrects the state with a measured centroid. Returns false (state unchanged) if the
    /// innovation covariance is not invertible, which validated noise (> 0) never produces.
    pub fn update(&mut self, measured: Point2) -> bool {
        let h = observation();
        let s = self.innovation_cov();
        let Some(s_inv) = s.try_inverse() else { return false };
        let k: Matrix4x2<f64> = self.p * h.transpose() * s_inv;
        let y = Vector2::new(measured.x, measured.y) - h * self.x;
        self.x += k * y;
        // Joseph form: stays symmetric positive semi-definite despite rounding.
        let i_kh = Matrix4::identity() - k * h;
        self.p = i_kh * self.p * i_kh.transpose() + k * self.r * k.transpose();
        true
    }

    /// Current position estimate (px).
    pub fn position(&self) -> Point2 {
        Point2::new(self.x[0], self.x[1])
    }

    /// Current velocity estimate (px/frame).
    pub fn velocity(&self) -> Point2 {
        Point2::new(self.x[2], self.x[3])
    }

    /// Full state `[x, y, vx, vy]`.
    pub fn state(&self) -> Vector4<f64> {
        self.x
    }

    /// State covariance.
    pub fn covariance(&self) -> Matrix4<f64> {
        self.p
    }

    /// RMS positional standard deviation sqrt((σx² + σy²)/2), px: grows while a track coasts,
    /// which is what the tracker's growing gate uses.
    pub fn position_std(&self) -> f64 {
        (0.5 * (self.p[(0, 0)] + self.p[(1, 1)])).max(0.0).sqrt()
    }

    /// Euclidean distance (px) from the current position to `p`.
    pub fn euclidean(&self, p: Point2) -> f64 {
        self.position().dist(p)
    }

    /// Squared Mahalanobis distance of measurement `p` under the innovation covariance
    /// (χ² with 2 degrees of freedom: 5.99 is the 95 % gate). `None` if S is singular.
    pub fn mahalanobis_sq(&self, p: Point2) -> Option<f64> {
        let s_inv = self.innovation_cov().try_inverse()?;
        let y = Vector2::new(p.x - self.x[0], p.y - self.x[1]);
        Some((y.transpose() * s_inv * y)[(0, 0)])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn noise() -> CvNoise {
        CvNoise { accel_std: 0.1, measurement_std: 1.0, initial_velocity_std: 10.0 }
    }

    #[test]
    fn predict_moves_by_velocity_and_grows_covariance() {
        let mut k = KalmanCv::new(Point2::new(10.0, 20.0), noise());
        k.x[2] = 3.0;
        k.x[3] = -1.0;
        let p0 = k.position_std();
        k.predict();
        assert_eq!(k.position(), Point2::new(13.0, 19.0));
        assert_eq!(k.velocity(), Point2::new(3.0, -1.0));
        assert!(k.position_std() > p0);
        // σx² after predict = P00 + 2 P02 + P22 + q_pp = 1 + 0 + 100 + 0.0025
        assert!((k.covariance()[(0, 0)] - 101.0025).abs() < 1e-12);
    }

    #[test]
    fn learns_constant_velocity_from_exact_measurements() {
        let mut k = KalmanCv::new(Point2::new(0.0, 0.0), noise());
        for t in 1..=40 {
            k.predict();
            assert!(k.update(Point2::new(2.0 * t as f64, -0.5 * t as f64)));
        }
        let v = k.velocity();
        assert!((v.x - 2.0).abs() < 1e-3 && (v.y + 0.5).abs() < 1e-3, "{v:?}");
        assert!((k.position().x - 80.0).abs() < 1e-3);
        // Covariance stays symmetric.
        let p = k.covariance();
        assert!((p - p.transpose()).abs().max() < 1e-12);
    }

    #[test]
    fn single_update_is_the_variance_weighted_mean() {
        // Prior position variance 1 (= R), so the update lands half-way.
        let mut k = KalmanCv::new(Point2::new(0.0, 0.0), noise());
        k.update(Point2::new(4.0, -2.0));
        assert!((k.position().x - 2.0).abs() < 1e-12);
        assert!((k.position().y + 1.0).abs() < 1e-12);
    }

    #[test]
    fn distances() {
        let k = KalmanCv::new(Point2::new(0.0, 0.0), noise());
        assert_eq!(k.euclidean(Point2::new(3.0, 4.0)), 5.0);
        // S = P + R = 2 I → d² = 25 / 2.
        let d2 = k.mahalanobis_sq(Point2::new(3.0, 4.0)).unwrap();
        assert!((d2 - 12.5).abs() < 1e-12);
    }
}
