//! Linear SVMs for the PTZ side (DESIGN §3): pedestrian-vs-motorcycle on 1764 HOG features,
//! car-vs-van on 4788, and the PTZ-only H/W decider (a 1-D SVM, i.e. a learned threshold), with
//! their JSON model files, 12x box augmentation and a bundle that answers PTZ-only and hybrid.
//!
//! # Why our own trainer
//! linfa-svm solves the kernel dual with the full n x n kernel matrix in memory (O(n²): 8 GB of
//! f64 for 30 000 augmented crops) and its `shrinking(true)` panics. A linear SVM needs neither:
//! dual coordinate descent (Hsieh, Chang, Lin, Keerthi, Sathiyamoorthi, "A Dual Coordinate
//! Descent Method for Large-scale Linear SVM", ICML 2008 — liblinear's default solver) keeps
//! only w (d values) and α (n values) and touches one sample per step, O(n·d) per epoch.
//! The bias is learned as the weight of a constant feature 1 (as liblinear with `-B 1`).
//!
//! # Model file (JSON)
//! ```json
//! { "format": "hybridcam-svm", "version": 1, "model": "car_van", "feature_len": 4788,
//!   "negative": "car", "positive": "van", "weights": [...], "bias": -0.12,
//!   "training": { "c": 0.1, "loss": "squared_hinge", ... } }
//! ```
//! `model` is `pedestrian_motorcycle`, `car_van` or `hw_decider` (negative
//! `pedestrian_motorcycle`, positive `car_van`, one feature: H/W). A decision value > 0 means
//! the positive label.

use super::hog::{HogBackend, HogExtractor, HogWindow};
use super::crop_fast::WindowCropper;
use super::ClassifyError;
use crate::class::ObjectClass;
use crate::geom::Rect;
use crate::image::BgrImage;
use opencv::core::Mat;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The `format` tag of an SVM model file.
pub const SVM_FORMAT: &str = "hybridcam-svm";
/// The model-file version this build writes and reads.
pub const SVM_VERSION: u32 = 1;

/// The loss of the primal problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Loss {
    /// max(0, 1 − y·f(x)) — the classic SVM (box-constrained dual, α ≤ C).
    Hinge,
    /// max(0, 1 − y·f(x))² — liblinear's default; smoother, converges in fewer epochs.
    SquaredHinge,
}

/// Training parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SvmParams {
    /// Misclassification cost C (larger = less regularisation).
    pub c: f64,
    pub loss: Loss,
    /// Stop when max − min of the projected gradient over an epoch is below this (liblinear's
    /// dual stopping rule; 0.1 is its default).
    pub tolerance: f64,
    pub max_epochs: usize,
    /// Scale C per class by n / (2 · n_class) so an unbalanced set does not bias the threshold.
    pub balanced: bool,
    /// Seed of the per-epoch sample order (training is deterministic for a seed).
    pub seed: u64,
}

impl Default for SvmParams {
    /// For HOG rows (thousands of dimensions, many samples): C = 0.1, squared hinge, balanced.
    fn default() -> Self {
        Self { c: 0.1, loss: Loss::SquaredHinge, tolerance: 0.1, max_epochs: 1000, balanced: true, seed: 0 }
    }
}

impl SvmParams {
    /// For the 1-D H/W decider: one feature needs little regularisation, so C = 10 (a weak C
    /// would shrink the weight and let the bias, regularised too, slide the threshold).
    pub fn decider() -> Self {
        Self { c: 10.0, tolerance: 0.01, ..Self::default() }
    }
}

/// What a training run did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrainReport {
    pub params: SvmParams,
    pub negatives: usize,
    pub positives: usize,
    pub epochs: usize,
    /// False when `max_epochs` ran out before the tolerance was met.
    pub converged: bool,
    /// Samples with α > 0.
    pub support_vectors: usize,
    /// Accuracy on the training set itself.
    pub train_accuracy: f64,
}

/// A linear decision function f(x) = w·x + b.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearSvm {
    w: Vec<f64>,
    bias: f64,
}

impl LinearSvm {
    /// Trains on rows `x` (all the same length, finite) with labels `y` (true = positive) by
    /// dual coordinate descent. Errors: empty set, one class only, mixed lengths, non-finite
    /// features, C ≤ 0.
    pub fn train<S: AsRef<[f32]>>(x: &[S], y: &[bool], p: &SvmParams) -> Result<(Self, TrainReport), ClassifyError> {
        let bad = |m: String| Err(ClassifyError::Training(m));
        if x.len() != y.len() {
            return bad(format!("{} feature rows but {} labels", x.len(), y.len()));
        }
        if !p.c.is_finite() || p.c <= 0.0 || p.tolerance.is_nan() || p.tolerance <= 0.0 {
            return bad(format!("C must be finite and > 0 and the tolerance > 0 (C = {}, tolerance = {})", p.c, p.tolerance));
        }
        let Some(d) = x.first().map(|r| r.as_ref().len()) else { return bad("the SVM training set is empty".into()) };
        for (i, r) in x.iter().enumerate() {
            let r = r.as_ref();
            if r.len() != d {
                return bad(format!("sample {i} has {} features, sample 0 has {d}", r.len()));
            }
            if r.iter().any(|v| !v.is_finite()) {
                return bad(format!("sample {i} has a non-finite feature"));
            }
        }
        let positives = y.iter().filter(|&&b| b).count();
        let negatives = y.len() - positives;
        if positives == 0 || negatives == 0 {
            return bad(format!("both classes are needed ({positives} positive, {negatives} negative samples)"));
        }
        const B: f64 = 1.0; // the constant feature carrying the bias
        let n = x.len();
        let class_c = |pos: bool| {
            let nc = if pos { positives } else { negatives };
            if p.balanced { p.c * n as f64 / (2.0 * nc as f64) } else { p.c }
        };
        // (diagonal shift D_ii, upper bound U_i) of the dual, per Hsieh et al. table 1.
        let du = |pos: bool| match p.loss {
            Loss::Hinge => (0.0, class_c(pos)),
            Loss::SquaredHinge => (0.5 / class_c(pos), f64::INFINITY),
        };
        let qd: Vec<f64> = (0..n)
            .map(|i| x[i].as_ref().iter().map(|&v| f64::from(v) * f64::from(v)).sum::<f64>() + B * B + du(y[i]).0)
            .collect();
        let mut alpha = vec![0.0f64; n];
        let mut w = vec![0.0f64; d];
        let mut wb = 0.0f64;
        let mut order: Vec<usize> = (0..n).collect();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(p.seed);
        let (mut epochs, mut converged) = (0, false);
        while epochs < p.max_epochs {
            epochs += 1;
            order.shuffle(&mut rng);
            let (mut pg_max, mut pg_min) = (f64::NEG_INFINITY, f64::INFINITY);
            for &i in &order {
                let xi = x[i].as_ref();
                let yi = if y[i] { 1.0 } else { -1.0 };
                let (dii, ui) = du(y[i]);
                let g = yi * (dot(&w, xi) + wb * B) - 1.0 + dii * alpha[i];
                let pg = if alpha[i] == 0.0 {
                    g.min(0.0)
                } else if alpha[i] >= ui {
                    g.max(0.0)
                } else {
                    g
                };
                pg_max = pg_max.max(pg);
                pg_min = pg_min.min(pg);
                if pg.abs() > 1e-12 {
                    let old = alpha[i];
                    alpha[i] = (old - g / qd[i]).clamp(0.0, ui);
                    let step = (alpha[i] - old) * yi;
                    for (wj, &v) in w.iter_mut().zip(xi) {
                        *wj += step * f64::from(v);
                    }
                    wb += step * B;
                }
            }
            if pg_max - pg_min <= p.tolerance {
                converged = true;
                break;
            }
        }
        let svm = LinearSvm { w, bias: wb * B };
        let correct = x.iter().zip(y).filter(|(r, &yi)| (svm.decision_unchecked(r.as_ref()) > 0.0) == yi).count();
        let report = TrainReport {
            params: *p,
            negatives,
            positives,
            epochs,
            converged,
            support_vectors: alpha.iter().filter(|&&a| a > 0.0).count(),
            train_accuracy: correct as f64 / n as f64,
        };
        Ok((svm, report))
    }

    /// From explicit weights (e.g. a hand-set threshold); `bias` is b in w·x + b.
    pub fn from_weights(w: Vec<f64>, bias: f64) -> Self {
        Self { w, bias }
    }
    pub fn weights(&self) -> &[f64] {
        &self.w
    }
    pub fn bias(&self) -> f64 {
        self.bias
    }
    pub fn feature_len(&self) -> usize {
        self.w.len()
    }

    /// f(x) = w·x + b; an input of the wrong length is an error.
    pub fn decision(&self, x: &[f32]) -> Result<f64, ClassifyError> {
        if x.len() != self.w.len() {
            return Err(ClassifyError::Input(format!("SVM expects {} features, got {}", self.w.len(), x.len())));
        }
        Ok(self.decision_unchecked(x))
    }

    fn decision_unchecked(&self, x: &[f32]) -> f64 {
        dot(&self.w, x) + self.bias
    }
}

/// w·x with f64 accumulation in four lanes (lets the compiler vectorise).
fn dot(w: &[f64], x: &[f32]) -> f64 {
    let mut acc = [0.0f64; 4];
    let (wc, xc) = (w.chunks_exact(4), x.chunks_exact(4));
    let (wr, xr) = (wc.remainder(), xc.remainder());
    for (a, b) in wc.zip(xc) {
        for k in 0..4 {
            acc[k] += a[k] * f64::from(b[k]);
        }
    }
    let tail: f64 = wr.iter().zip(xr).map(|(a, &b)| a * f64::from(b)).sum();
    acc.iter().sum::<f64>() + tail
}

/// Which HOG+SVM classifies an object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PtzRoute {
    /// 120x120 window, pedestrian vs motorcycle.
    PedestrianMotorcycle,
    /// 300x120 window, car vs van.
    CarVan,
}

impl PtzRoute {
    /// The route a known class takes (the hybrid choice from the omni class).
    pub fn for_class(c: ObjectClass) -> Self {
        if c.is_vehicle_body() {
            PtzRoute::CarVan
        } else {
            PtzRoute::PedestrianMotorcycle
        }
    }
    pub fn window(self) -> HogWindow {
        match self {
            PtzRoute::PedestrianMotorcycle => HogWindow::Square120,
            PtzRoute::CarVan => HogWindow::Wide300x120,
        }
    }
    /// (negative, positive) class of the route's SVM.
    pub fn classes(self) -> (ObjectClass, ObjectClass) {
        match self {
            PtzRoute::PedestrianMotorcycle => (ObjectClass::Motorcycle, ObjectClass::Pedestrian),
            PtzRoute::CarVan => (ObjectClass::Car, ObjectClass::Van),
        }
    }
    /// Name in model files and file names.
    pub fn name(self) -> &'static str {
        match self {
            PtzRoute::PedestrianMotorcycle => "pedestrian_motorcycle",
            PtzRoute::CarVan => "car_van",
        }
    }
}

/// Training provenance stored in the model file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileTraining {
    c: f64,
    loss: Loss,
    balanced: bool,
    negatives: usize,
    positives: usize,
    epochs: usize,
    converged: bool,
    train_accuracy: f64,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SvmFile {
    format: String,
    version: u32,
    model: String,
    feature_len: usize,
    negative: String,
    positive: String,
    weights: Vec<f64>,
    bias: f64,
    #[serde(default)]
    training: Option<FileTraining>,
}

const DECIDER_MODEL: &str = "hw_decider";

fn save_svm(path: &Path, model: &str, labels: (&str, &str), svm: &LinearSvm, report: Option<&TrainReport>) -> Result<(), ClassifyError> {
    let file = SvmFile {
        format: SVM_FORMAT.into(),
        version: SVM_VERSION,
        model: model.into(),
        feature_len: svm.w.len(),
        negative: labels.0.into(),
        positive: labels.1.into(),
        weights: svm.w.clone(),
        bias: svm.bias,
        training: report.map(|r| FileTraining {
            c: r.params.c,
            loss: r.params.loss,
            balanced: r.params.balanced,
            negatives: r.negatives,
            positives: r.positives,
            epochs: r.epochs,
            converged: r.converged,
            train_accuracy: r.train_accuracy,
        }),
    };
    let text = serde_json::to_string(&file).map_err(|source| ClassifyError::Json { path: path.into(), source })?;
    std::fs::write(path, text).map_err(|e| ClassifyError::io(path, e))
}

/// Reads and validates a model file of kind `model` with `feature_len` weights and `labels`.
fn load_svm(path: &Path, model: &'static str, feature_len: usize, labels: (&str, &str)) -> Result<LinearSvm, ClassifyError> {
    let text = std::fs::read_to_string(path).map_err(|e| ClassifyError::io(path, e))?;
    let f: SvmFile = serde_json::from_str(&text).map_err(|source| ClassifyError::Json { path: path.into(), source })?;
    if f.format != SVM_FORMAT {
        return Err(ClassifyError::Format { path: path.into(), found: f.format, expected: SVM_FORMAT });
    }
    if f.version != SVM_VERSION {
        return Err(ClassifyError::Version { path: path.into(), found: f.version, supported: SVM_VERSION });
    }
    if f.model != model {
        return Err(ClassifyError::invalid(path, format!("model is {:?}, expected {model:?}", f.model)));
    }
    if f.feature_len != feature_len {
        let what = format!("the {model} model (feature_len)");
        return Err(ClassifyError::FeatureLength { path: path.into(), what, expected: feature_len, found: f.feature_len });
    }
    if f.weights.len() != feature_len {
        return Err(ClassifyError::FeatureLength { path: path.into(), what: "weights".into(), expected: feature_len, found: f.weights.len() });
    }
    if (f.negative.as_str(), f.positive.as_str()) != labels {
        return Err(ClassifyError::invalid(
            path,
            format!("labels are {:?}/{:?}, expected {:?}/{:?}", f.negative, f.positive, labels.0, labels.1),
        ));
    }
    if let Some(i) = f.weights.iter().position(|v| !v.is_finite()) {
        return Err(ClassifyError::invalid(path, format!("weights[{i}] is not finite")));
    }
    if !f.bias.is_finite() {
        return Err(ClassifyError::invalid(path, "bias is not finite"));
    }
    Ok(LinearSvm { w: f.weights, bias: f.bias })
}

/// A binary HOG+SVM for one route.
#[derive(Debug, Clone, PartialEq)]
pub struct HogSvm {
    route: PtzRoute,
    svm: LinearSvm,
    report: Option<TrainReport>,
}

impl HogSvm {
    /// Trains `route`'s SVM on HOG rows labelled with the route's two classes.
    pub fn train<S: AsRef<[f32]>>(route: PtzRoute, x: &[S], classes: &[ObjectClass], p: &SvmParams) -> Result<Self, ClassifyError> {
        let (neg, pos) = route.classes();
        if let Some((i, c)) = classes.iter().enumerate().find(|(_, c)| **c != neg && **c != pos) {
            return Err(ClassifyError::Training(format!("sample {i} is a {c}, the {} SVM takes {neg} and {pos}", route.name())));
        }
        let want = route.window().feature_len();
        if let Some(i) = x.iter().position(|r| r.as_ref().len() != want) {
            return Err(ClassifyError::Training(format!("sample {i} has {} features, the {} SVM takes {want}", x[i].as_ref().len(), route.name())));
        }
        let y: Vec<bool> = classes.iter().map(|&c| c == pos).collect();
        let (svm, report) = LinearSvm::train(x, &y, p)?;
        Ok(Self { route, svm, report: Some(report) })
    }

    pub fn route(&self) -> PtzRoute {
        self.route
    }
    pub fn svm(&self) -> &LinearSvm {
        &self.svm
    }
    /// The training run, if this model was trained in this process or its file recorded it.
    pub fn report(&self) -> Option<&TrainReport> {
        self.report.as_ref()
    }

    /// Class and decision value (> 0 = the route's positive class) of one HOG descriptor.
    pub fn predict(&self, hog: &[f32]) -> Result<(ObjectClass, f64), ClassifyError> {
        let d = self.svm.decision(hog)?;
        let (neg, pos) = self.route.classes();
        Ok((if d > 0.0 { pos } else { neg }, d))
    }

    pub fn save(&self, path: &Path) -> Result<(), ClassifyError> {
        let (n, p) = self.route.classes();
        save_svm(path, self.route.name(), (n.name(), p.name()), &self.svm, self.report.as_ref())
    }

    /// Loads a model that must be `route`'s (kind, labels, feature length checked).
    pub fn load(path: &Path, route: PtzRoute) -> Result<Self, ClassifyError> {
        let (n, p) = route.classes();
        let svm = load_svm(path, route.name(), route.window().feature_len(), (n.name(), p.name()))?;
        Ok(Self { route, svm, report: None })
    }
}

/// The PTZ-only classifier choice from the box's H/W (the paper's "SVM decider"): a 1-D linear
/// SVM, i.e. a threshold learned with a margin; low H/W → car/van.
///
/// The SVM's one feature is ln(H/W), not H/W: a ratio's log treats 0.5 and 2 alike, so the
/// many tall pedestrians (H/W ≈ 3) do not drag the threshold away from the car/van-vs-motorcycle
/// gap (H/W ≈ 0.5 vs 0.7) the way a raw-H/W soft margin does. Model files store weights for
/// ln(H/W).
#[derive(Debug, Clone, PartialEq)]
pub struct HwDecider {
    svm: LinearSvm,
}

impl HwDecider {
    /// Trains on (H/W, true route) pairs.
    pub fn train(samples: &[(f64, PtzRoute)], p: &SvmParams) -> Result<Self, ClassifyError> {
        if let Some(&(hw, _)) = samples.iter().find(|(hw, _)| !(*hw > 0.0 && hw.is_finite())) {
            return Err(ClassifyError::Training(format!("H/W {hw} is not a positive number")));
        }
        let x: Vec<[f32; 1]> = samples.iter().map(|&(hw, _)| [hw.ln() as f32]).collect();
        let y: Vec<bool> = samples.iter().map(|&(_, r)| r == PtzRoute::CarVan).collect();
        let (svm, _) = LinearSvm::train(&x, &y, p)?;
        if svm.w[0].is_nan() || svm.w[0] >= 0.0 {
            return Err(ClassifyError::Training(format!(
                "the H/W decider came out with weight {} (car/van should have the lower H/W)",
                svm.w[0]
            )));
        }
        Ok(Self { svm })
    }

    /// A fixed threshold (e.g. the paper's 0.65): H/W below it → car/van.
    pub fn with_threshold(t: f64) -> Self {
        Self { svm: LinearSvm::from_weights(vec![-1.0], t.max(f64::MIN_POSITIVE).ln()) }
    }

    /// The H/W where the decision flips.
    pub fn threshold(&self) -> f64 {
        (-self.svm.bias / self.svm.w[0]).exp()
    }

    /// The route for a box with height/width `hw` (a non-positive or NaN H/W, a degenerate
    /// box, counts as flat: car/van).
    pub fn route(&self, hw: f64) -> PtzRoute {
        let x = if hw > 0.0 { hw.ln() } else { f64::NEG_INFINITY };
        if x.is_nan() || self.svm.w[0] * x + self.svm.bias > 0.0 {
            PtzRoute::CarVan
        } else {
            PtzRoute::PedestrianMotorcycle
        }
    }

    pub fn save(&self, path: &Path) -> Result<(), ClassifyError> {
        save_svm(path, DECIDER_MODEL, ("pedestrian_motorcycle", "car_van"), &self.svm, None)
    }

    pub fn load(path: &Path) -> Result<Self, ClassifyError> {
        let svm = load_svm(path, DECIDER_MODEL, 1, ("pedestrian_motorcycle", "car_van"))?;
        if svm.w[0].is_nan() || svm.w[0] >= 0.0 {
            return Err(ClassifyError::invalid(path, "the decider weight must be negative (car/van = low H/W)"));
        }
        Ok(Self { svm })
    }
}

/// The 12 augmented boxes of one training box (the paper's shifted and zoomed boxes; it gives
/// no magnitudes, these are ours): shifted left, right, up and down by 5% and 10% of the box's
/// width (left/right) or height (up/down), and scaled about the centre by 0.90, 0.95, 1.05 and
/// 1.10. The original is not included: with it a set grows 13x.
pub fn augment_box(r: Rect) -> [Rect; 12] {
    let shift = |dx: f64, dy: f64| Rect::new(r.x + dx * r.w, r.y + dy * r.h, r.w, r.h);
    let zoom = |s: f64| {
        let c = r.center();
        Rect::new(c.x - s * r.w / 2.0, c.y - s * r.h / 2.0, s * r.w, s * r.h)
    };
    [
        shift(-0.05, 0.0),
        shift(-0.10, 0.0),
        shift(0.05, 0.0),
        shift(0.10, 0.0),
        shift(0.0, -0.05),
        shift(0.0, -0.10),
        shift(0.0, 0.05),
        shift(0.0, 0.10),
        zoom(0.90),
        zoom(0.95),
        zoom(1.05),
        zoom(1.10),
    ]
}

/// One HOG extractor per window and the fused cropper, reused across frames (one set per thread).
pub struct PtzExtractors {
    square: HogExtractor,
    wide: HogExtractor,
    crop: WindowCropper,
}

impl PtzExtractors {
    pub fn new() -> Result<Self, ClassifyError> {
        Self::with_backend(HogBackend::Ours)
    }
    /// With OpenCV's HOG ([`HogBackend::OpenCv`]) for the benches' baseline.
    pub fn with_backend(backend: HogBackend) -> Result<Self, ClassifyError> {
        Ok(Self {
            square: HogExtractor::with_backend(HogWindow::Square120, backend)?,
            wide: HogExtractor::with_backend(HogWindow::Wide300x120, backend)?,
            crop: WindowCropper::new(),
        })
    }
    /// The extractor of `route`'s window.
    pub fn for_route(&mut self, route: PtzRoute) -> &mut HogExtractor {
        match route {
            PtzRoute::PedestrianMotorcycle => &mut self.square,
            PtzRoute::CarVan => &mut self.wide,
        }
    }
    /// `route`'s descriptor of `bbox` straight from a colour frame ([`HogExtractor::extract_bgr`]).
    pub fn extract_bgr(&mut self, route: PtzRoute, frame: &BgrImage, bbox: Rect) -> Result<Vec<f32>, ClassifyError> {
        let hog = match route {
            PtzRoute::PedestrianMotorcycle => &mut self.square,
            PtzRoute::CarVan => &mut self.wide,
        };
        hog.extract_bgr(&mut self.crop, frame, bbox)
    }
}

/// Both answers for one PTZ view of one object (DESIGN §3: both are always computed).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PtzAnswer {
    /// H/W of the box the decider saw.
    pub hw: f64,
    pub ptz_only_route: PtzRoute,
    pub ptz_only: ObjectClass,
    /// With the omni class given: the SVM it picks and that SVM's answer.
    pub hybrid_route: Option<PtzRoute>,
    pub hybrid: Option<ObjectClass>,
}

/// The three PTZ models.
#[derive(Debug, Clone, PartialEq)]
pub struct PtzClassifier {
    pub decider: HwDecider,
    pub pedestrian_motorcycle: HogSvm,
    pub car_van: HogSvm,
}

/// File names inside a model directory.
pub const DECIDER_FILE: &str = "hw_decider.json";
pub const PED_MOTO_FILE: &str = "pedestrian_motorcycle_svm.json";
pub const CAR_VAN_FILE: &str = "car_van_svm.json";

impl PtzClassifier {
    pub fn svm(&self, route: PtzRoute) -> &HogSvm {
        match route {
            PtzRoute::PedestrianMotorcycle => &self.pedestrian_motorcycle,
            PtzRoute::CarVan => &self.car_van,
        }
    }

    /// Classifies the object in `bbox` of the grey `frame`: PTZ-only (decider on the box's H/W)
    /// and, when `omni` is given, hybrid (SVM chosen by the omni class). HOG is computed once per
    /// route used.
    pub fn classify(&self, ex: &mut PtzExtractors, frame: &Mat, bbox: Rect, omni: Option<ObjectClass>) -> Result<PtzAnswer, ClassifyError> {
        let hw = bbox.h / bbox.w.max(1e-9);
        let ptz_only_route = self.decider.route(hw);
        let hog = ex.for_route(ptz_only_route).extract_mat(frame, bbox)?;
        let (ptz_only, _) = self.svm(ptz_only_route).predict(&hog)?;
        let hybrid_route = omni.map(PtzRoute::for_class);
        let hybrid = match hybrid_route {
            None => None,
            Some(r) if r == ptz_only_route => Some(ptz_only),
            Some(r) => Some(self.svm(r).predict(&ex.for_route(r).extract_mat(frame, bbox)?)?.0),
        };
        Ok(PtzAnswer { hw, ptz_only_route, ptz_only, hybrid_route, hybrid })
    }

    /// Writes the three files into `dir` (created if missing).
    pub fn save_dir(&self, dir: &Path) -> Result<(), ClassifyError> {
        std::fs::create_dir_all(dir).map_err(|e| ClassifyError::io(dir, e))?;
        self.decider.save(&dir.join(DECIDER_FILE))?;
        self.pedestrian_motorcycle.save(&dir.join(PED_MOTO_FILE))?;
        self.car_van.save(&dir.join(CAR_VAN_FILE))
    }

    pub fn load_dir(dir: &Path) -> Result<Self, ClassifyError> {
        Ok(Self {
            decider: HwDecider::load(&dir.join(DECIDER_FILE))?,
            pedestrian_motorcycle: HogSvm::load(&dir.join(PED_MOTO_FILE), PtzRoute::PedestrianMotorcycle)?,
            car_van: HogSvm::load(&dir.join(CAR_VAN_FILE), PtzRoute::CarVan)?,
        })
    }
}

/// Collects labelled PTZ crops (HOG rows per route, H/W per box) and trains the three models.
#[derive(Default)]
pub struct PtzTrainingSet {
    ped_moto: (Vec<Vec<f32>>, Vec<ObjectClass>),
    car_van: (Vec<Vec<f32>>, Vec<ObjectClass>),
    hw: Vec<(f64, PtzRoute)>,
}

impl PtzTrainingSet {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds the object of class `class` in `bbox` of grey `frame`: its HOG (plus the 12
    /// [`augment_box`] variants if `augment`) to its route's set, its H/W to the decider's.
    /// Augmented boxes that fall outside the frame are skipped.
    pub fn add(&mut self, ex: &mut PtzExtractors, frame: &Mat, bbox: Rect, class: ObjectClass, augment: bool) -> Result<(), ClassifyError> {
        let route = PtzRoute::for_class(class);
        let set = match route {
            PtzRoute::PedestrianMotorcycle => &mut self.ped_moto,
            PtzRoute::CarVan => &mut self.car_van,
        };
        let hog = ex.for_route(route);
        set.0.push(hog.extract_mat(frame, bbox)?);
        set.1.push(class);
        if augment {
            for b in augment_box(bbox) {
                if let Ok(f) = hog.extract_mat(frame, b) {
                    set.0.push(f);
                    set.1.push(class);
                }
            }
        }
        self.hw.push((bbox.h / bbox.w.max(1e-9), route));
        Ok(())
    }

    /// HOG rows per route (pedestrian/motorcycle, car/van).
    pub fn len(&self) -> (usize, usize) {
        (self.ped_moto.0.len(), self.car_van.0.len())
    }
    pub fn is_empty(&self) -> bool {
        self.hw.is_empty()
    }

    /// Trains both HOG SVMs with `hog` and the decider with `decider` (see
    /// [`SvmParams::decider`]).
    pub fn train(&self, hog: &SvmParams, decider: &SvmParams) -> Result<PtzClassifier, ClassifyError> {
        let p = hog;
        Ok(PtzClassifier {
            decider: HwDecider::train(&self.hw, decider)?,
            pedestrian_motorcycle: HogSvm::train(PtzRoute::PedestrianMotorcycle, &self.ped_moto.0, &self.ped_moto.1, p)?,
            car_van: HogSvm::train(PtzRoute::CarVan, &self.car_van.0, &self.car_van.1, p)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    /// Two Gaussian clouds in `d` dimensions, separated along a random direction by `gap`.
    /// `dir_seed` fixes the direction, `noise_seed` the samples.
    fn clouds(n: usize, d: usize, gap: f32, dir_seed: u64, noise_seed: u64) -> (Vec<Vec<f32>>, Vec<bool>) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(dir_seed);
        let dir: Vec<f32> = (0..d).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(noise_seed);
        let norm = dir.iter().map(|v| v * v).sum::<f32>().sqrt();
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for i in 0..n {
            let pos = i % 2 == 0;
            let s = if pos { gap / 2.0 } else { -gap / 2.0 };
            x.push((0..d).map(|j| 0.3 + rng.gen_range(-0.1..0.1) + s * dir[j] / norm).collect());
            y.push(pos);
        }
        (x, y)
    }

    #[test]
    fn separable_data_is_learned_with_both_losses() {
        for loss in [Loss::SquaredHinge, Loss::Hinge] {
            let p = SvmParams { c: 1.0, loss, ..SvmParams::default() };
            let (x, y) = clouds(400, 50, 1.0, 1, 10);
            let (svm, rep) = LinearSvm::train(&x, &y, &p).unwrap();
            assert!(rep.converged, "{rep:?}");
            assert_eq!(rep.train_accuracy, 1.0, "{rep:?}");
            let (xt, yt) = clouds(400, 50, 1.0, 1, 11); // same direction, fresh noise
            let acc = xt.iter().zip(&yt).filter(|(r, &l)| (svm.decision(r).unwrap() > 0.0) == l).count();
            assert_eq!(acc, 400);
            assert!(rep.support_vectors < 400, "not every sample is a support vector");
        }
    }

    #[test]
    fn one_dimensional_decider_finds_the_gap() {
        // Car/van H/W in [0.3, 0.55], pedestrian/motorcycle in [0.75, 3]: threshold between.
        let mut s = Vec::new();
        for i in 0..50 {
            s.push((0.3 + 0.005 * i as f64, PtzRoute::CarVan));
            s.push((0.75 + 0.045 * i as f64, PtzRoute::PedestrianMotorcycle));
        }
        let d = HwDecider::train(&s, &SvmParams::decider()).unwrap();
        let t = d.threshold();
        assert!(t > 0.55 && t < 0.75, "threshold {t}");
        assert_eq!(d.route(0.4), PtzRoute::CarVan);
        assert_eq!(d.route(1.6), PtzRoute::PedestrianMotorcycle);
        let paper = HwDecider::with_threshold(0.65);
        assert!((paper.threshold() - 0.65).abs() < 1e-12);
        assert_eq!((paper.route(0.6), paper.route(0.7)), (PtzRoute::CarVan, PtzRoute::PedestrianMotorcycle));
        // Inverted labels cannot make a sensible decider.
        let inv: Vec<_> = s.iter().map(|&(hw, r)| (hw, if r == PtzRoute::CarVan { PtzRoute::PedestrianMotorcycle } else { PtzRoute::CarVan })).collect();
        assert!(HwDecider::train(&inv, &SvmParams::decider()).is_err());
        assert!(HwDecider::train(&[(0.0, PtzRoute::CarVan)], &SvmParams::decider()).is_err());
        assert_eq!(paper.route(0.0), PtzRoute::CarVan);
        assert_eq!(paper.route(f64::NAN), PtzRoute::CarVan);
    }

    #[test]
    fn training_errors() {
        let p = SvmParams::default();
        assert!(LinearSvm::train::<Vec<f32>>(&[], &[], &p).is_err());
        assert!(LinearSvm::train(&[vec![1.0f32], vec![2.0]], &[true, true], &p).unwrap_err().to_string().contains("both classes"));
        assert!(LinearSvm::train(&[vec![1.0f32], vec![2.0, 3.0]], &[true, false], &p).unwrap_err().to_string().contains("sample 1"));
        assert!(LinearSvm::train(&[vec![f32::NAN], vec![2.0]], &[true, false], &p).is_err());
        assert!(LinearSvm::train(&[vec![1.0f32], vec![2.0]], &[true, false], &SvmParams { c: 0.0, ..p }).is_err());
        let e = HogSvm::train(PtzRoute::CarVan, &[vec![0.0f32; 4788]], &[ObjectClass::Pedestrian], &p).unwrap_err();
        assert!(e.to_string().contains("pedestrian"), "{e}");
        let e = HogSvm::train(PtzRoute::CarVan, &[vec![0.0f32; 1764]], &[ObjectClass::Car], &p).unwrap_err();
        assert!(e.to_string().contains("4788"), "{e}");
        let svm = LinearSvm::from_weights(vec![1.0, 2.0], 0.0);
        assert!(svm.decision(&[1.0]).is_err());
    }

    #[test]
    fn augmentation_gives_twelve_distinct_boxes_near_the_original() {
        let r = Rect::new(100.0, 50.0, 40.0, 80.0);
        let a = augment_box(r);
        for (i, b) in a.iter().enumerate() {
            assert!(b.iou(&r) > 0.75 && b.iou(&r) < 1.0, "variant {i}: {b:?}");
            for c in &a[i + 1..] {
                assert_ne!(b, c);
            }
        }
        assert_eq!(a[1], Rect::new(96.0, 50.0, 40.0, 80.0));
        assert_eq!(a[11].center(), r.center());
    }

    fn car_van_model() -> HogSvm {
        let (x, y) = clouds(40, 4788, 1.0, 5, 6);
        let classes: Vec<_> = y.iter().map(|&p| if p { ObjectClass::Van } else { ObjectClass::Car }).collect();
        HogSvm::train(PtzRoute::CarVan, &x, &classes, &SvmParams::default()).unwrap()
    }

    #[test]
    fn model_files_round_trip_and_bad_files_name_the_file_and_problem() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("car_van_svm.json");
        let m = car_van_model();
        m.save(&p).unwrap();
        let back = HogSvm::load(&p, PtzRoute::CarVan).unwrap();
        // serde_json's default float parsing may be 1 ulp off: compare with a tolerance.
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-14 * a.abs().max(1e-3);
        assert_eq!(back.svm.feature_len(), 4788);
        assert!(back.svm.w.iter().zip(&m.svm.w).all(|(a, b)| close(*a, *b)) && close(back.svm.bias, m.svm.bias));
        let e = HogSvm::load(&p, PtzRoute::PedestrianMotorcycle).unwrap_err().to_string();
        assert!(e.contains("car_van_svm.json") && e.contains("expected \"pedestrian_motorcycle\""), "{e}");
        let text = std::fs::read_to_string(&p).unwrap();
        let err = |t: String| {
            std::fs::write(&p, t).unwrap();
            HogSvm::load(&p, PtzRoute::CarVan).unwrap_err().to_string()
        };
        let e = err(text[..text.len() / 2].to_string());
        assert!(e.contains("car_van_svm.json") && e.contains("corrupt"), "{e}");
        let e = err(text.replace("\"version\":1", "\"version\":2"));
        assert!(e.contains("version 2"), "{e}");
        let e = err(text.replace("hybridcam-svm", "hybridcam-knn"));
        assert!(e.contains("format is \"hybridcam-knn\""), "{e}");
        let e = err(text.replace("\"feature_len\":4788", "\"feature_len\":1764"));
        assert!(e.contains("has 1764 features, expected 4788"), "{e}");
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v["weights"].as_array_mut().unwrap().pop();
        let e = err(v.to_string());
        assert!(e.contains("weights has 4787 features, expected 4788"), "{e}");
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v["positive"] = "pedestrian".into();
        assert!(err(v.to_string()).contains("labels"));
        let e = HogSvm::load(&dir.path().join("missing.json"), PtzRoute::CarVan).unwrap_err().to_string();
        assert!(e.contains("missing.json"), "{e}");
        let dp = dir.path().join("hw_decider.json");
        HwDecider::with_threshold(0.65).save(&dp).unwrap();
        assert!((HwDecider::load(&dp).unwrap().threshold() - 0.65).abs() < 1e-12);
        let e = HogSvm::load(&dp, PtzRoute::CarVan).unwrap_err().to_string();
        assert!(e.contains("hw_decider.json") && e.contains("model is \"hw_decider\""), "{e}");
    }
}
