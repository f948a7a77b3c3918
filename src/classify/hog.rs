//! PTZ-side appearance features (DESIGN §3): enlarge the object's box to the classifier's aspect
//! ratio, crop, resize to the detection window, and compute the HOG descriptor — ours
//! ([`super::hog_fast`]), equal to OpenCV's `HOGDescriptor`, which stays as [`HogBackend::OpenCv`].
//!
//! Windows (W x H): 120x120 for pedestrian/motorcycle (1764 features) and 300x120 for car/van
//! (4788 features); block 30x30, block stride 15x15, cell 15x15, 9 unsigned orientation bins,
//! L2-Hys block normalisation (OpenCV's defaults otherwise).
//!
//! Where the enlarged box runs past the image border the missing pixels are replicated from the
//! border rather than the box shifted inwards: shifting would move the object off the window's
//! centre (the SVM is trained on centred objects), and zero padding would add a strong straight
//! edge that HOG would see as part of the object.

use super::crop_fast::WindowCropper;
use super::hog_fast::FastHog;
use super::ClassifyError;
use crate::geom::Rect;
use crate::image::{BgrImage, GrayImage};
use opencv::core::{self, Mat, Size, Vector};
use opencv::objdetect::{HOGDescriptor, HOGDescriptor_HistogramNormType};
use opencv::prelude::*;
use opencv::boxed_ref::BoxedRef;
use opencv::{imgproc, Error as CvError};
use serde::{Deserialize, Serialize};

/// Which detection window (and so which HOG+SVM) a crop is made for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HogWindow {
    /// 120x120 (H:W = 1:1): pedestrian vs motorcycle.
    Square120,
    /// 300x120 W x H (H:W = 1:2.5): car vs van.
    Wide300x120,
}

/// Block, stride and cell side (pixels) and orientation bins, as the paper.
pub(crate) const BLOCK: i32 = 30;
pub(crate) const STRIDE: i32 = 15;
pub(crate) const CELL: i32 = 15;
pub(crate) const BINS: i32 = 9;

impl HogWindow {
    /// (width, height) in pixels.
    pub fn size(self) -> (usize, usize) {
        match self {
            HogWindow::Square120 => (120, 120),
            HogWindow::Wide300x120 => (300, 120),
        }
    }
    /// Width / height of the window (1 or 2.5): the aspect the box is enlarged to.
    pub fn aspect_w_over_h(self) -> f64 {
        let (w, h) = self.size();
        w as f64 / h as f64
    }
    /// Descriptor length: blocks across × blocks down × cells per block × bins.
    pub fn feature_len(self) -> usize {
        let (w, h) = self.size();
        let blocks = |side: usize| (side - BLOCK as usize) / STRIDE as usize + 1;
        let cells_per_block = (BLOCK / CELL).pow(2) as usize;
        blocks(w) * blocks(h) * cells_per_block * BINS as usize
    }
}

fn cv(context: &'static str) -> impl FnOnce(CvError) -> ClassifyError {
    move |source| ClassifyError::OpenCv { context, source }
}

/// The box enlarged about its centre to width/height = `aspect`, in whole pixels (may extend
/// past the image). The larger side is kept, the other grown; never shrunk.
pub fn enlarge_to_aspect(bbox: Rect, aspect: f64) -> core::Rect {
    let (w, h) = (bbox.w.max(1.0), bbox.h.max(1.0));
    let (w2, h2) = if w / h < aspect { (h * aspect, h) } else { (w, w / aspect) };
    let (wi, hi) = (w2.round().max(1.0), h2.round().max(1.0));
    let c = bbox.center();
    let x0 = (c.x - wi / 2.0).round();
    let y0 = (c.y - hi / 2.0).round();
    core::Rect::new(x0 as i32, y0 as i32, wi as i32, hi as i32)
}

/// Crops `window`'s view of `bbox` from an 8-bit single-channel `frame`: enlarge to the window's
/// aspect, replicate the border where the box leaves the image, resize (area interpolation when
/// shrinking, bilinear when enlarging). Errors when the box does not overlap the frame.
pub fn crop_window_mat(frame: &impl MatTraitConst, bbox: Rect, window: HogWindow) -> Result<Mat, ClassifyError> {
    if frame.typ() != core::CV_8UC1 {
        return Err(ClassifyError::Input(format!("HOG crop needs an 8-bit grey frame, got OpenCV type {}", frame.typ())));
    }
    if !(bbox.x.is_finite() && bbox.y.is_finite() && bbox.w.is_finite() && bbox.h.is_finite()) {
        return Err(ClassifyError::Input(format!("box {bbox:?} is not finite")));
    }
    let r = enlarge_to_aspect(bbox, window.aspect_w_over_h());
    let (fw, fh) = (frame.cols(), frame.rows());
    let (x0, y0) = (r.x.max(0), r.y.max(0));
    let (x1, y1) = ((r.x + r.width).min(fw), (r.y + r.height).min(fh));
    if x1 <= x0 || y1 <= y0 {
        return Err(ClassifyError::Input(format!("box {bbox:?} lies outside the {fw}x{fh} frame")));
    }
    let roi = Mat::roi(frame, core::Rect::new(x0, y0, x1 - x0, y1 - y0)).map_err(cv("crop roi"))?;
    let (top, left) = (y0 - r.y, x0 - r.x);
    let (bottom, right) = (r.y + r.height - y1, r.x + r.width - x1);
    if top | left | bottom | right == 0 {
        return resize_to(&roi, window);
    }
    let mut padded = Mat::default();
    core::copy_make_border(&roi, &mut padded, top, bottom, left, right, core::BORDER_REPLICATE, core::Scalar::all(0.0))
        .map_err(cv("crop padding"))?;
    resize_to(&padded, window)
}

/// Area interpolation when shrinking (no aliasing), bilinear when enlarging.
fn resize_to(src: &(impl MatTraitConst + core::ToInputArray), window: HogWindow) -> Result<Mat, ClassifyError> {
    let (ww, wh) = window.size();
    let interp = if src.cols() as usize >= ww { imgproc::INTER_AREA } else { imgproc::INTER_LINEAR };
    let mut out = Mat::default();
    imgproc::resize(src, &mut out, Size::new(ww as i32, wh as i32), 0.0, 0.0, interp).map_err(cv("crop resize"))?;
    Ok(out)
}

/// Grey copy of only the part of a colour `frame` that the crops of `bbox` for `windows` read
/// (the box enlarged to each window's aspect, plus one pixel, clipped to the frame) into `buf`;
/// returns `bbox` in `buf`'s pixels. Converting the whole 1024x768 frame for one crop cost ~1 ms.
///
/// [`crop_window_mat`] on (`buf`, the returned box) gives the same window as on the whole grey
/// frame and `bbox`: the region is offset by whole pixels, at least one pixel short of where
/// every enlarged box starts (so the rounding of its corner does not change), and it is cut
/// only at the frame's own edges, where both crops replicate the same border pixels.
pub fn gray_crop(frame: &BgrImage, bbox: Rect, windows: &[HogWindow], buf: &mut GrayImage) -> Result<Rect, ClassifyError> {
    if !(bbox.x.is_finite() && bbox.y.is_finite() && bbox.w.is_finite() && bbox.h.is_finite()) {
        return Err(ClassifyError::Input(format!("box {bbox:?} is not finite")));
    }
    let (mut x0, mut y0, mut x1, mut y1) = (i64::MAX, i64::MAX, i64::MIN, i64::MIN);
    for &w in windows {
        let r = enlarge_to_aspect(bbox, w.aspect_w_over_h());
        x0 = x0.min(r.x as i64 - 1);
        y0 = y0.min(r.y as i64 - 1);
        x1 = x1.max((r.x + r.width) as i64 + 1);
        y1 = y1.max((r.y + r.height) as i64 + 1);
    }
    let (fw, fh) = (frame.width as i64, frame.height as i64);
    let (x0, y0, x1, y1) = (x0.clamp(0, fw), y0.clamp(0, fh), x1.clamp(0, fw), y1.clamp(0, fh));
    if x1 <= x0 || y1 <= y0 {
        return Err(ClassifyError::Input(format!("box {bbox:?} lies outside the {fw}x{fh} frame")));
    }
    frame.to_gray_region_into(x0 as usize, y0 as usize, x1 as usize, y1 as usize, buf);
    Ok(Rect::new(bbox.x - x0 as f64, bbox.y - y0 as f64, bbox.w, bbox.h))
}

/// A borrowed OpenCV view of a [`GrayImage`] (no copy).
pub fn gray_mat(img: &GrayImage) -> Result<BoxedRef<'_, Mat>, ClassifyError> {
    if img.width == 0 || img.height == 0 || img.data.len() != img.width * img.height {
        return Err(ClassifyError::Input(format!("grey image {}x{} with {} bytes", img.width, img.height, img.data.len())));
    }
    Mat::new_rows_cols_with_data(img.height as i32, img.width as i32, &img.data).map_err(cv("wrapping a grey image"))
}

/// A [`GrayImage`] copy of an 8-bit single-channel `Mat`.
pub fn gray_from_mat(m: &Mat) -> Result<GrayImage, ClassifyError> {
    if m.typ() != core::CV_8UC1 {
        return Err(ClassifyError::Input(format!("expected an 8-bit grey Mat, got OpenCV type {}", m.typ())));
    }
    let cont;
    let m = if m.is_continuous() {
        m
    } else {
        cont = m.try_clone().map_err(cv("copying a Mat"))?;
        &cont
    };
    let data = m.data_bytes().map_err(cv("reading Mat bytes"))?.to_vec();
    Ok(GrayImage { width: m.cols() as usize, height: m.rows() as usize, data })
}

/// Which code computes the descriptor. Both give the same numbers (to float rounding); OpenCV's
/// is kept as the reference of the equality tests and the baseline of the benches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HogBackend {
    /// [`FastHog`]: separable cell sums, ~3.5-4x faster than OpenCV's (benches/ptz.rs).
    Ours,
    /// OpenCV's `HOGDescriptor::compute`.
    OpenCv,
}

enum Engine {
    Ours(Box<FastHog>),
    OpenCv { hog: HOGDescriptor, out: Vector<f32> },
}

/// The HOG of one window type, with reusable buffers (one per thread: not `Sync`).
pub struct HogExtractor {
    window: HogWindow,
    engine: Engine,
    /// Copy of a non-continuous window's bytes.
    bytes: Vec<u8>,
}

impl HogExtractor {
    /// Our descriptor ([`HogBackend::Ours`]).
    pub fn new(window: HogWindow) -> Result<Self, ClassifyError> {
        Self::with_backend(window, HogBackend::Ours)
    }

    pub fn with_backend(window: HogWindow, backend: HogBackend) -> Result<Self, ClassifyError> {
        let (w, h) = window.size();
        let (engine, len) = match backend {
            HogBackend::Ours => {
                let f = FastHog::new(w, h)?;
                let len = f.len();
                (Engine::Ours(Box::new(f)), len)
            }
            HogBackend::OpenCv => {
                let hog = opencv_hog(window)?;
                let len = hog.get_descriptor_size().map_err(cv("HOG descriptor size"))?;
                (Engine::OpenCv { hog, out: Vector::new() }, len)
            }
        };
        if len != window.feature_len() {
            return Err(ClassifyError::FeatureLength {
                path: format!("<{backend:?} HOG>").into(),
                what: format!("{window:?} descriptor"),
                expected: window.feature_len(),
                found: len,
            });
        }
        Ok(Self { window, engine, bytes: Vec::new() })
    }

    pub fn window(&self) -> HogWindow {
        self.window
    }

    pub fn backend(&self) -> HogBackend {
        match self.engine {
            Engine::Ours(_) => HogBackend::Ours,
            Engine::OpenCv { .. } => HogBackend::OpenCv,
        }
    }

    /// HOG of an image already of the window's size (8-bit grey). The border is reflected
    /// within `win` (for a `Mat` that is a view into a larger image OpenCV would read the
    /// pixels around the view instead; pass a whole `Mat` for equal results).
    pub fn compute_window(&mut self, win: &(impl MatTraitConst + core::ToInputArray)) -> Result<Vec<f32>, ClassifyError> {
        let (w, h) = self.window.size();
        if win.cols() as usize != w || win.rows() as usize != h {
            return Err(ClassifyError::Input(format!(
                "HOG window is {w}x{h}, image is {}x{}",
                win.cols(),
                win.rows()
            )));
        }
        if win.typ() != core::CV_8UC1 {
            return Err(ClassifyError::Input(format!("HOG needs an 8-bit grey window, got OpenCV type {}", win.typ())));
        }
        let v = match &mut self.engine {
            Engine::Ours(f) => {
                let bytes = if win.is_continuous() {
                    win.data_bytes().map_err(cv("reading the HOG window"))?
                } else {
                    self.bytes.clear();
                    for r in 0..h as i32 {
                        self.bytes.extend_from_slice(&win.at_row::<u8>(r).map_err(cv("reading the HOG window"))?[..w]);
                    }
                    &self.bytes
                };
                let mut v = vec![0.0f32; f.len()];
                f.compute(bytes, &mut v)?;
                v
            }
            Engine::OpenCv { hog, out } => {
                hog.compute(win, out, Size::default(), Size::default(), &Vector::new()).map_err(cv("computing HOG"))?;
                out.to_vec()
            }
        };
        self.checked_len(v)
    }

    fn checked_len(&self, v: Vec<f32>) -> Result<Vec<f32>, ClassifyError> {
        if v.len() != self.window.feature_len() {
            return Err(ClassifyError::Input(format!("HOG gave {} values, expected {}", v.len(), self.window.feature_len())));
        }
        Ok(v)
    }

    /// HOG of a window given as its row-major grey bytes (what [`WindowCropper::crop`] returns).
    pub fn compute_bytes(&mut self, bytes: &[u8]) -> Result<Vec<f32>, ClassifyError> {
        let (w, h) = self.window.size();
        if bytes.len() != w * h {
            return Err(ClassifyError::Input(format!("HOG window is {w}x{h}, got {} bytes", bytes.len())));
        }
        if let Engine::Ours(f) = &mut self.engine {
            let mut v = vec![0.0f32; f.len()];
            f.compute(bytes, &mut v)?;
            return self.checked_len(v);
        }
        let m = Mat::new_rows_cols_with_data(h as i32, w as i32, bytes).map_err(cv("wrapping the HOG window"))?;
        self.compute_window(&m)
    }

    /// The descriptor of `bbox` in a colour `frame` through the fused crop ([`WindowCropper`]):
    /// equal to [`gray_crop`] then [`HogExtractor::extract_mat`], without the grey copy,
    /// the padded copy and OpenCV's resize.
    pub fn extract_bgr(&mut self, crop: &mut WindowCropper, frame: &BgrImage, bbox: Rect) -> Result<Vec<f32>, ClassifyError> {
        let win = crop.crop(frame, bbox, self.window)?;
        self.compute_bytes(win)
    }

    /// Crop ([`crop_window_mat`]) then HOG: the descriptor of `bbox` in `frame`.
    pub fn extract_mat(&mut self, frame: &impl MatTraitConst, bbox: Rect) -> Result<Vec<f32>, ClassifyError> {
        let win = crop_window_mat(frame, bbox, self.window)?;
        self.compute_window(&win)
    }

    /// As [`HogExtractor::extract_mat`] on a [`GrayImage`] frame.
    pub fn extract(&mut self, frame: &GrayImage, bbox: Rect) -> Result<Vec<f32>, ClassifyError> {
        let m = gray_mat(frame)?;
        self.extract_mat(&m, bbox)
    }
}

/// OpenCV's descriptor for `window` with the paper's parameters.
fn opencv_hog(window: HogWindow) -> Result<HOGDescriptor, ClassifyError> {
    let (w, h) = window.size();
    HOGDescriptor::new(
        Size::new(w as i32, h as i32),
        Size::new(BLOCK, BLOCK),
        Size::new(STRIDE, STRIDE),
        Size::new(CELL, CELL),
        BINS,
        1,    // derivative aperture
        -1.0, // Gaussian block weighting: OpenCV default sigma
        HOGDescriptor_HistogramNormType::L2Hys,
        0.2,   // L2-Hys clip
        false, // gamma correction
        64,    // detection pyramid levels (unused here)
        false, // unsigned gradients, as Dalal & Triggs
    )
    .map_err(cv("creating the HOG descriptor"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn descriptor_lengths_are_the_papers() {
        assert_eq!(HogWindow::Square120.feature_len(), 1764);
        assert_eq!(HogWindow::Wide300x120.feature_len(), 4788);
        for w in [HogWindow::Square120, HogWindow::Wide300x120] {
            let mut h = HogExtractor::new(w).unwrap();
            let img = GrayImage { width: 400, height: 300, data: (0..120_000).map(|i| (i % 251) as u8).collect() };
            let f = h.extract(&img, Rect::new(100.0, 100.0, 60.0, 40.0)).unwrap();
            assert_eq!(f.len(), w.feature_len());
            assert!(f.iter().all(|v| v.is_finite() && *v >= 0.0));
        }
    }

    /// Test windows: noise, ramps at many angles (every pixel on one orientation, many on bin
    /// edges), a saturated checkerboard, flat, and a blurred drawn scene with noise.
    fn test_windows(w: usize, h: usize) -> Vec<(String, Mat)> {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut out = Vec::new();
        let mut from_fn = |name: String, f: &mut dyn FnMut(usize, usize) -> u8| {
            let mut g = GrayImage::new(w, h);
            for y in 0..h {
                for x in 0..w {
                    g.set(x, y, f(x, y));
                }
            }
            out.push((name, gray_mat(&g).unwrap().try_clone().unwrap()));
        };
        for seed in 0..3 {
            let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            from_fn(format!("noise{seed}"), &mut |_, _| r.gen());
        }
        for deg in [0.0f64, 10.0, 20.0, 30.0, 45.0, 90.0, 100.0, 135.0, 170.0, 200.0, 333.0] {
            let (c, s) = (deg.to_radians().cos(), deg.to_radians().sin());
            from_fn(format!("ramp{deg}"), &mut |x, y| ((x as f64 * c + y as f64 * s) * 1.7).rem_euclid(256.0) as u8);
        }
        from_fn("checker".into(), &mut |x, y| if (x / 7 + y / 5) % 2 == 0 { 0 } else { 255 });
        from_fn("flat".into(), &mut |_, _| 128);
        // A drawn scene: body, wheels, a pole, blurred, with sensor noise.
        let mut m = Mat::new_rows_cols_with_default(h as i32, w as i32, core::CV_8UC1, core::Scalar::all(90.0)).unwrap();
        let (wi, hi) = (w as i32, h as i32);
        imgproc::rectangle(&mut m, core::Rect::new(wi / 5, hi / 4, wi / 2, hi / 3), core::Scalar::all(200.0), -1, imgproc::LINE_8, 0).unwrap();
        for cx in [wi / 3, 2 * wi / 3] {
            imgproc::circle(&mut m, core::Point::new(cx, 3 * hi / 4), hi / 8, core::Scalar::all(20.0), -1, imgproc::LINE_AA, 0).unwrap();
        }
        imgproc::line(&mut m, core::Point::new(wi - 10, 0), core::Point::new(wi - 25, hi), core::Scalar::all(240.0), 3, imgproc::LINE_AA, 0).unwrap();
        let mut blurred = Mat::default();
        imgproc::gaussian_blur_def(&m, &mut blurred, Size::new(5, 5), 1.5).unwrap();
        for v in blurred.data_bytes_mut().unwrap() {
            *v = (*v as i32 + rng.gen_range(-6..=6)).clamp(0, 255) as u8;
        }
        out.push(("scene".into(), blurred));
        out
    }

    #[test]
    fn ours_equals_opencvs_descriptor_on_both_windows() {
        for window in [HogWindow::Square120, HogWindow::Wide300x120] {
            let (w, h) = window.size();
            let mut ours = HogExtractor::new(window).unwrap();
            let mut cvh = HogExtractor::with_backend(window, HogBackend::OpenCv).unwrap();
            assert_eq!((ours.backend(), cvh.backend()), (HogBackend::Ours, HogBackend::OpenCv));
            let mut worst = 0.0f32;
            for (name, img) in test_windows(w, h) {
                let (a, b) = (ours.compute_window(&img).unwrap(), cvh.compute_window(&img).unwrap());
                assert_eq!(a.len(), b.len());
                let (i, d) = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).enumerate().fold((0, 0.0f32), |m, (i, d)| if d > m.1 { (i, d) } else { m });
                // Float rounding only (the largest seen is ~8e-7).
                assert!(d <= 1e-5, "{window:?} {name}: element {i} ours {} OpenCV {} (|diff| {d})", a[i], b[i]);
                worst = worst.max(d);
                if name != "flat" {
                    assert!(b.iter().any(|&v| v > 0.01), "{window:?} {name}: a test image without gradient");
                }
            }
            println!("{window:?}: largest |ours - OpenCV| over the test windows {worst:e}");
        }
    }

    #[test]
    fn ours_equals_opencv_through_the_crop_at_borders() {
        let (w, h) = (400usize, 300usize);
        let mut img = GrayImage::new(w, h);
        for y in 0..h {
            for x in 0..w {
                img.set(x, y, (((x as f64 * 0.11).sin() + (y as f64 * 0.07).cos()) * 60.0 + 128.0 + ((x * 31 + y * 17) % 23) as f64) as u8);
            }
        }
        let boxes = [Rect::new(100.0, 100.0, 60.0, 40.0), Rect::new(-20.0, 250.0, 90.0, 80.0), Rect::new(380.5, 3.5, 11.0, 31.0)];
        for window in [HogWindow::Square120, HogWindow::Wide300x120] {
            let mut ours = HogExtractor::new(window).unwrap();
            let mut cvh = HogExtractor::with_backend(window, HogBackend::OpenCv).unwrap();
            for b in boxes {
                let (x, y) = (ours.extract(&img, b).unwrap(), cvh.extract(&img, b).unwrap());
                let d = x.iter().zip(&y).map(|(p, q)| (p - q).abs()).fold(0.0f32, f32::max);
                assert!(d <= 1e-3, "{window:?} {b:?}: max |diff| {d}");
            }
            // Outside the frame and non-finite: errors from both.
            for bad in [Rect::new(500.0, 10.0, 20.0, 20.0), Rect::new(10.0, f64::INFINITY, 20.0, 20.0), Rect::new(10.0, 10.0, f64::NAN, 20.0)] {
                assert!(ours.extract(&img, bad).is_err() && cvh.extract(&img, bad).is_err(), "{bad:?}");
            }
        }
    }

    #[test]
    fn a_window_view_gives_the_descriptor_of_its_copy() {
        // A non-continuous Mat (a view into a wider image) is read row by row.
        let (name, big) = test_windows(330, 150).pop().unwrap();
        let view = Mat::roi(&big, core::Rect::new(17, 11, 300, 120)).unwrap();
        assert!(!view.is_continuous());
        let copy = view.try_clone().unwrap();
        let mut ours = HogExtractor::new(HogWindow::Wide300x120).unwrap();
        assert_eq!(ours.compute_window(&view).unwrap(), ours.compute_window(&copy).unwrap(), "{name}");
        let colour = Mat::new_rows_cols_with_default(120, 300, core::CV_8UC3, core::Scalar::all(0.0)).unwrap();
        assert!(ours.compute_window(&colour).is_err());
    }

    #[test]
    fn enlarge_keeps_the_centre_and_reaches_the_aspect() {
        // A 20 wide x 50 high pedestrian box → 50x50; a 100x60 car box → 150x60.
        let r = enlarge_to_aspect(Rect::new(10.0, 10.0, 20.0, 50.0), 1.0);
        assert_eq!((r.x, r.y, r.width, r.height), (-5, 10, 50, 50));
        let r = enlarge_to_aspect(Rect::new(0.0, 0.0, 100.0, 60.0), 2.5);
        assert_eq!((r.x, r.y, r.width, r.height), (-25, 0, 150, 60));
        // Already wider than 2.5: height grows.
        let r = enlarge_to_aspect(Rect::new(0.0, 0.0, 300.0, 60.0), 2.5);
        assert_eq!((r.x, r.y, r.width, r.height), (0, -30, 300, 120));
    }

    #[test]
    fn grey_crop_gives_the_same_descriptors_as_the_whole_grey_frame() {
        let (w, h) = (200usize, 150usize);
        let mut img = BgrImage::new(w, h);
        for (i, v) in img.data.iter_mut().enumerate() {
            *v = ((i * 7919) % 253) as u8;
        }
        let full = img.to_gray();
        let fm = gray_mat(&full).unwrap();
        let mut buf = GrayImage::new(0, 0);
        let windows = [HogWindow::Square120, HogWindow::Wide300x120];
        let mut ex: Vec<HogExtractor> = windows.iter().map(|&w| HogExtractor::new(w).unwrap()).collect();
        // Inside, touching each border, half-pixel corners, wider than tall and taller than wide.
        let boxes = [
            Rect::new(50.0, 40.0, 30.0, 60.0),
            Rect::new(0.0, 10.0, 40.0, 30.0),
            Rect::new(170.0, 120.0, 30.0, 30.0),
            Rect::new(60.5, 0.5, 81.0, 20.0),
            Rect::new(-10.0, 100.0, 30.0, 70.0),
            Rect::new(12.5, 33.5, 7.0, 9.0),
        ];
        for b in boxes {
            let local = gray_crop(&img, b, &windows, &mut buf).unwrap();
            assert!(buf.width <= w && buf.height <= h);
            let cm = gray_mat(&buf).unwrap();
            for e in ex.iter_mut() {
                assert_eq!(e.extract_mat(&fm, b).unwrap(), e.extract_mat(&cm, local).unwrap(), "{b:?} {:?}", e.window());
            }
        }
        assert!(gray_crop(&img, Rect::new(500.0, 10.0, 20.0, 20.0), &windows, &mut buf).is_err());
        assert!(gray_crop(&img, Rect::new(f64::NAN, 10.0, 20.0, 20.0), &windows, &mut buf).is_err());
    }

    #[test]
    fn crop_replicates_the_border_and_resizes() {
        // Left half 0, right half 200; a box at the left edge pads with the edge column (0).
        let mut img = GrayImage::new(100, 60);
        for y in 0..60 {
            for x in 50..100 {
                img.set(x, y, 200);
            }
        }
        let m = gray_mat(&img).unwrap();
        let win = crop_window_mat(&m, Rect::new(0.0, 10.0, 20.0, 40.0), HogWindow::Square120).unwrap();
        let g = gray_from_mat(&win).unwrap();
        assert_eq!((g.width, g.height), (120, 120));
        assert!(g.data.iter().all(|&v| v == 0), "the whole 40x40 view is the dark half or its replica");
        // A box straddling the middle: left columns dark, right columns bright.
        let win = crop_window_mat(&m, Rect::new(40.0, 10.0, 20.0, 40.0), HogWindow::Square120).unwrap();
        let g = gray_from_mat(&win).unwrap();
        assert_eq!((g.get(2, 60), g.get(117, 60)), (0, 200));
        // Outside the frame, a colour frame, a non-finite box: errors, no panic.
        assert!(crop_window_mat(&m, Rect::new(500.0, 10.0, 20.0, 40.0), HogWindow::Square120).is_err());
        assert!(crop_window_mat(&m, Rect::new(f64::NAN, 10.0, 20.0, 40.0), HogWindow::Square120).is_err());
        let colour = Mat::new_rows_cols_with_default(10, 10, core::CV_8UC3, core::Scalar::all(0.0)).unwrap();
        assert!(crop_window_mat(&colour, Rect::new(0.0, 0.0, 5.0, 5.0), HogWindow::Square120).is_err());
        let mut h = HogExtractor::new(HogWindow::Wide300x120).unwrap();
        assert!(h.compute_window(&win).unwrap_err().to_string().contains("300x120"));
    }
}
