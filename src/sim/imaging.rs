//! The sensor: slow global illumination drift, additive Gaussian noise, and PTZ motion blur.
//!
//! Noise speed: a Gaussian draw per pixel and channel would cost more than the whole render, so
//! the sensor draws one table of Gaussian samples once (from the scenario seed) and every image
//! row reads a window of it at a start chosen by hashing (seed, camera, frame, row). Rows and
//! frames therefore get different, reproducible noise; the only cost is that two rows may share
//! a window (1 in 2^18), which no algorithm downstream can exploit.

use super::scenario::Imaging;
use nalgebra::Matrix3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand::Rng;

/// Size of the noise table's start-position range.
const TABLE_BITS: u32 = 18;

/// A standard-normal draw (Box–Muller).
fn gaussian<R: Rng>(rng: &mut R) -> f64 {
    let u1: f64 = 1.0 - rng.gen::<f64>();
    let u2: f64 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// SplitMix64: a fast, well-mixed hash of a 64-bit value.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Which camera an image belongs to (part of the noise seed).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CameraId {
    Omni = 1,
    Ptz = 2,
}

/// Noise table, drift and the seed.
#[derive(Debug, Clone)]
pub struct Sensor {
    table: Vec<i8>,
    seed: u64,
    sigma: f64,
    drift_amplitude: f64,
    drift_period_s: f64,
    drift_phase: f64,
}

impl Sensor {
    /// `max_row_bytes`: the longest image row (3 × width) the sensor will expose.
    pub fn new(im: &Imaging, seed: u64, max_row_bytes: usize) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6e6f_6973_6521);
        let n = if im.noise_sigma > 0.0 { (1usize << TABLE_BITS) + max_row_bytes } else { 0 };
        let table = (0..n).map(|_| (gaussian(&mut rng) * im.noise_sigma).round().clamp(-127.0, 127.0) as i8).collect();
        let drift_phase = (mix64(seed ^ 0xd41f7) >> 11) as f64 / (1u64 << 53) as f64 * std::f64::consts::TAU;
        Self {
            table,
            seed,
            sigma: im.noise_sigma,
            drift_amplitude: im.drift_amplitude,
            drift_period_s: im.drift_period_s,
            drift_phase,
        }
    }

    /// Global illumination gain at time `t_s` (1 ± drift amplitude, one slow sine).
    pub fn gain(&self, t_s: f64) -> f64 {
        1.0 + self.drift_amplitude * (std::f64::consts::TAU * t_s / self.drift_period_s + self.drift_phase).sin()
    }

    /// Applies gain and noise to `src` (rows of `row_bytes`) into `dst`.
    pub fn expose(&self, src: &[u8], dst: &mut [u8], row_bytes: usize, t_s: f64, frame: u64, cam: CameraId) {
        // Gain in 1/128 steps as a multiply (not a table look-up) so the loop vectorises.
        let g = (self.gain(t_s) * 128.0).round().clamp(0.0, 255.0) as u16;
        if self.sigma <= 0.0 || self.table.is_empty() {
            for (d, &s) in dst.iter_mut().zip(src) {
                *d = ((s as u16 * g + 64) >> 7).min(255) as u8;
            }
            return;
        }
        let base = mix64(self.seed ^ mix64(frame ^ ((cam as u64) << 56)));
        let mask = (1usize << TABLE_BITS) - 1;
        for (row, (d, s)) in dst.chunks_mut(row_bytes).zip(src.chunks(row_bytes)).enumerate() {
            let start = (mix64(base ^ row as u64) as usize) & mask;
            let noise = &self.table[start..start + s.len()];
            for ((d, &s), &n) in d.iter_mut().zip(s).zip(noise) {
                let v = ((s as u16 * g + 64) >> 7) as i16 + n as i16;
                *d = v.clamp(0, 255) as u8;
            }
        }
    }
}

/// Motion blur of a rotating camera: output pixel p is the mean of `src` at `maps[k]·p` (each a
/// homography from a sub-exposure image to the rendered one — exact for a camera turning and
/// zooming about its optical centre). Samples outside the image take the nearest edge pixel.
pub fn motion_blur(src: &[u8], width: usize, height: usize, maps: &[Matrix3<f64>], dst: &mut [u8]) {
    /// The homography is evaluated exactly every CHUNK pixels and linearly in between (in 16.16
    /// fixed point): no division or float conversion per sample, and over 32 px a rotation
    /// homography deviates from linear by far less than a pixel.
    const CHUNK: usize = 32;
    let k = maps.len().max(1) as u32;
    let (wmax, hmax) = ((width as i64 - 1) << 16, (height as i64 - 1) << 16);
    let mut acc = vec![[0u32; 3]; width];
    for j in 0..height {
        let yc = j as f64 + 0.5;
        acc.fill([0; 3]);
        for m in maps {
            let at = |x: f64| {
                let q = m * nalgebra::Vector3::new(x, yc, 1.0);
                ((q.x / q.z * 65536.0) as i64, (q.y / q.z * 65536.0) as i64)
            };
            let mut x0 = 0;
            let mut a = at(0.5);
            while x0 < width {
                let n = CHUNK.min(width - x0);
                let b = at((x0 + n) as f64 + 0.5);
                let (dx, dy) = ((b.0 - a.0) / n as i64, (b.1 - a.1) / n as i64);
                let (mut fx, mut fy) = a;
                for cell in &mut acc[x0..x0 + n] {
                    let x = (fx.clamp(0, wmax) >> 16) as usize;
                    let y = (fy.clamp(0, hmax) >> 16) as usize;
                    let p = 3 * (y * width + x);
                    let px = &src[p..p + 3];
                    cell[0] += px[0] as u32;
                    cell[1] += px[1] as u32;
                    cell[2] += px[2] as u32;
                    fx += dx;
                    fy += dy;
                }
                a = b;
                x0 += n;
            }
        }
        let row = &mut dst[3 * j * width..3 * (j + 1) * width];
        // Multiply by the reciprocal: an integer division per channel costs more than the sampling.
        let inv = 1.0 / k as f32;
        for (o, a) in row.chunks_exact_mut(3).zip(&acc) {
            for c in 0..3 {
                o[c] = (a[c] as f32 * inv + 0.5) as u8;
            }
        }
    }
}

/// [`motion_blur`] of a long blur at half resolution: a frame blurred over ≥ 9 px cannot show
/// detail finer than 2 px, so the blur runs on a 2x2-averaged copy (a quarter of the samples, the
/// stage that dominates a moving PTZ frame) and the result is brought back to full size
/// bilinearly. `maps` are full-resolution homographies; `half` and `tmp` are scratch buffers.
/// Needs even `width` and `height`.
pub fn motion_blur_half(
    src: &[u8],
    width: usize,
    height: usize,
    passes: &[&[Matrix3<f64>]],
    half: &mut Vec<u8>,
    tmp: &mut Vec<u8>,
    dst: &mut [u8],
) {
    debug_assert!(width.is_multiple_of(2) && height.is_multiple_of(2));
    let (hw, hh) = (width / 2, height / 2);
    half.resize(3 * hw * hh, 0);
    tmp.resize(3 * hw * hh, 0);
    for j in 0..hh {
        let (r0, r1) = (&src[3 * (2 * j) * width..3 * (2 * j + 1) * width], &src[3 * (2 * j + 1) * width..3 * (2 * j + 2) * width]);
        let out = &mut half[3 * j * hw..3 * (j + 1) * hw];
        for (i, o) in out.chunks_exact_mut(3).enumerate() {
            let (p, q) = (6 * i, 6 * i + 3);
            for c in 0..3 {
                let sum = u32::from(r0[p + c]) + u32::from(r0[q + c]) + u32::from(r1[p + c]) + u32::from(r1[q + c]);
                o[c] = ((sum + 2) / 4) as u8;
            }
        }
    }
    // Continuous pixel coordinates halve: H' = S·H·S⁻¹ with S = diag(½, ½, 1).
    let s = Matrix3::new(0.5, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 1.0);
    let s_inv = Matrix3::new(2.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 1.0);
    for pass in passes {
        let scaled: Vec<Matrix3<f64>> = pass.iter().map(|m| s * m * s_inv).collect();
        motion_blur(half, hw, hh, &scaled, tmp);
        std::mem::swap(half, tmp);
    }
    // Bilinear 2x: full pixel 2i sits at half coordinate i − ¼, 2i + 1 at i + ¼ (weights ¼, ¾),
    // separably: the two half rows into `vrow` (weights × 4), then along the row (× 4 again).
    let mut vrow = vec![0u16; 3 * hw];
    for y in 0..height {
        let j = y / 2;
        let (ja, jb, wa, wb) = if y % 2 == 0 { (j.saturating_sub(1), j, 1u16, 3u16) } else { (j, (j + 1).min(hh - 1), 3, 1) };
        let (ra, rb) = (&half[3 * ja * hw..3 * (ja + 1) * hw], &half[3 * jb * hw..3 * (jb + 1) * hw]);
        for ((v, a), b) in vrow.iter_mut().zip(ra).zip(rb) {
            *v = wa * u16::from(*a) + wb * u16::from(*b);
        }
        let out = &mut dst[3 * y * width..3 * (y + 1) * width];
        for i in 0..hw {
            let (l, r) = (3 * i.saturating_sub(1), 3 * (i + 1).min(hw - 1));
            let m = 3 * i;
            for c in 0..3 {
                let (vl, vm, vr) = (u32::from(vrow[l + c]), u32::from(vrow[m + c]), u32::from(vrow[r + c]));
                out[6 * i + c] = ((vl + 3 * vm + 8) / 16) as u8;
                out[6 * i + 3 + c] = ((3 * vm + vr + 8) / 16) as u8;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A long horizontal blur at half resolution matches the full-resolution blur closely.
    #[test]
    fn half_resolution_blur_matches_the_full_one_for_long_blurs() {
        let (w, h) = (160, 100);
        let mut src = vec![0u8; 3 * w * h];
        for y in 0..h {
            for x in 0..w {
                let v = if (x / 20 + y / 25) % 2 == 0 { 200 } else { 40 };
                src[3 * (y * w + x)..3 * (y * w + x) + 3].copy_from_slice(&[v, (x * 255 / w) as u8, (y * 2) as u8]);
            }
        }
        let shift = |dx: f64| Matrix3::new(1.0, 0.0, dx, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        let p0: Vec<Matrix3<f64>> = (0..6).map(|k| shift(-12.0 + 4.0 * k as f64 + 2.0)).collect();
        let p1: Vec<Matrix3<f64>> = (0..6).map(|k| shift(-2.0 + 0.667 * k as f64 + 0.33)).collect();
        let (mut a, mut b) = (vec![0u8; src.len()], vec![0u8; src.len()]);
        motion_blur(&src, w, h, &p0, &mut a);
        motion_blur(&a, w, h, &p1, &mut b);
        let (mut half, mut tmp, mut c) = (Vec::new(), Vec::new(), vec![0u8; src.len()]);
        motion_blur_half(&src, w, h, &[&p0, &p1], &mut half, &mut tmp, &mut c);
        let mad = b.iter().zip(&c).map(|(x, y)| (i32::from(*x) - i32::from(*y)).abs()).sum::<i32>() as f64 / b.len() as f64;
        assert!(mad < 3.0, "mean abs difference {mad}");
        assert_ne!(c, src, "blurred");
    }

    #[test]
    fn noise_has_the_asked_sigma_and_is_reproducible() {
        let im = Imaging { noise_sigma: 4.0, drift_amplitude: 0.0, ..Imaging::default() };
        let s = Sensor::new(&im, 9, 300);
        let src = vec![100u8; 300 * 200];
        let mut a = vec![0u8; src.len()];
        let mut b = vec![0u8; src.len()];
        s.expose(&src, &mut a, 300, 0.0, 3, CameraId::Omni);
        s.expose(&src, &mut b, 300, 0.0, 3, CameraId::Omni);
        assert_eq!(a, b);
        let mean = a.iter().map(|&v| v as f64).sum::<f64>() / a.len() as f64;
        let var = a.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / a.len() as f64;
        assert!((mean - 100.0).abs() < 0.2 && (var.sqrt() - 4.0).abs() < 0.3, "{mean} {var}");
        s.expose(&src, &mut b, 300, 0.0, 4, CameraId::Omni);
        assert_ne!(a, b);
    }

    #[test]
    fn blur_of_a_shift_averages_neighbours() {
        let (w, h) = (8, 1);
        let mut src = vec![0u8; 3 * w];
        src[3 * 4..3 * 5].copy_from_slice(&[90, 90, 90]);
        let shift = |dx: f64| Matrix3::new(1.0, 0.0, dx, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        let mut dst = vec![0u8; 3 * w];
        motion_blur(&src, w, h, &[shift(-1.0), shift(0.0), shift(1.0)], &mut dst);
        assert_eq!(&dst[9..18], &[30, 30, 30, 30, 30, 30, 30, 30, 30]);
        assert_eq!(dst[6], 0);
    }
}
