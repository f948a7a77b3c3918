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
//! which we compute once per 15 x 15 cell, separably, in passes that vectorise:
//!
//! 1. per image row, one 8-lane pass gives every pixel's gradient, magnitude, OpenCV's
//!    `fastAtan2` polynomial angle in bins and its split between the two nearest bins (a lower
//!    bin *slot* and two votes; bin slots make the two bins adjacent, see `SLOTS`);
//! 2. each pixel adds its two votes, times the four vertical kernels' weights at its row, into
//!    its column's `[slot][ky]` sums for the cell row (one 8-float multiply-add, the two slots
//!    being adjacent);
//! 3. per cell and horizontal kernel, the kernel's non-zero columns are summed, all 36
//!    (bin, ky) sums at once in registers;
//! 4. each block adds its four cells' terms and is L2-Hys normalised.
//!
//! Buffers are kept between calls (no allocation per window); where the CPU has AVX2 and FMA
//! the same code runs compiled for them.

use super::hog::{BINS, BLOCK, CELL, STRIDE};
use super::ClassifyError;

const C: usize = CELL as usize;
const NB: usize = BINS as usize;
/// Kernels per axis: (block half 0/1) x (cell 0/1 of the block).
const NK: usize = 4;
/// Cells per column chunk: 8 x 15 columns of `[slot][ky]` sums are 21 KB, in L1 with the rest.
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

/// Bin slots per column: slot `s` = bin `s - 1` for 1..=9, slot 0 = bin 8 (the lower bin of
/// angles below half a bin) and slot 10 = bin 0 (the upper bin of angles in bin 8), so a pixel's
/// two votes go to adjacent slots `s`, `s + 1` without a wrap test; the ends are folded in
/// before the horizontal pass.
const SLOTS: usize = NB + 2;

/// One column's vertical sums: `[slot][ky]`.
type Column = [[f32; NK]; SLOTS];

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
    /// Per kernel, the offsets where it is non-zero (a run).
    support: [std::ops::Range<usize>; NK],
    /// One image row chunk: x derivative, each pixel's lower bin slot and its votes for the
    /// slot and the next.
    dx: Vec<f32>,
    slot: Vec<u32>,
    a0: Vec<f32>,
    a1: Vec<f32>,
    /// The current cell row chunk's column sums.
    vert: Vec<Column>,
    /// Every cell's terms: `[cell row][cell column][kx][bin]`, lanes = ky.
    cells: Vec<[[f32; NK]; NB]>,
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
        let support = std::array::from_fn(|k| {
            let first = kern[k].iter().position(|&v| v != 0.0).unwrap_or(C);
            let end = kern[k].iter().rposition(|&v| v != 0.0).map_or(first, |i| i + 1);
            first..end
        });
        Ok(Self {
            w: width,
            h: height,
            nx,
            ny,
            kern,
            kern_t,
            support,
            dx: vec![0.0; chunk],
            slot: vec![0; chunk],
            a0: vec![0.0; chunk],
            a1: vec![0.0; chunk],
            vert: vec![[[0.0; NK]; SLOTS]; chunk],
            cells: vec![[[0.0; NK]; NB]; ny * nx * NK],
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
                let n = x1 - x0;
                let vert = &mut self.vert[..n];
                vert.fill([[0.0; NK]; SLOTS]);
                for p in 0..C {
                    let y = cy * C + p;
                    // Reflect-101 border, as OpenCV: rows -1 and h read rows 1 and h-2.
                    let up = if y == 0 { 1 } else { y - 1 };
                    let down = if y + 1 == h { h - 2 } else { y + 1 };
                    let row = |r: usize| &img[r * w..(r + 1) * w];
                    let (slot, a0, a1) = (&mut self.slot[..n], &mut self.a0[..n], &mut self.a1[..n]);
                    gradient_row::<FMA>(row(up), row(y), row(down), x0, &mut self.dx[..n], slot, a0, a1);
                    let kv = self.kern_t[p];
                    for (((col, &s), &v0), &v1) in vert.iter_mut().zip(&*slot).zip(&*a0).zip(&*a1) {
                        // s <= 9 always; the min lets the compiler drop the bounds checks.
                        let s = (s as usize).min(SLOTS - 2);
                        for k in 0..NK {
                            col[s][k] = madd::<FMA>(v0, kv[k], col[s][k]);
                        }
                        for k in 0..NK {
                            col[s + 1][k] = madd::<FMA>(v1, kv[k], col[s + 1][k]);
                        }
                    }
                }
                let cells = &mut self.cells[(cy * nx + cx0) * NK..(cy * nx + cx1) * NK];
                for (cols, dst) in vert.chunks_exact_mut(C).zip(cells.chunks_exact_mut(NK)) {
                    horizontal::<FMA>(cols, &self.kern, &self.support, dst);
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

/// One cell's terms `dst[kx][bin][ky]` from its 15 columns' vertical sums: folds the wrap
/// slots into their bins, then per kernel adds its non-zero columns, all 36 (bin, ky) sums at
/// once (kept in registers).
#[inline(always)]
fn horizontal<const FMA: bool>(cols: &mut [Column], kern: &[[f32; C]; NK], support: &[std::ops::Range<usize>; NK], dst: &mut [[[f32; NK]; NB]]) {
    for col in cols.iter_mut() {
        let (below, above) = (col[0], col[NB + 1]);
        for (d, v) in col[NB].iter_mut().zip(below) {
            *d += v;
        }
        for (d, v) in col[1].iter_mut().zip(above) {
            *d += v;
        }
    }
    for ((k, os), dst) in kern.iter().zip(support).zip(dst) {
        let mut acc = [[0.0f32; NK]; NB];
        for (col, &kv) in cols[os.clone()].iter().zip(&k[os.clone()]) {
            for (a, v) in acc.iter_mut().zip(&col[1..=NB]) {
                for l in 0..NK {
                    a[l] = madd::<FMA>(kv, v[l], a[l]);
                }
            }
        }
        *dst = acc;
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
/// linear split between the two nearest of the 9 bins (`slot` = the lower bin's slot, see
/// [`SLOTS`]; `a0`/`a1` = the votes for it and the next). One pass of 8-lane arithmetic.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn gradient_row<const FMA: bool>(up: &[u8], cur: &[u8], down: &[u8], x0: usize, dx: &mut [f32], slot: &mut [u32], a0: &mut [f32], a1: &mut [f32]) {
    let (w, n) = (cur.len(), dx.len());
    let (up, down, slot, a0, a1) = (&up[x0..x0 + n], &down[x0..x0 + n], &mut slot[..n], &mut a0[..n], &mut a1[..n]);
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
    // Adding and subtracting 1.5 * 2^23 rounds to an integer (|t| < 2^22) with float ops only,
    // which vectorise without SSE4.1's round; adding 2^23 to a small whole float puts it in
    // the low mantissa bits (a vectorisable float-to-int for 0..=15).
    const ROUND: f32 = 12_582_912.0;
    const TO_INT: f32 = 8_388_608.0;
    for (((((&gx, &u), &d), s), a0), a1) in dx.iter().zip(up).zip(down).zip(slot).zip(a0).zip(a1) {
        let gy = (i32::from(d) - i32::from(u)) as f32;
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
        // one is negative. The sign bits decide (one test, no multiply); where one derivative
        // is +0 this differs from the product's sign only in angles with equal votes: 90°
        // either way, or 0° against 180°, which both split half and half between bins 8 and 0.
        a = if ((gx.to_bits() ^ gy.to_bits()) as i32) < 0 { HALF - a } else { a };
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
        *a0 = mag * (1.0 - frac);
        *a1 = mag * frac;
        // t is in [-0.5, 8.5]: lower in -1..=8, its slot lower + 1 (see SLOTS).
        *s = (lower + (1.0 + TO_INT)).to_bits() & 15;
    }
}

/// Each block's 36 values from its four cells' terms, L2-Hys normalised, in OpenCV's order.
#[inline(always)]
fn assemble_blocks(cells: &[[[f32; NK]; NB]], nx: usize, ny: usize, out: &mut [f32]) {
    let nby = ny - 1;
    for (bx, col) in out.chunks_exact_mut(nby * BLOCK_LEN).enumerate() {
        for (by, hist) in col.chunks_exact_mut(BLOCK_LEN).enumerate() {
            // Cell (bx + hx, by + hy)'s terms for the block's cell (cx, cy).
            let at = |hx: usize, hy: usize, cx: usize| &cells[((by + hy) * nx + bx + hx) * NK + hx * 2 + cx];
            for (i, cell) in hist.chunks_exact_mut(NB).enumerate() {
                let (cx, cy) = (i / 2, i % 2);
                let (t00, t01, t10, t11) = (at(0, 0, cx), at(0, 1, cx), at(1, 0, cx), at(1, 1, cx));
                for (b, v) in cell.iter_mut().enumerate() {
                    *v = t00[b][cy] + t01[b][2 + cy] + t10[b][cy] + t11[b][2 + cy];
                }
            }
            normalize_l2hys(hist);
        }
    }
}

/// Sum of squares in 8 running sums (vectorisable; OpenCV sums in SIMD lanes too).
#[inline(always)]
fn sum_sq(v: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let mut chunks = v.chunks_exact(8);
    for ch in &mut chunks {
        for (a, x) in acc.iter_mut().zip(ch) {
            *a += x * x;
        }
    }
    let rest: f32 = chunks.remainder().iter().map(|x| x * x).sum();
    acc.iter().sum::<f32>() + rest
}

/// OpenCV's L2-Hys: scale by 1 / (‖h‖ + 0.1 · len), clip at 0.2, scale by 1 / (‖h‖ + 1e-3).
#[inline(always)]
fn normalize_l2hys(hist: &mut [f32]) {
    let scale = 1.0 / (sum_sq(hist).sqrt() + hist.len() as f32 * 0.1);
    for v in hist.iter_mut() {
        *v = (*v * scale).min(0.2);
    }
    let scale2 = 1.0 / (sum_sq(hist).sqrt() + 1e-3);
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
