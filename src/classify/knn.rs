//! The omni kNN classifier (DESIGN §2): k = 5 nearest neighbours over z-scored shape features,
//! majority vote, ties broken by the nearest neighbour among the tied classes.
//!
//! Neighbour search: [`KnnModel::predict`] scans all samples (owned, no index to borrow; with 3
//! features it is the fastest for a few hundred samples: ~4x faster than the linfa-nn k-d tree
//! at 421 samples, equal at 2000, see `benches/classify.rs`); [`KnnModel::index`] builds the
//! linfa-nn k-d tree for large sets. Features are `[area, elongation, hw]`; area is optionally taken
//! as `ln(area)` before z-scoring ([`AreaScale`]): object area in a fisheye image changes by a
//! *factor* with distance from the camera, which `ln` turns into a shift, and the raw area's
//! long right tail would otherwise squash the small classes together after z-scoring.
//!
//! # Model file (JSON)
//! ```json
//! { "format": "hybridcam-knn", "version": 2, "k": 5, "hw_mode": "radial",
//!   "normalisation": { "area": "log", "mean": [m0, m1, m2, m3], "std": [s0, s1, s2, s3] },
//!   "samples": [ { "features": [area, elongation, hw, radius_px], "class": "car" }, ... ] }
//! ```
//! `samples` hold raw (un-normalised) features; `normalisation` maps them (and queries) to the
//! space the distances are measured in.

use super::features::HwMode;
use super::ClassifyError;
use crate::class::ObjectClass;
use linfa_nn::distance::L2Dist;
use linfa_nn::{KdTree, NearestNeighbour, NearestNeighbourIndex};
use ndarray::{Array2, ArrayView1};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The `format` tag of a kNN model file.
pub const KNN_FORMAT: &str = "hybridcam-knn";
/// The model-file version this build writes and reads.
pub const KNN_VERSION: u32 = 2;
/// Number of features per sample.
pub const KNN_FEATURES: usize = 4;

/// One labelled training sample: raw `[area, elongation, hw]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KnnSample {
    pub features: [f64; KNN_FEATURES],
    pub class: ObjectClass,
}

/// How the area feature enters the normalisation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AreaScale {
    /// Pixel count as is.
    Linear,
    /// `ln(max(area, 1))`.
    Log,
}

/// Per-feature z-score with training-set statistics (after the area transform).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Normalisation {
    pub area: AreaScale,
    pub mean: [f64; KNN_FEATURES],
    /// Population standard deviations; a feature constant in training gets 1 (it then only
    /// shifts, it cannot dominate).
    pub std: [f64; KNN_FEATURES],
}

impl Normalisation {
    /// Statistics of `samples` (must be non-empty and finite).
    pub fn fit(samples: &[KnnSample], area: AreaScale) -> Self {
        let n = samples.len().max(1) as f64;
        let mut mean = [0.0; KNN_FEATURES];
        let mut var = [0.0; KNN_FEATURES];
        let pre = |s: &KnnSample| Self::transform_area(area, s.features);
        for s in samples {
            for (m, v) in mean.iter_mut().zip(pre(s)) {
                *m += v / n;
            }
        }
        for s in samples {
            for ((q, v), m) in var.iter_mut().zip(pre(s)).zip(mean) {
                *q += (v - m).powi(2) / n;
            }
        }
        let std = var.map(|v| if v.sqrt() > 1e-12 { v.sqrt() } else { 1.0 });
        Self { area, mean, std }
    }

    fn transform_area(area: AreaScale, mut f: [f64; KNN_FEATURES]) -> [f64; KNN_FEATURES] {
        if area == AreaScale::Log {
            f[0] = f[0].max(1.0).ln();
        }
        f
    }

    /// Raw features → normalised features. Non-finite results become 0 (the training mean), so
    /// a bad input can only move a query to the centre of the data, never crash the search.
    pub fn apply(&self, f: [f64; KNN_FEATURES]) -> [f64; KNN_FEATURES] {
        let t = Self::transform_area(self.area, f);
        let mut out = [0.0; KNN_FEATURES];
        for i in 0..KNN_FEATURES {
            let z = (t[i] - self.mean[i]) / self.std[i];
            out[i] = if z.is_finite() { z } else { 0.0 };
        }
        out
    }
}

/// Training parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KnnParams {
    pub k: usize,
    pub hw_mode: HwMode,
    pub area: AreaScale,
}

impl Default for KnnParams {
    fn default() -> Self {
        Self { k: 5, hw_mode: HwMode::ImageAxes, area: AreaScale::Log }
    }
}

/// A trained kNN model: the training samples and their normalisation.
#[derive(Debug, Clone, PartialEq)]
pub struct KnnModel {
    k: usize,
    hw_mode: HwMode,
    norm: Normalisation,
    samples: Vec<KnnSample>,
    /// Normalised features, one row per sample (what linfa-nn searches).
    points: Array2<f64>,
    /// The same rows as plain arrays (what the scan reads: no ndarray iterator overhead).
    flat: Vec<[f64; KNN_FEATURES]>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct KnnFile {
    format: String,
    version: u32,
    k: usize,
    hw_mode: HwMode,
    normalisation: Normalisation,
    samples: Vec<FileSample>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSample {
    features: Vec<f64>,
    /// Kept as text so an unknown name gets an error naming the sample, not serde's.
    class: String,
}

impl KnnModel {
    /// Trains with `k`, `hw_mode` and log area (see the module doc for why log).
    pub fn train(samples: &[KnnSample], k: usize, hw_mode: HwMode) -> Result<Self, ClassifyError> {
        Self::train_with(samples, KnnParams { k, hw_mode, area: AreaScale::Log })
    }

    /// Trains with explicit parameters. Errors: empty set, k = 0, non-finite features.
    pub fn train_with(samples: &[KnnSample], p: KnnParams) -> Result<Self, ClassifyError> {
        if samples.is_empty() {
            return Err(ClassifyError::Training("the kNN training set is empty".into()));
        }
        if p.k == 0 {
            return Err(ClassifyError::Training("k must be at least 1".into()));
        }
        if let Some(i) = samples.iter().position(|s| s.features.iter().any(|v| !v.is_finite())) {
            return Err(ClassifyError::Training(format!("sample {i} has a non-finite feature")));
        }
        let norm = Normalisation::fit(samples, p.area);
        Ok(Self::assemble(p.k, p.hw_mode, norm, samples.to_vec()))
    }

    fn assemble(k: usize, hw_mode: HwMode, norm: Normalisation, samples: Vec<KnnSample>) -> Self {
        let flat: Vec<[f64; KNN_FEATURES]> = samples.iter().map(|s| norm.apply(s.features)).collect();
        let mut points = Array2::zeros((samples.len(), KNN_FEATURES));
        for (mut row, f) in points.rows_mut().into_iter().zip(&flat) {
            for (r, v) in row.iter_mut().zip(f) {
                *r = *v;
            }
        }
        Self { k, hw_mode, norm, samples, points, flat }
    }

    pub fn k(&self) -> usize {
        self.k
    }
    /// Which H/W the features must be computed with.
    pub fn hw_mode(&self) -> HwMode {
        self.hw_mode
    }
    pub fn normalisation(&self) -> &Normalisation {
        &self.norm
    }
    pub fn samples(&self) -> &[KnnSample] {
        &self.samples
    }

    /// Class and votes (indexed by [`ObjectClass::index`]) of raw features `[area, elong, hw]`.
    ///
    /// A brute-force scan over the (normalised) samples: no index to build or borrow, so the
    /// model can live in any struct. With 3 features and a few hundred samples this is as fast
    /// as the k-d tree of [`KnnModel::index`] (see `benches/classify.rs`); both give the same
    /// answer except when two samples are at exactly the same distance.
    pub fn predict(&self, features: [f64; KNN_FEATURES]) -> (ObjectClass, [u32; 4]) {
        let q = self.norm.apply(features);
        let nearest = self.scan(&q, self.k, None);
        self.vote(nearest.iter().map(|&(_, i)| i))
    }

    /// The `k` nearest samples to normalised `q` as (squared distance, index), nearest first,
    /// ties in distance by index; `skip` leaves one sample out (leave-one-out).
    fn scan(&self, q: &[f64; KNN_FEATURES], k: usize, skip: Option<usize>) -> Vec<(f64, usize)> {
        let mut best: Vec<(f64, usize)> = Vec::with_capacity(k + 1);
        for (i, p) in self.flat.iter().enumerate() {
            if Some(i) == skip {
                continue;
            }
            let d: f64 = p.iter().zip(q).map(|(a, b)| (a - b) * (a - b)).sum();
            if best.len() == k && best.last().is_some_and(|&(w, _)| d >= w) {
                continue;
            }
            let pos = best.partition_point(|&(w, _)| w <= d);
            best.insert(pos, (d, i));
            best.truncate(k);
        }
        best
    }

    /// A k-d tree (linfa-nn) over the samples for repeated queries; borrows the model.
    pub fn index(&self) -> Result<KnnIndex<'_>, ClassifyError> {
        let tree = KdTree
            .from_batch(&self.points, L2Dist)
            .map_err(|e| ClassifyError::Training(format!("building the k-d tree: {e}")))?;
        Ok(KnnIndex { model: self, tree })
    }

    /// Majority vote over neighbour indices given nearest first; a tie goes to the class of the
    /// nearest neighbour among the tied classes.
    fn vote(&self, nearest_first: impl Iterator<Item = usize> + Clone) -> (ObjectClass, [u32; 4]) {
        let mut votes = [0u32; 4];
        for i in nearest_first.clone() {
            votes[self.samples[i].class.index()] += 1;
        }
        let best = votes.iter().copied().max().unwrap_or(0);
        let class = nearest_first
            .map(|i| self.samples[i].class)
            .find(|c| votes[c.index()] == best)
            .unwrap_or_else(|| self.majority_class());
        (class, votes)
    }

    /// Fallback answer when a search fails: the most frequent training class (ties → table
    /// order).
    fn majority_class(&self) -> ObjectClass {
        let mut count = [0usize; 4];
        for s in &self.samples {
            count[s.class.index()] += 1;
        }
        let best = (0..4).max_by_key(|&i| (count[i], std::cmp::Reverse(i))).unwrap_or(0);
        ObjectClass::from_index(best).unwrap_or(ObjectClass::Car)
    }

    /// Writes the model file (pretty JSON).
    pub fn save(&self, path: &Path) -> Result<(), ClassifyError> {
        let file = KnnFile {
            format: KNN_FORMAT.into(),
            version: KNN_VERSION,
            k: self.k,
            hw_mode: self.hw_mode,
            normalisation: self.norm,
            samples: self
                .samples
                .iter()
                .map(|s| FileSample { features: s.features.to_vec(), class: s.class.name().into() })
                .collect(),
        };
        let text = serde_json::to_string_pretty(&file)
            .map_err(|source| ClassifyError::Json { path: path.to_path_buf(), source })?;
        std::fs::write(path, text).map_err(|e| ClassifyError::io(path, e))
    }

    /// Reads and validates a model file: format tag, version, k ≥ 1, non-empty sample set,
    /// 3 finite features per sample, known class names, finite mean and positive finite std.
    pub fn load(path: &Path) -> Result<Self, ClassifyError> {
        let text = std::fs::read_to_string(path).map_err(|e| ClassifyError::io(path, e))?;
        let file: KnnFile = serde_json::from_str(&text)
            .map_err(|source| ClassifyError::Json { path: path.to_path_buf(), source })?;
        if file.format != KNN_FORMAT {
            return Err(ClassifyError::Format { path: path.into(), found: file.format, expected: KNN_FORMAT });
        }
        if file.version != KNN_VERSION {
            return Err(ClassifyError::Version { path: path.into(), found: file.version, supported: KNN_VERSION });
        }
        if file.k == 0 {
            return Err(ClassifyError::invalid(path, "k is 0 (must be at least 1)"));
        }
        if file.samples.is_empty() {
            return Err(ClassifyError::invalid(path, "the sample set is empty"));
        }
        let n = &file.normalisation;
        if n.mean.iter().any(|v| !v.is_finite()) || n.std.iter().any(|v| !v.is_finite() || *v <= 0.0) {
            return Err(ClassifyError::invalid(
                path,
                "normalisation.mean must be finite and normalisation.std finite and > 0",
            ));
        }
        let mut samples = Vec::with_capacity(file.samples.len());
        for (i, s) in file.samples.iter().enumerate() {
            let features: [f64; KNN_FEATURES] =
                s.features.as_slice().try_into().map_err(|_| ClassifyError::FeatureLength {
                    path: path.into(),
                    what: format!("samples[{i}]"),
                    expected: KNN_FEATURES,
                    found: s.features.len(),
                })?;
            if features.iter().any(|v| !v.is_finite()) {
                return Err(ClassifyError::invalid(path, format!("samples[{i}] has a non-finite feature")));
            }
            let class = s
                .class
                .parse()
                .map_err(|e| ClassifyError::invalid(path, format!("samples[{i}]: {e}")))?;
            samples.push(KnnSample { features, class });
        }
        Ok(Self::assemble(file.k, file.hw_mode, file.normalisation, samples))
    }

    /// Leave-one-out accuracy on the training set: each sample is classified by the others
    /// with this model's k and normalisation (the normalisation itself is not refitted, a
    /// negligible optimism for hundreds of samples). 0 for a one-sample model.
    pub fn leave_one_out_accuracy(&self) -> f64 {
        if self.samples.len() < 2 {
            return 0.0;
        }
        let correct = (0..self.samples.len())
            .filter(|&i| {
                let nn = self.scan(&self.flat[i], self.k, Some(i));
                self.vote(nn.iter().map(|&(_, j)| j)).0 == self.samples[i].class
            })
            .count();
        correct as f64 / self.samples.len() as f64
    }
}

/// A k-d tree over a model's samples, built once and queried per blob.
pub struct KnnIndex<'a> {
    model: &'a KnnModel,
    tree: Box<dyn 'a + Send + Sync + NearestNeighbourIndex<f64>>,
}

impl KnnIndex<'_> {
    /// As [`KnnModel::predict`].
    pub fn predict(&self, features: [f64; KNN_FEATURES]) -> (ObjectClass, [u32; 4]) {
        let q = self.model.norm.apply(features);
        match self.tree.k_nearest(ArrayView1::from(&q[..]), self.model.k) {
            Ok(nn) => self.model.vote(nn.iter().map(|&(_, i)| i)),
            // Only on a dimension mismatch, which `apply` rules out: fall back to the scan.
            Err(_) => self.model.predict(features),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ObjectClass::*;

    fn s(a: f64, e: f64, h: f64, class: ObjectClass) -> KnnSample {
        KnnSample { features: [a, e, h, 0.0], class }
    }

    /// Linear area so hand-worked distances are plain.
    fn lin(samples: &[KnnSample], k: usize) -> KnnModel {
        KnnModel::train_with(samples, KnnParams { k, hw_mode: HwMode::ImageAxes, area: AreaScale::Linear })
            .unwrap()
    }

    #[test]
    fn majority_vote_of_five() {
        // On the area axis: cars at 0,1,2, vans at 3,4 and far ones. Query 1.6 → nearest 5 are
        // 2(car),1(car),3(van),0(car),4(van) → car 3, van 2.
        let set = [
            s(0.0, 0.0, 0.0, Car),
            s(1.0, 0.0, 0.0, Car),
            s(2.0, 0.0, 0.0, Car),
            s(3.0, 0.0, 0.0, Van),
            s(4.0, 0.0, 0.0, Van),
            s(10.0, 0.0, 0.0, Pedestrian),
        ];
        let m = lin(&set, 5);
        let q = m.norm.mean[0] * 0.0 + 1.6; // raw feature
        let (c, v) = m.predict([q, 0.0, 0.0, 0.0]);
        assert_eq!((c, v), (Car, [2, 3, 0, 0]));
        assert_eq!(m.index().unwrap().predict([q, 0.0, 0.0, 0.0]), (Car, [2, 3, 0, 0]));
    }

    #[test]
    fn tie_goes_to_the_nearest_neighbours_class() {
        // k = 4, two cars and two vans; the nearest is a van → van; then move the query.
        let set = [s(0.0, 0.0, 0.0, Car), s(1.0, 0.0, 0.0, Car), s(2.0, 0.0, 0.0, Van), s(3.0, 0.0, 0.0, Van)];
        let m = lin(&set, 4);
        assert_eq!(m.predict([2.2, 0.0, 0.0, 0.0]), (Van, [2, 2, 0, 0]));
        assert_eq!(m.predict([0.8, 0.0, 0.0, 0.0]), (Car, [2, 2, 0, 0]));
        // A three-way tie with k = 3: the single nearest wins.
        let set3 = [s(0.0, 0.0, 0.0, Car), s(5.0, 0.0, 0.0, Motorcycle), s(9.0, 0.0, 0.0, Pedestrian)];
        assert_eq!(lin(&set3, 3).predict([6.0, 0.0, 0.0, 0.0]).0, Motorcycle);
    }

    #[test]
    fn five_way_tie_cases_with_k5() {
        // 2 cars, 2 vans, 1 pedestrian among the 5 nearest; the single nearest is the
        // pedestrian, so the tie between car and van goes to the nearer of those two classes.
        let set = [
            s(0.0, 0.0, 0.0, Pedestrian),
            s(1.0, 0.0, 0.0, Van),
            s(-2.0, 0.0, 0.0, Car),
            s(3.0, 0.0, 0.0, Car),
            s(-4.0, 0.0, 0.0, Van),
            s(50.0, 0.0, 0.0, Motorcycle),
        ];
        let m = lin(&set, 5);
        let q = [0.1, 0.0, 0.0, 0.0]; // order: ped 0.1, van 0.9, car 2.1, car 2.9, van 4.1
        assert_eq!(m.predict(q), (Van, [2, 2, 0, 1]));
        assert_eq!(m.index().unwrap().predict(q), (Van, [2, 2, 0, 1]));
        // Move the query so the nearer car comes before the nearer van.
        let q = [-0.8, 0.0, 0.0, 0.0]; // ped 0.8, van 1.8, car 1.2, van 3.2, car 3.8
        assert_eq!(m.predict(q), (Car, [2, 2, 0, 1]));
        assert_eq!(m.index().unwrap().predict(q), (Car, [2, 2, 0, 1]));
        // No tie: 3 of 5 win even when the nearest is another class.
        let set = [
            s(0.0, 0.0, 0.0, Van),
            s(1.0, 0.0, 0.0, Car),
            s(1.1, 0.0, 0.0, Car),
            s(1.2, 0.0, 0.0, Car),
            s(1.3, 0.0, 0.0, Van),
        ];
        assert_eq!(lin(&set, 5).predict([0.0, 0.0, 0.0, 0.0]), (Car, [2, 3, 0, 0]));
    }

    #[test]
    fn kd_tree_and_scan_agree_on_random_data() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let set: Vec<_> = (0..300)
            .map(|i| {
                let c = ObjectClass::ALL[i % 4];
                let base = [2000.0, 900.0, 150.0, 80.0][i % 4];
                s(base * rng.gen_range(0.5..2.0), rng.gen_range(0.0..1.0), rng.gen_range(0.2..3.0), c)
            })
            .collect();
        let m = KnnModel::train(&set, 5, HwMode::Radial).unwrap();
        let ix = m.index().unwrap();
        for _ in 0..500 {
            let q = [rng.gen_range(40.0..4000.0), rng.gen_range(0.0..1.0), rng.gen_range(0.2..3.0), rng.gen_range(0.0..240.0)];
            assert_eq!(m.predict(q), ix.predict(q), "{q:?}");
        }
    }

    #[test]
    fn k_larger_than_the_set_uses_all_samples() {
        let set = [s(0.0, 0.0, 0.0, Car), s(1.0, 0.0, 0.0, Van), s(2.0, 0.0, 0.0, Van)];
        assert_eq!(lin(&set, 5).predict([0.0, 0.0, 0.0, 0.0]), (Van, [2, 1, 0, 0]));
    }

    #[test]
    fn normalisation_stops_area_dominating() {
        // Area in the thousands, elongation in [0, 1]: without z-scoring the area difference
        // (100) swamps the elongation difference (0.8) that actually separates the classes.
        let mut set = Vec::new();
        for i in 0..10 {
            let a = 1000.0 + 100.0 * (i % 2) as f64;
            set.push(s(a, 0.1, 1.0, Car));
            set.push(s(a + 50.0, 0.9, 1.0, Pedestrian));
        }
        let m = lin(&set, 5);
        let n = m.normalisation();
        assert!((n.mean[0] - 1075.0).abs() < 1e-9 && (n.mean[1] - 0.5).abs() < 1e-12);
        assert!((n.std[1] - 0.4).abs() < 1e-12, "{:?}", n.std);
        assert_eq!(n.std[2], 1.0, "a constant feature gets std 1");
        assert_eq!(m.predict([1100.0, 0.85, 1.0, 0.0]).0, Pedestrian);
        assert_eq!(m.predict([1050.0, 0.15, 1.0, 0.0]).0, Car);
        // Log area: mean of ln(area).
        let lg = KnnModel::train(&set, 5, HwMode::Radial).unwrap();
        let want = set.iter().map(|x| x.features[0].ln()).sum::<f64>() / set.len() as f64;
        assert!((lg.normalisation().mean[0] - want).abs() < 1e-12);
        // Non-finite queries do not panic.
        let _ = lg.predict([f64::NAN, f64::INFINITY, 0.0, 0.0]);
    }

    #[test]
    fn training_errors() {
        assert!(KnnModel::train(&[], 5, HwMode::Radial).is_err());
        assert!(KnnModel::train(&[s(1.0, 0.0, 0.0, Car)], 0, HwMode::Radial).is_err());
        assert!(KnnModel::train(&[s(f64::NAN, 0.0, 0.0, Car)], 5, HwMode::Radial).is_err());
    }

    #[test]
    fn save_load_round_trip_and_corrupt_files() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("knn.json");
        let set = [s(100.0, 0.2, 0.5, Car), s(400.0, 0.3, 0.7, Van), s(30.0, 0.7, 2.5, Pedestrian)];
        let m = KnnModel::train(&set, 5, HwMode::Radial).unwrap();
        m.save(&p).unwrap();
        let back = KnnModel::load(&p).unwrap();
        // serde_json's float parsing may be 1 ulp off; compare with a tolerance.
        assert_eq!((back.k, back.hw_mode, back.norm.area), (m.k, m.hw_mode, m.norm.area));
        let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-12 * x.abs().max(1.0));
        assert!(close(&back.norm.mean, &m.norm.mean) && close(&back.norm.std, &m.norm.std));
        assert!(back.samples.iter().zip(&m.samples).all(|(a, b)| a.class == b.class && close(&a.features, &b.features)));
        assert!(close(back.points.as_slice().unwrap(), m.points.as_slice().unwrap()));
        let text = std::fs::read_to_string(&p).unwrap();
        let err = |t: &str| {
            std::fs::write(&p, t).unwrap();
            KnnModel::load(&p).unwrap_err().to_string()
        };
        let e = err(&text[..text.len() / 2]);
        assert!(e.contains("knn.json") && e.contains("corrupt"), "{e}");
        let e = err(&text.replace("hybridcam-knn", "hybridcam-svm"));
        assert!(e.contains("format is \"hybridcam-svm\""), "{e}");
        let e = err(&text.replace("\"version\": 2", "\"version\": 7"));
        assert!(e.contains("version 7"), "{e}");
        let e = err(&text.replace("\"car\"", "\"truck\""));
        assert!(e.contains("samples[0]") && e.contains("truck"), "{e}");
        let e = err(&text.replacen("100.0,", "100.0, 1.0,", 1));
        assert!(e.contains("samples[0] has 5 features, expected 4"), "{e}");
        let e = err(&text.replacen("100.0", "NaN", 1));
        assert!(e.contains("knn.json"), "{e}"); // JSON has no NaN: a parse error naming the file
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        let mut empty = v.clone();
        empty["samples"] = serde_json::json!([]);
        assert!(err(&empty.to_string()).contains("empty"));
        let mut k0 = v.clone();
        k0["k"] = serde_json::json!(0);
        assert!(err(&k0.to_string()).contains("k is 0"));
        let mut std0 = v;
        std0["normalisation"]["std"] = serde_json::json!([1.0, 0.0, 1.0, 1.0]);
        assert!(err(&std0.to_string()).contains("std"));
        let missing = KnnModel::load(&dir.path().join("nope.json")).unwrap_err().to_string();
        assert!(missing.contains("nope.json"), "{missing}");
    }

    #[test]
    fn leave_one_out_on_separated_clusters_is_perfect() {
        let mut set = Vec::new();
        for i in 0..6 {
            let d = i as f64 * 0.01;
            set.push(s(100.0 + d, 0.1, 0.5, Car));
            set.push(s(30.0 + d, 0.7, 2.5, Pedestrian));
        }
        assert_eq!(KnnModel::train(&set, 5, HwMode::ImageAxes).unwrap().leave_one_out_accuracy(), 1.0);
    }
}
