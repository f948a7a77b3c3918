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
//! which we compute once per 15 x 15 cell, separably: votes of one cell row go into a dense
//! per-bin buffer (x permuted to cell-major so both passes vectorise), a vertical pass reduces
//! its 15 rows with the four kernels, a horizontal pass reduces each cell's 15 columns, and each
//! block adds its four cells' terms. Buffers are kept between calls (no allocation per window).

use super::hog::{BINS, BLOCK, CELL, STRIDE};
use super::ClassifyError;

const C: usize = CELL as usize;
const NB: usize = BINS as usize;
/// Kernels per axis: (block half 0/1) x (cell 0/1 of the block).
const NK: usize = 4;
/// Lanes of the passes' inner loops (one AVX register of f32).
const LANES: usize = 8;
/// Values in one block's histogram (2 x 2 cells x bins).
const BLOCK_LEN: usize = 4 * NB;

const _: () = assert!(BLOCK == 2 * CELL && STRIDE == CELL, "the separable HOG needs block = 2 cells, stride = cell");

/// OpenCV's `fastAtan2` polynomial coefficients (degrees), so angles match its `cartToPolar`.
const ATAN_P1: f32 = 0.999_787_841_279_480_7 * (180.0 / std::f64::consts::PI) as f32;
const ATAN_P3: f32 = -0.325_808_397_464_097_5 * (180.0 / std::f64::consts::PI) as f32;
const ATAN_P5: f32 = 0.155_578_651_846_328_1 * (180.0 / std::f64::consts::PI) as f32;
const ATAN_P7: f32 = -0.044_326_555_547_921_28 * (180.0 / std::f64::consts::PI) as f32;
const DEG_TO_RAD: f32 = (std::f64::consts::PI / 180.0) as f32;
/// Bins per radian for unsigned gradients (OpenCV: `nbins / CV_PI`).
const ANGLE_SCALE: f32 = (BINS as f64 / std::f64::consts::PI) as f32;

/// HOG of one window size, with its tables and work buffers (one per thread).
#[derive(Debug, Clone)]
pub struct FastHog {
    w: usize,
    h: usize,
    /// Cells across and down.
    nx: usize,
    ny: usize,
    /// Cells across rounded up to [`LANES`]: the stride of the permuted x axis.
    nxp: usize,
    /// `K[half * 2 + cell][offset]`: Gaussian block window times bilinear cell weight, one axis.
    kern: [[f32; C]; NK],
    /// x → (x % 15) * nxp + x / 15 (cell-major position of the column).
    perm: Vec<usize>,
    /// Per image row: x and y derivatives, then lower bin and the two votes of each pixel.
    dx: Vec<f32>,
    dy: Vec<f32>,
    a0: Vec<f32>,
    a1: Vec<f32>,
    /// Lower bins of the current cell row's 15 image rows (to clear `dense` after use).
    bins: Vec<u8>,
    /// Votes of the current cell row: `[row p][bin][permuted x]`, zero but for the pixels' votes.
    dense: Vec<f32>,
    /// Vertical pass: `[ky][bin][permuted x]`.
    vert: Vec<f32>,
    /// Horizontal pass for every cell row: `[cell row][ky][kx][bin][cell column]`.
    cells: Vec<f32>,
    #[cfg(target_arch = "x86_64")]
    avx2: bool,
}

impl FastHog {
    /// A `width` x `height` window; both multiples of the cell and at least one block.
    pub fn new(width: usize, height: usize) -> Result<Self, ClassifyError> {
        if width % C != 0 || height % C != 0 || width < 2 * C || height < 2 * C {
            return Err(ClassifyError::Input(format!(
                "HOG window {width}x{height}: sides must be multiples of {C} and at least {}",
                2 * C
            )));
        }
        let (nx, ny) = (width / C, height / C);
        let nxp = nx.div_ceil(LANES) * LANES;
        let wp = C * nxp;
        let perm = (0..width).map(|x| (x % C) * nxp + x / C).collect();
        Ok(Self {
            w: width,
            h: height,
            nx,
            ny,
            nxp,
            kern: kernels(),
            perm,
            dx: vec![0.0; width],
            dy: vec![0.0; width],
            a0: vec![0.0; width],
            a1: vec![0.0; width],
            bins: vec![0; C * width],
            dense: vec![0.0; C * NB * wp],
            vert: vec![0.0; NK * NB * wp],
            cells: vec![0.0; ny * NK * NK * NB * nx],
            #[cfg(target_arch = "x86_64")]
            avx2: std::arch::is_x86_feature_detected!("avx2"),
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
        if self.avx2 {
            // SAFETY: AVX2 was detected on this CPU when `self` was made.
            unsafe { self.compute_avx2(img, out) };
            return Ok(());
        }
        self.compute_body(img, out);
        Ok(())
    }

    /// The same code compiled for AVX2 (8-lane loops) where the CPU has it.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn compute_avx2(&mut self, img: &[u8], out: &mut [f32]) {
        self.compute_body(img, out)
    }

    #[inline(always)]
    fn compute_body(&mut self, img: &[u8], out: &mut [f32]) {
        let (w, h) = (self.w, self.h);
        let wp = C * self.nxp;
        for cy in 0..self.ny {
            for p in 0..C {
                let y = cy * C + p;
                // Reflect-101 border, as OpenCV: rows -1 and h read rows 1 and h-2.
                let up = if y == 0 { 1 } else { y - 1 };
                let down = if y + 1 == h { h - 2 } else { y + 1 };
                let row = |r: usize| &img[r * w..(r + 1) * w];
                gradient_row(row(up), row(y), row(down), &mut self.dx, &mut self.dy, &mut self.a0, &mut self.a1, &mut self.bins[p * w..(p + 1) * w]);
                let dense = &mut self.dense[p * NB * wp..(p + 1) * NB * wp];
                let bins = &self.bins[p * w..(p + 1) * w];
                for x in 0..w {
                    let (b0, xp) = (bins[x] as usize, self.perm[x]);
                    let b1 = if b0 + 1 == NB { 0 } else { b0 + 1 };
                    dense[b0 * wp + xp] = self.a0[x];
                    dense[b1 * wp + xp] = self.a1[x];
                }
            }
            vertical_pass(&self.dense, &self.kern, wp, &mut self.vert);
            let cells = &mut self.cells[cy * NK * NK * NB * self.nx..(cy + 1) * NK * NK * NB * self.nx];
            horizontal_pass(&self.vert, &self.kern, wp, self.nx, self.nxp, cells);
            // Back to all zeros for the next cell row.
            for p in 0..C {
                let dense = &mut self.dense[p * NB * wp..(p + 1) * NB * wp];
                for (x, &b0) in self.bins[p * w..(p + 1) * w].iter().enumerate() {
                    let (b0, xp) = (b0 as usize, self.perm[x]);
                    let b1 = if b0 + 1 == NB { 0 } else { b0 + 1 };
                    dense[b0 * wp + xp] = 0.0;
                    dense[b1 * wp + xp] = 0.0;
                }
            }
        }
        assemble_blocks(&self.cells, self.nx, self.ny, out);
    }
}

/// `K[half * 2 + cell][o]` for block-local coordinate t = 15 * half + o: OpenCV's Gaussian block
/// window factor exp(-(t - 15)² / (2σ²)), σ = (30 + 30) / 8, times the bilinear weight of cell
/// `cell` at cell coordinate (t + 0.5) / 15 - 0.5 (zero where the pixel does not reach it).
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

/// One image row: centred derivatives, magnitude, OpenCV's angle and its linear split between
/// the two nearest of the 9 bins (`bins` = lower bin, `a0`/`a1` = its and the next bin's vote).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn gradient_row(up: &[u8], cur: &[u8], down: &[u8], dx: &mut [f32], dy: &mut [f32], a0: &mut [f32], a1: &mut [f32], bins: &mut [u8]) {
    let w = cur.len();
    let (up, down, dx, dy, a0, a1, bins) = (&up[..w], &down[..w], &mut dx[..w], &mut dy[..w], &mut a0[..w], &mut a1[..w], &mut bins[..w]);
    // Reflect-101: columns -1 and w read columns 1 and w-2, so dx is 0 at both ends.
    dx[0] = 0.0;
    dx[w - 1] = 0.0;
    for ((d, &r), &l) in dx[1..w - 1].iter_mut().zip(&cur[2..]).zip(&cur[..w - 2]) {
        *d = f32::from(r) - f32::from(l);
    }
    for x in 0..w {
        dy[x] = f32::from(down[x]) - f32::from(up[x]);
    }
    for x in 0..w {
        let (gx, gy) = (dx[x], dy[x]);
        let mag = (gx * gx + gy * gy).sqrt();
        // OpenCV's atan_f32 (degrees), then its scaling to radians and to bins.
        let (ax, ay) = (gx.abs(), gy.abs());
        let steep = ax < ay;
        let (lo, hi) = if steep { (ax, ay) } else { (ay, ax) };
        let c = lo / (hi + f64::EPSILON as f32);
        let cc = c * c;
        let mut a = (((ATAN_P7 * cc + ATAN_P5) * cc + ATAN_P3) * cc + ATAN_P1) * c;
        a = if steep { 90.0 - a } else { a };
        a = if gx < 0.0 { 180.0 - a } else { a };
        a = if gy < 0.0 { 360.0 - a } else { a };
        let t = (a * DEG_TO_RAD) * ANGLE_SCALE - 0.5;
        // floor(t) for t in [-0.5, 17.5]: truncation of the positive t + 1.
        let lower = (t + 1.0) as i32 - 1;
        let frac = t - lower as f32;
        a0[x] = mag * (1.0 - frac);
        a1[x] = mag * frac;
        let b = if lower < 0 { lower + NB as i32 } else if lower >= NB as i32 { lower - NB as i32 } else { lower };
        bins[x] = b as u8;
    }
}

/// `vert[ky][bin][x'] = sum over p of K[ky][p] * dense[p][bin][x']`, 8 lanes at a time with the
/// four kernels' sums kept in registers over the 15 rows.
#[inline(always)]
fn vertical_pass(dense: &[f32], kern: &[[f32; C]; NK], wp: usize, vert: &mut [f32]) {
    for b in 0..NB {
        for xc in (0..wp).step_by(LANES) {
            let mut acc = [[0.0f32; LANES]; NK];
            for p in 0..C {
                let base = (p * NB + b) * wp + xc;
                let r = &dense[base..base + LANES];
                for (k, acc) in acc.iter_mut().enumerate() {
                    let kw = kern[k][p];
                    for l in 0..LANES {
                        acc[l] += kw * r[l];
                    }
                }
            }
            for (k, acc) in acc.iter().enumerate() {
                let base = (k * NB + b) * wp + xc;
                vert[base..base + LANES].copy_from_slice(acc);
            }
        }
    }
}

/// `cells[ky][kx][bin][cell x] = sum over o of K[kx][o] * vert[ky][bin][o * nxp + cell x]`:
/// the permuted x axis makes each cell's 15 columns 15 contiguous runs of `nxp` values.
#[inline(always)]
fn horizontal_pass(vert: &[f32], kern: &[[f32; C]; NK], wp: usize, nx: usize, nxp: usize, cells: &mut [f32]) {
    for ky in 0..NK {
        for b in 0..NB {
            let src = &vert[(ky * NB + b) * wp..(ky * NB + b + 1) * wp];
            for (kx, kw) in kern.iter().enumerate() {
                let dst = &mut cells[((ky * NK + kx) * NB + b) * nx..((ky * NK + kx) * NB + b + 1) * nx];
                for sc in (0..nxp).step_by(LANES) {
                    let mut acc = [0.0f32; LANES];
                    for (o, &k) in kw.iter().enumerate() {
                        let r = &src[o * nxp + sc..o * nxp + sc + LANES];
                        for l in 0..LANES {
                            acc[l] += k * r[l];
                        }
                    }
                    let n = LANES.min(nx - sc);
                    dst[sc..sc + n].copy_from_slice(&acc[..n]);
                }
            }
        }
    }
}

/// Each block's 36 values from its four cells' terms, L2-Hys normalised, in OpenCV's order.
#[inline(always)]
fn assemble_blocks(cells: &[f32], nx: usize, ny: usize, out: &mut [f32]) {
    let row_len = NK * NK * NB * nx;
    let at = |cy: usize, ky: usize, kx: usize, b: usize, cx: usize| cells[cy * row_len + ((ky * NK + kx) * NB + b) * nx + cx];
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
