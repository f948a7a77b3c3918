//! Our HOG descriptor of one detection window: the numbers of OpenCV 4.6's
//! `HOGDescriptor::compute` (winSigma default, L2-Hys 0.2, no gamma, unsigned gradients, no
//! padding) for the configuration of [`super::hog`] — block = 2 x 2 cells, block stride = cell —
//! so models trained on OpenCV's descriptor stay valid. Equal to OpenCV's to float rounding
//! (tested against it in `hog.rs`).
//!
//! Why it is faster: OpenCV walks each block over its 30 x 30 pixels and scatters every pixel's
//! two orientation votes into up to four cells, so each pixel is handled by up to four blocks.
//! But a pixel's weight in a block (Gaussian block window times bilinear cell weight) is a
//! product of an x and a y factor, and because the stride equals the cell side a pixel sits in
//! the left or the right half of every block that covers it. With the four 15-tap kernels
//! `K[half * 2 + cell](offset in the cell)`, the histogram of cell (cx, cy) of block (bx, by) is
//!
//! ```text
//! sum over hx, hy in {0,1}: sum over o, p in 0..15:
//!     K[hx*2+cx](o) * K[hy*2+cy](p) * vote(15(by+hy) + p, 15(bx+hx) + o)
//! ```
//!
//! which we compute once per 15 x 15 cell, separably: each pixel adds its two votes, times the
//! four vertical kernels' weights at its row (one 4-lane multiply-add per vote), into its
//! column's `[bin][ky]` sums for the cell row; a horizontal pass reduces each cell's 15 columns
//! with the four kernels; each block adds its four cells' terms. Buffers are kept between calls
//! (no allocation per window); where the CPU has AVX2 and FMA the same code runs compiled for
//! them.

use super::hog::{BINS, BLOCK, CELL, STRIDE};
use super::ClassifyError;

const C: usize = CELL as usize;
const NB: usize = BINS as usize;
/// Kernels per axis: (block half 0/1) x (cell 0/1 of the block).
const NK: usize = 4;
/// Cells per column chunk: 8 x 15 columns of `[bin][ky]` sums are 17 KB, in L1 with the rest.
const CHUNK_CELLS: usize = 8;
/// Values in one block's histogram (2 x 2 cells x bins).
const BLOCK_LEN: usize = 4 * NB;

const _: () = assert!(BLOCK == 2 * CELL && STRIDE == CELL, "the separable HOG needs block = 2 cells, stride = cell");

/// OpenCV's `fastAtan2` polynomial (degrees, so its angles match `cartToPolar`'s), rescaled to
/// bins: 9 bins per 180°.
const BINS_PER_DEG: f64 = BINS as f64 / 180.0;
const DEG_PER_RAD: f64 = 180.0 / std::f64::consts::PI;
const ATAN_P1: f32 = (0.999_787_841_279_480_7 * DEG_PER_RAD * BINS_PER_DEG) as f32;
const ATAN_P3: f32 = (-0.325_808_397_464_097_5 * DEG_PER_RAD * BINS_PER_DEG) as f32;
const ATAN_P5: f32 = (0.155_578_651_846_328_1 * DEG_PER_RAD * BINS_PER_DEG) as f32;
const ATAN_P7: f32 = (-0.044_326_555_547_921_28 * DEG_PER_RAD * BINS_PER_DEG) as f32;
/// 90° and 180° in bins.
const QUARTER: f32 = BINS as f32 / 2.0;
const HALF: f32 = BINS as f32;

/// HOG of one window size, with its tables and work buffers (one per thread).
#[derive(Debug, Clone)]
pub struct FastHog {
    w: usize,
    h: usize,
    /// Cells across and down.
    nx: usize,
    ny: usize,
    /// `K[half * 2 + cell][offset]`: Gaussian block window times bilinear cell weight, one axis.
    kern: [[f32; C]; NK],
    /// The same, kernel-minor: `kern_t[offset]` = the four kernels' weights at that offset.
    kern_t: [[f32; NK]; C],
    /// Runs of offsets in a cell with the same kernels non-zero: (first, end, bit mask).
    runs: Vec<(usize, usize, u8)>,
    /// One image row chunk: x and y derivatives, each pixel's lower and upper bin and its votes
    /// for them.
    dx: Vec<f32>,
    dy: Vec<f32>,
    bin0: Vec<u32>,
    bin1: Vec<u32>,
    a0: Vec<f32>,
    a1: Vec<f32>,
    /// The current cell row chunk's column sums: `[x][bin]`, lanes = the four vertical kernels.
    vert: Vec<[f32; NK]>,
    /// Every cell's terms: `[cell row][cell column][bin][kx]`, lanes = ky.
    cells: Vec<[f32; NK]>,
    #[cfg(target_arch = "x86_64")]
    avx2_fma: bool,
}

impl FastHog {
    /// A `width` x `height` window; both multiples of the cell and at least one block.
    pub fn new(width: usize, height: usize) -> Result<Self, ClassifyError> {
        if !width.is_multiple_of(C) || !height.is_multiple_of(C) || width < 2 * C || height < 2 * C {
            return Err(ClassifyError::Input(format!(
                "HOG window {width}x{height}: sides must be multiples of {C} and at least {}",
                2 * C
            )));
        }
        let (nx, ny) = (width / C, height / C);
        let chunk = nx.min(CHUNK_CELLS) * C;
        let kern = kernels();
        let mut kern_t = [[0.0; NK]; C];
        for (o, row) in kern_t.iter_mut().enumerate() {
            for (k, v) in row.iter_mut().enumerate() {
                *v = kern[k][o];
            }
        }
        let mask = |o: usize| (0..NK).filter(|&k| kern[k][o] != 0.0).fold(0u8, |m, k| m | 1 << k);
        let mut runs: Vec<(usize, usize, u8)> = Vec::new();
        for o in 0..C {
            match runs.last_mut() {
                Some(r) if r.2 == mask(o) => r.1 = o + 1,
                _ => runs.push((o, o + 1, mask(o))),
            }
        }
        Ok(Self {
            w: width,
            h: height,
            nx,
            ny,
            kern,
            kern_t,
            runs,
            dx: vec![0.0; chunk],
            dy: vec![0.0; chunk],
            bin0: vec![0; chunk],
            bin1: vec![0; chunk],
            a0: vec![0.0; chunk],
            a1: vec![0.0; chunk],
            vert: vec![[0.0; NK]; chunk * NB],
            cells: vec![[0.0; NK]; ny * nx * NB * NK],
            #[cfg(target_arch = "x86_64")]
            avx2_fma: std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma"),
        })
    }

    /// Descriptor length: blocks across x blocks down x 36.
    pub fn len(&self) -> usize {
        (self.nx - 1) * (self.ny - 1) * BLOCK_LEN
    }

    /// Never empty (at least one block); here for the `len` convention.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// (width, height).
    pub fn size(&self) -> (usize, usize) {
        (self.w, self.h)
    }

    /// The descriptor of `img` (row-major grey bytes of the window's size) into `out`, in
    /// OpenCV's order: blocks column by column (x outer), cells in a block column by column,
    /// 9 bins per cell. The border is reflected (101) as OpenCV does for a whole image.
    pub fn compute(&mut self, img: &[u8], out: &mut [f32]) -> Result<(), ClassifyError> {
        if img.len() != self.w * self.h {
            return Err(ClassifyError::Input(format!("HOG window {}x{} needs {} bytes, got {}", self.w, self.h, self.w * self.h, img.len())));
        }
        if out.len() != self.len() {
            return Err(ClassifyError::Input(format!("HOG descriptor has {} values, output holds {}", self.len(), out.len())));
        }
        #[cfg(target_arch = "x86_64")]
        if self.avx2_fma {
            // SAFETY: AVX2 and FMA were detected on this CPU when `self` was made.
            unsafe { self.compute_avx2_fma(img, out) };
            return Ok(());
        }
        self.compute_body::<false>(img, out);
        Ok(())
    }

    /// The same code compiled for AVX2 + FMA (8-lane loops, fused multiply-adds).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn compute_avx2_fma(&mut self, img: &[u8], out: &mut [f32]) {
        self.compute_body::<true>(img, out)
    }

    #[inline(always)]
    fn compute_body<const FMA: bool>(&mut self, img: &[u8], out: &mut [f32]) {
        let (w, h, nx) = (self.w, self.h, self.nx);
        for cy in 0..self.ny {
            // Column chunks of at most CHUNK_CELLS cells keep the column sums in L1.
            for cx0 in (0..nx).step_by(CHUNK_CELLS) {
                let cx1 = (cx0 + CHUNK_CELLS).min(nx);
                let (x0, x1) = (cx0 * C, cx1 * C);
                let vert = &mut self.vert[..(x1 - x0) * NB];
                vert.fill([0.0; NK]);
                for p in 0..C {
                    let y = cy * C + p;
                    // Reflect-101 border, as OpenCV: rows -1 and h read rows 1 and h-2.
                    let up = if y == 0 { 1 } else { y - 1 };
                    let down = if y + 1 == h { h - 2 } else { y + 1 };
                    let row = |r: usize| &img[r * w..(r + 1) * w];
                    let n = x1 - x0;
                    let (bin0, bin1, a0, a1) = (&mut self.bin0[..n], &mut self.bin1[..n], &mut self.a0[..n], &mut self.a1[..n]);
                    gradient_row::<FMA>(row(up), row(y), row(down), x0, &mut self.dx[..n], &mut self.dy[..n], bin0, bin1, a0, a1);
                    let kv = self.kern_t[p];
                    for ((((col, &b0), &b1), &v0), &v1) in vert.chunks_exact_mut(NB).zip(&*bin0).zip(&*bin1).zip(&*a0).zip(&*a1) {
                        let s = &mut col[b0 as usize];
                        for k in 0..NK {
                            s[k] = madd::<FMA>(v0, kv[k], s[k]);
                        }
                        let s = &mut col[b1 as usize];
                        for k in 0..NK {
                            s[k] = madd::<FMA>(v1, kv[k], s[k]);
                        }
                    }
                }
                let cells = &mut self.cells[(cy * nx + cx0) * NB * NK..(cy * nx + cx1) * NB * NK];
                for (cols, dst) in vert.chunks_exact(C * NB).zip(cells.chunks_exact_mut(NB * NK)) {
                    for (b, dst) in dst.chunks_exact_mut(NK).enumerate() {
                        let mut acc = [[0.0f32; NK]; NK];
                        for &(o0, o1, mask) in &self.runs {
                            match mask {
                                0b1101 => horizontal::<0b1101, FMA>(cols, b, o0..o1, &self.kern, &mut acc),
                                0b1011 => horizontal::<0b1011, FMA>(cols, b, o0..o1, &self.kern, &mut acc),
                                0b1001 => horizontal::<0b1001, FMA>(cols, b, o0..o1, &self.kern, &mut acc),
                                _ => horizontal::<0b1111, FMA>(cols, b, o0..o1, &self.kern, &mut acc),
                            }
                        }
                        dst.copy_from_slice(&acc);
                    }
                }
            }
        }
        assemble_blocks(&self.cells, nx, self.ny, out);
    }
}

/// a * b + c, fused where the code is compiled for FMA.
#[inline(always)]
fn madd<const FMA: bool>(a: f32, b: f32, c: f32) -> f32 {
    if FMA {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// Adds columns `os` of one cell (`cols` = `[offset][bin]`, lanes ky) for bin `b` into
/// `acc[kx]` with the kernels of `MASK`.
#[inline(always)]
fn horizontal<const MASK: u8, const FMA: bool>(cols: &[[f32; NK]], b: usize, os: std::ops::Range<usize>, kern: &[[f32; C]; NK], acc: &mut [[f32; NK]; NK]) {
    for o in os {
        let v = cols[o * NB + b];
        for (kx, acc) in acc.iter_mut().enumerate() {
            if MASK & (1 << kx) != 0 {
                let k = kern[kx][o];
                for l in 0..NK {
                    acc[l] = madd::<FMA>(k, v[l], acc[l]);
                }
            }
        }
    }
}

/// `K[half * 2 + cell][o]` for block-local coordinate t = 15 * half + o: OpenCV's Gaussian block
/// window factor exp(-(t - 15)² / (2σ²)), σ = (30 + 30) / 8, times the bilinear weight of cell
/// `cell` at cell coordinate (t + 0.5) / 15 - 0.5 (zero where the pixel does not reach it).
#[allow(clippy::needless_range_loop)] // t, o and cell are all used in the formulas
fn kernels() -> [[f32; C]; NK] {
    let sigma = ((BLOCK + BLOCK) as f64 / 8.0) as f32;
    let scale = 1.0 / (sigma * sigma * 2.0);
    let mut k = [[0.0f32; C]; NK];
    for half in 0..2 {
        for o in 0..C {
            let t = half * C + o;
            let d = t as f32 - BLOCK as f32 * 0.5;
            let g = (-(d * d) * scale).exp();
            let pos = (t as f32 + 0.5) / C as f32 - 0.5;
            let c0 = pos.floor();
            let frac = pos - c0;
            for cell in 0..2 {
                let wgt = match cell as i32 - c0 as i32 {
                    0 => 1.0 - frac,
                    1 => frac,
                    _ => 0.0,
                };
                k[half * 2 + cell][o] = g * wgt;
            }
        }
    }
    k
}

/// Columns `x0 .. x0 + n` of one image row (`n` = the outputs' length): centred derivatives,
/// magnitude, OpenCV's angle (in bins, folded to 0..180° as unsigned gradients are) and its
/// linear split between the two nearest of the 9 bins (`bin0`/`bin1` = lower and upper bin,
/// `a0`/`a1` = their votes).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn gradient_row<const FMA: bool>(
    up: &[u8],
    cur: &[u8],
    down: &[u8],
    x0: usize,
    dx: &mut [f32],
    dy: &mut [f32],
    bin0: &mut [u32],
    bin1: &mut [u32],
    a0: &mut [f32],
    a1: &mut [f32],
) {
    let (w, n) = (cur.len(), dx.len());
    let (up, down, dy, bin0, bin1, a0, a1) = (&up[x0..x0 + n], &down[x0..x0 + n], &mut dy[..n], &mut bin0[..n], &mut bin1[..n], &mut a0[..n], &mut a1[..n]);
    // Reflect-101: columns -1 and w read columns 1 and w-2, so dx is 0 at both image ends.
    let (i0, i1) = (x0.max(1), (x0 + n).min(w - 1));
    for ((d, &r), &l) in dx[i0 - x0..i1 - x0].iter_mut().zip(&cur[i0 + 1..i1 + 1]).zip(&cur[i0 - 1..i1 - 1]) {
        *d = f32::from(r) - f32::from(l);
    }
    if x0 == 0 {
        dx[0] = 0.0;
    }
    if x0 + n == w {
        dx[n - 1] = 0.0;
    }
    for x in 0..n {
        dy[x] = f32::from(down[x]) - f32::from(up[x]);
    }
    // Adding and subtracting 1.5 * 2^23 rounds to an integer (|t| < 2^22) with float ops only,
    // which vectorise without SSE4.1's round; adding 2^23 to a small whole float puts it in
    // the low mantissa bits (a vectorisable float-to-int for 0..=15).
    const ROUND: f32 = 12_582_912.0;
    const TO_INT: f32 = 8_388_608.0;
    for x in 0..n {
        let (gx, gy) = (dx[x], dy[x]);
        let mag = madd::<FMA>(gx, gx, gy * gy).sqrt();
        // OpenCV's atan_f32 of the first quadrant (ax >= ay: the polynomial; else 90° minus it).
        let (ax, ay) = (gx.abs(), gy.abs());
        let steep = ax < ay;
        let (lo, hi) = if steep { (ax, ay) } else { (ay, ax) };
        let c = lo / (hi + f64::EPSILON as f32);
        let cc = c * c;
        let mut a = madd::<FMA>(madd::<FMA>(madd::<FMA>(ATAN_P7, cc, ATAN_P5), cc, ATAN_P3), cc, ATAN_P1) * c;
        a = if steep { QUARTER - a } else { a };
        // OpenCV's 180° - a (x < 0) and 360° - a (y < 0) modulo 180°: 180° - a when exactly
        // one is negative (the products of these integers are exact).
        a = if gx * gy < 0.0 { HALF - a } else { a };
        let t = a - 0.5;
        let lower = if FMA {
            t.floor()
        } else {
            let r = (t + ROUND) - ROUND;
            if r > t {
                r - 1.0
            } else {
                r
            }
        };
        let frac = t - lower;
        a0[x] = mag * (1.0 - frac);
        a1[x] = mag * frac;
        // t is in [-0.5, 8.5]: only -1 wraps (to 8), and only 8's upper bin (to 0).
        let b0 = if lower < 0.0 { lower + NB as f32 } else { lower };
        let b1 = if b0 == (NB - 1) as f32 { 0.0 } else { b0 + 1.0 };
        bin0[x] = (b0 + TO_INT).to_bits() & 15;
        bin1[x] = (b1 + TO_INT).to_bits() & 15;
    }
}

/// Each block's 36 values from its four cells' terms, L2-Hys normalised, in OpenCV's order.
#[inline(always)]
fn assemble_blocks(cells: &[[f32; NK]], nx: usize, ny: usize, out: &mut [f32]) {
    let at = |cy: usize, ky: usize, kx: usize, b: usize, cx: usize| cells[((cy * nx + cx) * NB + b) * NK + kx][ky];
    let nby = ny - 1;
    for bx in 0..nx - 1 {
        for by in 0..nby {
            let hist = &mut out[(bx * nby + by) * BLOCK_LEN..(bx * nby + by + 1) * BLOCK_LEN];
            for cx in 0..2 {
                for cy in 0..2 {
                    for b in 0..NB {
                        let mut s = 0.0;
                        for hx in 0..2 {
                            for hy in 0..2 {
                                s += at(by + hy, hy * 2 + cy, hx * 2 + cx, b, bx + hx);
                            }
                        }
                        hist[(cx * 2 + cy) * NB + b] = s;
                    }
                }
            }
            normalize_l2hys(hist);
        }
    }
}

/// OpenCV's L2-Hys: scale by 1 / (‖h‖ + 0.1 · len), clip at 0.2, scale by 1 / (‖h‖ + 1e-3).
#[inline(always)]
fn normalize_l2hys(hist: &mut [f32]) {
    let sum: f32 = hist.iter().map(|v| v * v).sum();
    let scale = 1.0 / (sum.sqrt() + hist.len() as f32 * 0.1);
    let mut sum2 = 0.0f32;
    for v in hist.iter_mut() {
        *v = (*v * scale).min(0.2);
        sum2 += *v * *v;
    }
    let scale2 = 1.0 / (sum2.sqrt() + 1e-3);
    for v in hist.iter_mut() {
        *v *= scale2;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernels_are_opencvs_block_weights() {
        let k = kernels();
        // Pixel 0 of the left half: weight 1 - 7/15 to cell 0, none to cell 1; the Gaussian
        // factor exp(-15² / 112.5).
        let g0 = (-225.0f32 / 112.5).exp();
        assert!((k[0][0] - g0 * (1.0 - 7.0 / 15.0)).abs() < 1e-6);
        assert_eq!(k[1][0], 0.0);
        // Pixel 7 is the centre of cell 0; pixel 8 starts sharing with cell 1.
        assert!((k[0][7] - (-64.0f32 / 112.5).exp()).abs() < 1e-6);
        assert_eq!(k[1][7], 0.0);
        assert!(k[1][8] > 0.0);
        // Right half: cell 1 always, cell 0 for offsets 0..=6 only.
        assert!(k[3].iter().all(|&v| v > 0.0));
        assert!(k[2][..7].iter().all(|&v| v > 0.0) && k[2][7..].iter().all(|&v| v == 0.0));
    }

    #[test]
    fn portable_and_avx2_code_agree() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for (w, h) in [(120, 120), (300, 120), (45, 30)] {
            let img: Vec<u8> = (0..w * h).map(|i| if i % 7 == 0 { rng.gen() } else { ((i % w) * 3 + (i / w) * 5) as u8 }).collect();
            let mut fast = FastHog::new(w, h).unwrap();
            let mut a = vec![0.0; fast.len()];
            fast.compute(&img, &mut a).unwrap();
            let mut b = vec![0.0; fast.len()];
            fast.compute_body::<false>(&img, &mut b);
            let d = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
            assert!(d < 1e-5, "{w}x{h}: max |diff| {d}");
            assert!(a.iter().any(|&v| v > 0.05));
        }
    }

    #[test]
    fn bad_sizes_and_lengths_are_errors() {
        assert!(FastHog::new(100, 120).is_err());
        assert!(FastHog::new(15, 120).is_err());
        let mut h = FastHog::new(30, 45).unwrap();
        assert_eq!(h.len(), 36 * 2);
        let mut out = vec![0.0; h.len()];
        assert!(h.compute(&[0; 30 * 44], &mut out).is_err());
        assert!(h.compute(&[0; 30 * 45], &mut out[1..]).is_err());
        h.compute(&[0; 30 * 45], &mut out).unwrap();
        assert!(out.iter().all(|&v| v == 0.0), "a flat image has no gradient");
    }
}
