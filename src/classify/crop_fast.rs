//! The PTZ classifier's crop in one pass from the colour frame: grey conversion, border
//! replication and area resampling fused, with no grey copy of the region, no padded copy and no
//! OpenCV call. It gives the same window bytes as the reference path ([`super::hog::gray_crop`],
//! then [`super::hog::crop_window_mat`]: `copyMakeBorder` BORDER_REPLICATE + `resize`), which
//! the tests and `benches/ptz.rs` keep beside it.
//!
//! Equality rests on doing OpenCV 4.6's arithmetic in its order (`resize.cpp`):
//! - a whole-number shrink on both axes (`resizeAreaFast_`) averages each box with integer sums,
//!   rounding `(s + 2) >> 2` for 2x2 and `cvRound(s * (1.f / area))` otherwise;
//! - any other shrink (`resizeArea_`) weights source pixels by their overlap
//!   (`computeResizeAreaTab`, weights computed in f64 and stored as f32), sums each source row
//!   horizontally in f32 in table order, then the rows vertically, and rounds half to even.
//!
//! Rust never fuses a multiply and an add on its own, and OpenCV's scalar code there is built
//! for the SSE2 baseline (no FMA), so the float results are bit-equal. Enlarging (the enlarged
//! box narrower than the window: OpenCV's fixed-point bilinear) stays with OpenCV.

use super::hog::{crop_window_mat, enlarge_to_aspect, gray_crop, gray_mat, HogWindow};
use super::ClassifyError;
use crate::geom::Rect;
use crate::image::{gray_of, BgrImage, GrayImage};
use opencv::prelude::*;

/// One axis's area weights (OpenCV's `DecimateAlpha` table) in a fixed-width layout: output
/// `d` sums `src[k * dsize + d] * weight[k * dsize + d]` for `k` in `0..taps`, in that order.
/// Samples with fewer than `taps` terms end with weight-0 terms on their last source sample
/// (`x + 0 * g` is exactly `x`), so the horizontal pass runs `taps` straight loops over `d`.
#[derive(Debug, Default)]
struct AreaTab {
    /// (source length, output length) the table is for.
    key: (usize, usize),
    taps: usize,
    /// Real (unpadded) terms per output sample.
    count: Vec<usize>,
    src: Vec<u32>,
    weight: Vec<f32>,
}

impl AreaTab {
    /// `computeResizeAreaTab` for shrinking `ssize` samples to `dsize` with OpenCV's `scale`
    /// (`1 / (dsize / ssize)` in f64, not `ssize / dsize`: the two can differ in the last bit).
    fn build(&mut self, ssize: usize, dsize: usize) {
        if self.key == (ssize, dsize) && !self.count.is_empty() {
            return;
        }
        let scale = 1.0 / (dsize as f64 / ssize as f64);
        let last = ssize as i64 - 1;
        let mut per: Vec<Vec<(u32, f32)>> = Vec::with_capacity(dsize);
        for d in 0..dsize {
            let mut t = Vec::new();
            let fs1 = d as f64 * scale;
            let fs2 = fs1 + scale;
            let cell = scale.min(ssize as f64 - fs1);
            let s2 = (fs2.floor() as i64).min(last);
            let s1 = (fs1.ceil() as i64).min(s2);
            if s1 as f64 - fs1 > 1e-3 {
                t.push(((s1 - 1) as u32, ((s1 as f64 - fs1) / cell) as f32));
            }
            for s in s1..s2 {
                t.push((s as u32, (1.0 / cell) as f32));
            }
            if fs2 - s2 as f64 > 1e-3 {
                t.push((s2 as u32, ((fs2 - s2 as f64).min(1.0).min(cell) / cell) as f32));
            }
            per.push(t);
        }
        self.key = (ssize, dsize);
        self.taps = per.iter().map(Vec::len).max().unwrap_or(0);
        self.count = per.iter().map(Vec::len).collect();
        self.src = vec![0; self.taps * dsize];
        self.weight = vec![0.0; self.taps * dsize];
        for (d, t) in per.iter().enumerate() {
            let pad = t.last().map_or(0, |&(s, _)| s);
            for k in 0..self.taps {
                let (s, w) = t.get(k).copied().unwrap_or((pad, 0.0));
                self.src[k * dsize + d] = s;
                self.weight[k * dsize + d] = w;
            }
        }
    }

    /// Output `d`'s real terms: (source sample, weight).
    fn terms(&self, d: usize) -> impl Iterator<Item = (usize, f32)> + '_ {
        let n = self.key.1;
        (0..self.count[d]).map(move |k| (self.src[k * n + d] as usize, self.weight[k * n + d]))
    }

    /// `out[d] = Σ_k row[src] * weight` in term order, padding included (exact, see above).
    #[inline(always)]
    fn apply(&self, row: &[f32], out: &mut [f32]) {
        let n = self.key.1;
        assert!(row.len() == self.key.0 && out.len() == n && self.src.len() == self.taps * n);
        // SAFETY: `build` makes every `src` entry < `ssize` = `row.len()` (asserted above).
        let at = |s: u32| unsafe { *row.get_unchecked(s as usize) };
        out.fill(0.0);
        for k in 0..self.taps {
            let (src, wt) = (&self.src[k * n..(k + 1) * n], &self.weight[k * n..(k + 1) * n]);
            for ((o, &s), &w) in out.iter_mut().zip(src).zip(wt) {
                *o += at(s) * w;
            }
        }
    }
}

/// OpenCV's `saturate_cast<uchar>(float)`: `cvRound` (half to even) then clamp.
#[inline]
fn round_u8(v: f32) -> u8 {
    v.round_ties_even().clamp(0.0, 255.0) as u8
}

/// Reusable buffers for cutting HOG windows straight out of colour frames (one per thread).
#[derive(Debug)]
pub struct WindowCropper {
    xtab: AreaTab,
    ytab: AreaTab,
    /// One source row of the enlarged box in grey, and as f32 for the weighted path.
    grey_u8: Vec<u8>,
    grey_row: Vec<f32>,
    /// Column sums of the current output row's source rows (whole-number path).
    col_sum: Vec<u32>,
    /// One source row resampled horizontally, and the vertical sums of the current output row.
    hrow: Vec<f32>,
    vsum: Vec<f32>,
    /// The grey region and its OpenCV crop, for the enlarging case.
    grey: GrayImage,
    /// The last window, `w * h` bytes row-major.
    out: Vec<u8>,
    #[cfg(target_arch = "x86_64")]
    avx2: bool,
}

impl Default for WindowCropper {
    fn default() -> Self {
        Self {
            xtab: AreaTab::default(),
            ytab: AreaTab::default(),
            grey_u8: Vec::new(),
            grey_row: Vec::new(),
            col_sum: Vec::new(),
            hrow: Vec::new(),
            vsum: Vec::new(),
            grey: GrayImage::new(0, 0),
            out: Vec::new(),
            #[cfg(target_arch = "x86_64")]
            avx2: std::arch::is_x86_feature_detected!("avx2"),
        }
    }
}

impl WindowCropper {
    pub fn new() -> Self {
        Self::default()
    }

    /// The `window`-sized grey view of `bbox` in `frame` (row-major bytes), equal to
    /// [`crop_window_mat`] on the grey frame: the box enlarged to the window's aspect, the frame's
    /// border replicated where it leaves the frame, area-averaged down to the window. Errors as
    /// the reference does (non-finite box, box outside the frame).
    pub fn crop(&mut self, frame: &BgrImage, bbox: Rect, window: HogWindow) -> Result<&[u8], ClassifyError> {
        if !(bbox.x.is_finite() && bbox.y.is_finite() && bbox.w.is_finite() && bbox.h.is_finite()) {
            return Err(ClassifyError::Input(format!("box {bbox:?} is not finite")));
        }
        if frame.width == 0 || frame.height == 0 || frame.data.len() != frame.width * frame.height * 3 {
            return Err(ClassifyError::Input(format!("colour frame {}x{} with {} bytes", frame.width, frame.height, frame.data.len())));
        }
        let r = enlarge_to_aspect(bbox, window.aspect_w_over_h());
        let (fw, fh) = (frame.width as i64, frame.height as i64);
        let (bx, by, bw, bh) = (r.x as i64, r.y as i64, r.width as usize, r.height as usize);
        if bx.max(0) >= (bx + bw as i64).min(fw) || by.max(0) >= (by + bh as i64).min(fh) {
            return Err(ClassifyError::Input(format!("box {bbox:?} lies outside the {fw}x{fh} frame")));
        }
        let (ww, wh) = window.size();
        if bw < ww || bh < wh {
            // Enlarging (bilinear, or OpenCV's area mode on a box shorter than the window).
            return self.crop_with_opencv(frame, bbox, window);
        }
        let scale = |s: usize, d: usize| 1.0 / (d as f64 / s as f64);
        let (sx, sy) = (scale(bw, ww), scale(bh, wh));
        let whole = |s: f64| (s - s.round_ties_even()).abs() < f64::EPSILON;
        self.out.resize(ww * wh, 0);
        let k = (whole(sx) && whole(sy)).then(|| (sx.round_ties_even() as usize, sy.round_ties_even() as usize));
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: AVX2 was detected on this CPU when `self` was made.
            unsafe { self.shrink_avx2(frame, bx, by, (bw, bh), (ww, wh), k) };
            return Ok(&self.out);
        }
        self.shrink(frame, bx, by, (bw, bh), (ww, wh), k);
        Ok(&self.out)
    }

    /// Grey values of source row `sy` of the box (frame row clamped) for box columns `0..bw`
    /// (frame columns clamped) into `out`.
    #[inline(always)]
    fn grey_row_of(frame: &BgrImage, bx: i64, by: i64, sy: usize, out: &mut [u8]) {
        let bw = out.len();
        let (fw, fh) = (frame.width as i64, frame.height as i64);
        let fy = (by + sy as i64).clamp(0, fh - 1) as usize;
        let row = &frame.data[fy * frame.width * 3..(fy + 1) * frame.width * 3];
        // Box columns that fall inside the frame: [c0, c1).
        let c0 = (-bx).clamp(0, bw as i64) as usize;
        let c1 = (fw - bx).clamp(c0 as i64, bw as i64) as usize;
        let first = (bx + c0 as i64) as usize;
        let src = &row[first * 3..(first + c1 - c0) * 3];
        for (o, px) in out[c0..c1].iter_mut().zip(src.chunks_exact(3)) {
            *o = gray_of(px);
        }
        if c0 > 0 {
            out[..c0].fill(gray_of(&row[..3]));
        }
        if c1 < bw {
            out[c1..].fill(gray_of(&row[row.len() - 3..]));
        }
    }

    /// Whole-number shrink by `kx` x `ky` (`resizeAreaFast_`).
    #[inline(always)]
    fn area_whole(&mut self, frame: &BgrImage, bx: i64, by: i64, kx: usize, ky: usize, (ww, wh): (usize, usize)) {
        let bw = ww * kx;
        self.grey_u8.resize(bw, 0);
        self.col_sum.resize(bw, 0);
        let area = (kx * ky) as u32;
        let inv = 1.0f32 / area as f32;
        for dy in 0..wh {
            self.col_sum.fill(0);
            for sy in dy * ky..(dy + 1) * ky {
                Self::grey_row_of(frame, bx, by, sy, &mut self.grey_u8);
                for (s, &g) in self.col_sum.iter_mut().zip(&self.grey_u8) {
                    *s += g as u32;
                }
            }
            let out = &mut self.out[dy * ww..(dy + 1) * ww];
            if kx == 2 && ky == 2 {
                for (o, s) in out.iter_mut().zip(self.col_sum.chunks_exact(2)) {
                    *o = ((s[0] + s[1] + 2) >> 2) as u8;
                }
            } else {
                for (o, s) in out.iter_mut().zip(self.col_sum.chunks_exact(kx)) {
                    *o = round_u8(s.iter().sum::<u32>() as f32 * inv);
                }
            }
        }
    }

    /// Fractional shrink (`resizeArea_`): per source row a weighted horizontal sum, then a
    /// weighted sum of those rows per output row, all in f32 in OpenCV's order.
    #[inline(always)]
    fn area_weighted(&mut self, frame: &BgrImage, bx: i64, by: i64, (bw, bh): (usize, usize), (ww, wh): (usize, usize)) {
        self.xtab.build(bw, ww);
        self.ytab.build(bh, wh);
        self.grey_u8.resize(bw, 0);
        self.grey_row.resize(bw, 0.0);
        self.hrow.resize(ww, 0.0);
        self.vsum.resize(ww, 0.0);
        let mut cached = usize::MAX;
        for dy in 0..wh {
            self.vsum.fill(0.0);
            for (sy, beta) in self.ytab.terms(dy) {
                if sy != cached {
                    Self::grey_row_of(frame, bx, by, sy, &mut self.grey_u8);
                    for (f, &g) in self.grey_row.iter_mut().zip(&self.grey_u8) {
                        *f = g as f32;
                    }
                    self.xtab.apply(&self.grey_row, &mut self.hrow);
                    cached = sy;
                }
                for (s, h) in self.vsum.iter_mut().zip(&self.hrow) {
                    *s += beta * h;
                }
            }
            for (o, s) in self.out[dy * ww..(dy + 1) * ww].iter_mut().zip(&self.vsum) {
                *o = round_u8(*s);
            }
        }
    }

    /// Both shrink paths, one of them compiled for AVX2 (wider loops; no FMA, which would
    /// change the sums).
    #[inline(always)]
    fn shrink(&mut self, frame: &BgrImage, bx: i64, by: i64, b: (usize, usize), win: (usize, usize), whole: Option<(usize, usize)>) {
        match whole {
            Some((kx, ky)) => self.area_whole(frame, bx, by, kx, ky, win),
            None => self.area_weighted(frame, bx, by, b, win),
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn shrink_avx2(&mut self, frame: &BgrImage, bx: i64, by: i64, b: (usize, usize), win: (usize, usize), whole: Option<(usize, usize)>) {
        self.shrink(frame, bx, by, b, win, whole)
    }

    /// The reference path, for enlarging: grey region, then OpenCV's pad and resize.
    fn crop_with_opencv(&mut self, frame: &BgrImage, bbox: Rect, window: HogWindow) -> Result<&[u8], ClassifyError> {
        let local = gray_crop(frame, bbox, &[window], &mut self.grey)?;
        let win = crop_window_mat(&gray_mat(&self.grey)?, local, window)?;
        let (ww, wh) = window.size();
        let read = |source| ClassifyError::OpenCv { context: "reading the crop", source };
        self.out.clear();
        if win.is_continuous() {
            self.out.extend_from_slice(win.data_bytes().map_err(read)?);
        } else {
            for y in 0..wh as i32 {
                self.out.extend_from_slice(&win.at_row::<u8>(y).map_err(read)?[..ww]);
            }
        }
        Ok(&self.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::classify::hog::gray_from_mat;
    use rand::{Rng, SeedableRng};

    /// A textured colour frame: smooth shading, sharp edges and per-pixel noise, so area sums
    /// land on rounding ties (2x2 sums of 4k + 2) and every weight matters.
    fn frame(w: usize, h: usize, seed: u64) -> BgrImage {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut img = BgrImage::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let base = ((x as f64 * 0.13).sin() * 70.0 + (y as f64 * 0.05).cos() * 50.0 + 128.0) as i32;
                let edge = if (x / 17 + y / 11) % 3 == 0 { 60 } else { 0 };
                let px = [0, 1, 2].map(|c| (base + edge + rng.gen_range(-25..=25) + c * 9).clamp(0, 255) as u8);
                img.set(x, y, px);
            }
        }
        img
    }

    /// The reference: grey copy of the region, then OpenCV's pad + resize.
    fn reference(img: &BgrImage, bbox: Rect, window: HogWindow) -> Result<Vec<u8>, ClassifyError> {
        let mut g = GrayImage::new(0, 0);
        let local = gray_crop(img, bbox, &[window], &mut g)?;
        Ok(gray_from_mat(&crop_window_mat(&gray_mat(&g)?, local, window)?)?.data)
    }

    fn assert_same(c: &mut WindowCropper, img: &BgrImage, b: Rect, window: HogWindow) {
        let want = reference(img, b, window).unwrap();
        let got = c.crop(img, b, window).unwrap();
        if got != want.as_slice() {
            let (i, d) = got.iter().zip(&want).map(|(p, q)| p.abs_diff(*q)).enumerate().max_by_key(|&(_, d)| d).unwrap();
            let n = got.iter().zip(&want).filter(|(p, q)| p != q).count();
            panic!("{window:?} {b:?} (enlarged {:?}): {n} pixels differ, largest {d} at {i}", enlarge_to_aspect(b, window.aspect_w_over_h()));
        }
    }

    const WINDOWS: [HogWindow; 2] = [HogWindow::Square120, HogWindow::Wide300x120];

    #[test]
    fn equals_opencv_on_random_boxes_crossing_every_edge() {
        let (w, h) = (320usize, 240usize);
        let img = frame(w, h, 3);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut c = WindowCropper::new();
        for _ in 0..150 {
            // Corners anywhere from well outside to well inside; sides from tiny to larger than
            // the frame; fractional coordinates.
            let bw = if rng.gen_bool(0.2) { rng.gen_range(0.5..8.0) } else { rng.gen_range(8.0..420.0) };
            let bh = if rng.gen_bool(0.2) { rng.gen_range(0.5..8.0) } else { rng.gen_range(8.0..320.0) };
            let x = rng.gen_range(-bw * 0.9..w as f64 - bw * 0.1);
            let y = rng.gen_range(-bh * 0.9..h as f64 - bh * 0.1);
            let b = Rect::new(x, y, bw, bh);
            for window in WINDOWS {
                if reference(&img, b, window).is_ok() {
                    assert_same(&mut c, &img, b, window);
                } else {
                    assert!(c.crop(&img, b, window).is_err(), "{b:?}");
                }
            }
        }
    }

    #[test]
    fn equals_opencv_at_whole_number_and_unit_scales() {
        let img = frame(700, 400, 9);
        let mut c = WindowCropper::new();
        // Enlarged boxes of exactly 1x, 2x, 3x (and 2x by 2x for the wide window), inside and
        // past each edge: the integer-sum path with both of OpenCV's roundings, and the copy.
        for side in [120.0, 240.0, 360.0] {
            for (x, y) in [(50.0, 20.0), (-60.0, 10.0), (600.0, 30.0), (100.0, -90.0), (200.0, 300.0)] {
                assert_same(&mut c, &img, Rect::new(x, y, side, side), HogWindow::Square120);
                assert_same(&mut c, &img, Rect::new(x, y, side * 2.5, side), HogWindow::Wide300x120);
            }
        }
        // A box both far wider and taller than the frame.
        assert_same(&mut c, &img, Rect::new(-300.0, -200.0, 1300.0, 900.0), HogWindow::Square120);
        assert_same(&mut c, &img, Rect::new(-300.0, -200.0, 1300.0, 900.0), HogWindow::Wide300x120);
    }

    #[test]
    fn realistic_boxes_and_errors() {
        let img = frame(1024, 768, 1);
        let mut c = WindowCropper::new();
        // A pedestrian 90x220 and a car 300x140 in a 1024x768 PTZ frame, and small ones.
        for b in [Rect::new(400.0, 300.0, 90.0, 220.0), Rect::new(350.5, 400.5, 300.0, 140.0), Rect::new(10.0, 700.0, 35.0, 80.0)] {
            for window in WINDOWS {
                assert_same(&mut c, &img, b, window);
            }
        }
        for bad in [Rect::new(1100.0, 10.0, 20.0, 20.0), Rect::new(10.0, f64::INFINITY, 20.0, 20.0), Rect::new(10.0, 10.0, f64::NAN, 20.0)] {
            assert!(c.crop(&img, bad, HogWindow::Square120).is_err(), "{bad:?}");
        }
        assert!(c.crop(&BgrImage::new(0, 0), Rect::new(0.0, 0.0, 5.0, 5.0), HogWindow::Square120).is_err());
    }

    #[test]
    fn area_table_weights_cover_each_output_sample() {
        let mut t = AreaTab::default();
        for (s, d) in [(121, 120), (150, 120), (219, 120), (350, 300), (1000, 120)] {
            t.build(s, d);
            for k in 0..d {
                let sum: f64 = t.terms(k).map(|(_, w)| w as f64).sum();
                assert!((sum - 1.0).abs() < 1e-5, "{s}->{d} sample {k}: weights sum to {sum}");
                assert!(t.terms(k).all(|(i, _)| i < s));
            }
            assert!(t.taps <= (s as f64 / d as f64).ceil() as usize + 1, "{s}->{d}: {} taps", t.taps);
        }
    }
}
