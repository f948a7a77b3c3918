//! The omni training-sample file (CSV) written by `hybridcam dataset` and read by
//! `hybridcam train knn`; training, per-blob and per-object evaluation, and the measurement that
//! picks the H/W mode and the area scale.
//!
//! # Format
//! UTF-8 text, one header line then one sample (one blob of one object in one frame) per line,
//! comma-separated, no quoting:
//! ```text
//! class,seed,object_id,frame,theta_deg,area,elongation,hw_image,hw_radial,radius_px,bbox_x,bbox_y,bbox_w,bbox_h
//! car,42,17,311,-12.5,812,0.41,0.52,0.47,181.2,201,133,38,22
//! ```
//! - `class`: van, car, motorcycle or pedestrian (the true class).
//! - `seed`: the scenario seed the sample came from (lets a split keep runs apart).
//! - `object_id`: ground-truth object id (simulator) or track id; unique within a seed.
//! - `frame`: omni frame index (from 0); orders an object's samples for the vote.
//! - `theta_deg`: the track's θ (DESIGN §2) in that frame.
//! - `area`, `elongation`, `hw_image`, `hw_radial`, `radius_px`: the features
//!   ([`crate::classify::features`]) — both H/W variants, so either [`HwMode`] can be trained
//!   and compared from one file.
//! - `bbox_*`: the blob's upright bounding rectangle in omni pixels (pixel-edge coordinates).
//!
//! Columns are found by header name (any order); every column above must be present and no
//! other is allowed (a misspelt column is an error, not a silently missing feature). Numbers are
//! finite; ids and frames unsigned integers. Blank lines are skipped. [`write_omni_csv`] writes
//! the order above with Rust's shortest round-trip float text, so a file reads back bit-exact.

use super::features::HwMode;
use super::knn::{AreaScale, KnnModel, KnnParams, KnnSample};
use super::ClassifyError;
use crate::class::ObjectClass;
use crate::geom::Rect;
use crate::omni::region::VoteTally;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The column names in the order [`write_omni_csv`] writes them.
pub const OMNI_CSV_COLUMNS: [&str; 14] = [
    "class",
    "seed",
    "object_id",
    "frame",
    "theta_deg",
    "area",
    "elongation",
    "hw_image",
    "hw_radial",
    "radius_px",
    "bbox_x",
    "bbox_y",
    "bbox_w",
    "bbox_h",
];

/// One blob of one object seen in one omni frame, with its true class.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OmniSample {
    pub class: ObjectClass,
    pub seed: u64,
    pub object_id: u64,
    pub frame: u64,
    pub theta_deg: f64,
    pub area: f64,
    pub elongation: f64,
    pub hw_image: f64,
    pub hw_radial: f64,
    /// Distance of the blob centroid from the fisheye centre, px.
    pub radius_px: f64,
    pub bbox: Rect,
}

impl OmniSample {
    /// The kNN feature vector with the H/W of `mode`.
    pub fn features(&self, mode: HwMode) -> [f64; 4] {
        let hw = match mode {
            HwMode::ImageAxes => self.hw_image,
            HwMode::Radial => self.hw_radial,
        };
        [self.area, self.elongation, hw, self.radius_px]
    }

    /// As a kNN training sample.
    pub fn to_knn(&self, mode: HwMode) -> KnnSample {
        KnnSample { features: self.features(mode), class: self.class }
    }

    /// The object this sample belongs to: (seed, object id).
    pub fn object_key(&self) -> (u64, u64) {
        (self.seed, self.object_id)
    }
}

/// The header line.
pub fn omni_csv_header() -> String {
    OMNI_CSV_COLUMNS.join(",")
}

/// Writes `samples` as CSV (header first).
pub fn write_omni_csv(path: &Path, samples: &[OmniSample]) -> Result<(), ClassifyError> {
    let mut out = String::with_capacity(96 * (samples.len() + 1));
    out.push_str(&omni_csv_header());
    out.push('\n');
    for s in samples {
        // `{}` on f64 prints the shortest text that parses back to the same value.
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            s.class,
            s.seed,
            s.object_id,
            s.frame,
            s.theta_deg,
            s.area,
            s.elongation,
            s.hw_image,
            s.hw_radial,
            s.radius_px,
            s.bbox.x,
            s.bbox.y,
            s.bbox.w,
            s.bbox.h
        );
    }
    std::fs::write(path, out).map_err(|e| ClassifyError::io(path, e))
}

/// Reads a CSV in the format above; errors name the file, line and column.
pub fn read_omni_csv(path: &Path) -> Result<Vec<OmniSample>, ClassifyError> {
    let text = std::fs::read_to_string(path).map_err(|e| ClassifyError::io(path, e))?;
    parse_omni_csv(path, &text)
}

/// Parses CSV text; `path` is only used in error messages.
pub fn parse_omni_csv(path: &Path, text: &str) -> Result<Vec<OmniSample>, ClassifyError> {
    let err = |line: usize, column: &str, problem: String| ClassifyError::Csv {
        path: path.to_path_buf(),
        line,
        column: column.to_string(),
        problem,
    };
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim_end_matches('\r')));
    let Some((_, header)) = lines.next() else {
        return Err(err(1, "header", "the file is empty".into()));
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    if let Some(extra) = names.iter().find(|n| !OMNI_CSV_COLUMNS.contains(n)) {
        return Err(err(1, extra, format!("unknown column (expected {})", omni_csv_header())));
    }
    // col[i] = position in the line of OMNI_CSV_COLUMNS[i].
    let mut col = [0usize; OMNI_CSV_COLUMNS.len()];
    for (c, name) in col.iter_mut().zip(OMNI_CSV_COLUMNS) {
        let found: Vec<usize> = names.iter().enumerate().filter(|(_, n)| **n == name).map(|(i, _)| i).collect();
        *c = match found[..] {
            [i] => i,
            [] => return Err(err(1, name, "missing column".into())),
            _ => return Err(err(1, name, "column appears more than once".into())),
        };
    }
    let mut out = Vec::new();
    for (n, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != names.len() {
            return Err(err(n, "*", format!("{} fields, expected {}", fields.len(), names.len())));
        }
        let field = |i: usize| fields[col[i]];
        let num = |i: usize| -> Result<f64, ClassifyError> {
            match field(i).parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                Ok(_) => Err(err(n, OMNI_CSV_COLUMNS[i], format!("{:?} is not finite", field(i)))),
                Err(e) => Err(err(n, OMNI_CSV_COLUMNS[i], format!("{:?}: {e}", field(i)))),
            }
        };
        let int = |i: usize| -> Result<u64, ClassifyError> {
            field(i).parse::<u64>().map_err(|e| err(n, OMNI_CSV_COLUMNS[i], format!("{:?}: {e}", field(i))))
        };
        out.push(OmniSample {
            class: field(0).parse().map_err(|e| err(n, "class", format!("{e}")))?,
            seed: int(1)?,
            object_id: int(2)?,
            frame: int(3)?,
            theta_deg: num(4)?,
            area: num(5)?,
            elongation: num(6)?,
            hw_image: num(7)?,
            hw_radial: num(8)?,
            radius_px: num(9)?,
            bbox: Rect::new(num(10)?, num(11)?, num(12)?, num(13)?),
        });
    }
    Ok(out)
}

/// All `*.csv` files directly in `dir`, sorted by name (so a directory always reads the same).
pub fn omni_csv_files(dir: &Path) -> Result<Vec<PathBuf>, ClassifyError> {
    let entries = std::fs::read_dir(dir).map_err(|e| ClassifyError::io(dir, e))?;
    let mut files = Vec::new();
    for e in entries {
        let p = e.map_err(|e| ClassifyError::io(dir, e))?.path();
        if p.is_file() && p.extension().is_some_and(|x| x.eq_ignore_ascii_case("csv")) {
            files.push(p);
        }
    }
    files.sort();
    Ok(files)
}

/// Every sample of every `*.csv` in `dir`; an empty result is an error naming the directory.
pub fn read_omni_dir(dir: &Path) -> Result<Vec<OmniSample>, ClassifyError> {
    let mut all = Vec::new();
    for f in omni_csv_files(dir)? {
        all.extend(read_omni_csv(&f)?);
    }
    if all.is_empty() {
        return Err(ClassifyError::Training(format!("{}: no samples in its *.csv files", dir.display())));
    }
    Ok(all)
}

/// Splits by scenario seed: samples whose seed is in `test_seeds` go to the second set.
/// Splitting by seed (not by sample) keeps every frame of one object on one side.
pub fn split_by_seed(samples: &[OmniSample], test_seeds: &[u64]) -> (Vec<OmniSample>, Vec<OmniSample>) {
    samples.iter().partition(|s| !test_seeds.contains(&s.seed))
}

/// Samples (blobs) and distinct objects per class, in table order.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct ClassCounts {
    pub samples: [usize; 4],
    pub objects: [usize; 4],
}

/// Per-class counts of a sample set (an object is a distinct (seed, object_id, class)).
pub fn class_counts(samples: &[OmniSample]) -> ClassCounts {
    let mut c = ClassCounts::default();
    let mut seen = std::collections::HashSet::new();
    for s in samples {
        c.samples[s.class.index()] += 1;
        if seen.insert((s.seed, s.object_id, s.class)) {
            c.objects[s.class.index()] += 1;
        }
    }
    c
}

/// Trains a kNN model on `samples` with the H/W of `p.hw_mode`.
pub fn train_knn(samples: &[OmniSample], p: KnnParams) -> Result<KnnModel, ClassifyError> {
    let set: Vec<KnnSample> = samples.iter().map(|s| s.to_knn(p.hw_mode)).collect();
    KnnModel::train_with(&set, p)
}

/// Reads every `*.csv` in `dir` and trains a kNN with `k`, `hw_mode` and log area (the default
/// area scale; [`compare_hw_modes`] measures the alternatives).
pub fn train_knn_from_dir(dir: &Path, k: usize, hw_mode: HwMode) -> Result<KnnModel, ClassifyError> {
    let samples = read_omni_dir(dir)?;
    train_knn(&samples, KnnParams { k, hw_mode, ..KnnParams::default() })
}

/// A 4x4 confusion matrix `m[true][predicted]` in table order ([`ObjectClass::index`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Confusion(pub [[u32; 4]; 4]);

impl Confusion {
    pub fn add(&mut self, truth: ObjectClass, predicted: ObjectClass) {
        self.0[truth.index()][predicted.index()] += 1;
    }
    pub fn total(&self) -> u32 {
        self.0.iter().flatten().sum()
    }
    /// Fraction on the diagonal (0 for an empty matrix).
    pub fn accuracy(&self) -> f64 {
        let total = self.total();
        let diag: u32 = (0..4).map(|i| self.0[i][i]).sum();
        if total == 0 {
            0.0
        } else {
            f64::from(diag) / f64::from(total)
        }
    }
    /// Recall per true class (`None` for a class with no samples).
    pub fn per_class(&self) -> [Option<f64>; 4] {
        std::array::from_fn(|i| {
            let row: u32 = self.0[i].iter().sum();
            (row > 0).then(|| f64::from(self.0[i][i]) / f64::from(row))
        })
    }
}

/// A kNN model's results on a sample set.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct KnnEvaluation {
    /// Every blob on its own.
    pub per_blob: Confusion,
    /// Per object: its blobs' predictions voted in frame order as the omni loop votes
    /// ([`VoteTally`]: most votes, ties to the latest). This is the figure the paper reports.
    pub per_object: Confusion,
}

/// Confusion matrices of `model` on `samples` (the model's H/W mode picks the H/W column).
pub fn evaluate_knn(model: &KnnModel, samples: &[OmniSample]) -> KnnEvaluation {
    let mut per_blob = Confusion::default();
    let mut objects: BTreeMap<(u64, u64, ObjectClass), Vec<(u64, ObjectClass)>> = BTreeMap::new();
    for s in samples {
        let (pred, _) = model.predict(s.features(model.hw_mode()));
        per_blob.add(s.class, pred);
        objects.entry((s.seed, s.object_id, s.class)).or_default().push((s.frame, pred));
    }
    let mut per_object = Confusion::default();
    for ((_, _, truth), mut preds) in objects {
        preds.sort_by_key(|&(frame, _)| frame);
        let mut tally = VoteTally::default();
        for (_, p) in preds {
            tally.add(p);
        }
        if let Some(w) = tally.winner() {
            per_object.add(truth, w);
        }
    }
    KnnEvaluation { per_blob, per_object }
}

/// One (H/W mode, area scale) variant measured by [`compare_hw_modes`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VariantResult {
    pub hw_mode: HwMode,
    pub area: AreaScale,
    /// Leave-one-out accuracy on the training set.
    pub train_loo: f64,
    pub test_blob_accuracy: f64,
    pub test_object_accuracy: f64,
    pub test: KnnEvaluation,
}

/// Which H/W (and area scale) classify the test set better.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HwModeReport {
    pub k: usize,
    pub train_counts: ClassCounts,
    pub test_counts: ClassCounts,
    /// All four variants (image/radial × linear/log area).
    pub variants: Vec<VariantResult>,
    /// The better H/W mode: higher per-object test accuracy, then per-blob, then training
    /// leave-one-out; a full tie keeps the paper's image axes.
    pub best_hw_mode: HwMode,
    /// The better area scale for `best_hw_mode`, by the same order (full tie → log).
    pub best_area: AreaScale,
}

/// Trains on `train` and tests on `test` with each H/W mode and area scale (k = 5) and says which
/// is better. `train` and `test` should come from different seeds ([`split_by_seed`]).
pub fn compare_hw_modes(train: &[OmniSample], test: &[OmniSample]) -> Result<HwModeReport, ClassifyError> {
    const K: usize = 5;
    if test.is_empty() {
        return Err(ClassifyError::Training("the test set is empty".into()));
    }
    let mut variants = Vec::new();
    for hw_mode in [HwMode::ImageAxes, HwMode::Radial] {
        for area in [AreaScale::Log, AreaScale::Linear] {
            let model = train_knn(train, KnnParams { k: K, hw_mode, area })?;
            let ev = evaluate_knn(&model, test);
            variants.push(VariantResult {
                hw_mode,
                area,
                train_loo: model.leave_one_out_accuracy(),
                test_blob_accuracy: ev.per_blob.accuracy(),
                test_object_accuracy: ev.per_object.accuracy(),
                test: ev,
            });
        }
    }
    let score = |v: &VariantResult| (v.test_object_accuracy, v.test_blob_accuracy, v.train_loo);
    // `max_by` keeps the last of equal maxima, so iterate in reverse preference order.
    let better = |a: &&VariantResult, b: &&VariantResult| score(a).partial_cmp(&score(b)).unwrap_or(std::cmp::Ordering::Equal);
    let best_of = |mode: HwMode| {
        variants.iter().rev().filter(|v| v.hw_mode == mode).max_by(better).copied()
    };
    let (img, rad) = (best_of(HwMode::ImageAxes), best_of(HwMode::Radial));
    let best = match (img, rad) {
        (Some(i), Some(r)) if score(&r) > score(&i) => r,
        (Some(i), _) => i,
        (None, Some(r)) => r,
        (None, None) => return Err(ClassifyError::Training("no variant could be evaluated".into())),
    };
    Ok(HwModeReport {
        k: K,
        train_counts: class_counts(train),
        test_counts: class_counts(test),
        variants,
        best_hw_mode: best.hw_mode,
        best_area: best.area,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use ObjectClass::*;

    fn sample(class: ObjectClass, area: f64, hw: f64, id: u64) -> OmniSample {
        OmniSample {
            class,
            seed: 7,
            object_id: id,
            frame: id * 3,
            theta_deg: -12.5,
            area,
            radius_px: 150.0,
            elongation: 0.25,
            hw_image: hw,
            hw_radial: hw * 1.5,
            bbox: Rect::new(10.0, 20.5, 30.0, 12.0),
        }
    }

    #[test]
    fn csv_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("omni.csv");
        let set = vec![sample(Car, 812.0, 0.1 + 0.2, 1), sample(Pedestrian, 40.5, 2.75, 2)];
        write_omni_csv(&p, &set).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.starts_with(&omni_csv_header()));
        assert_eq!(read_omni_csv(&p).unwrap(), set, "floats round-trip exactly");
        // Columns in another order read the same.
        let mut rows: Vec<Vec<&str>> = text.lines().map(|l| l.split(',').collect()).collect();
        for r in &mut rows {
            r.reverse();
        }
        let shuffled: String = rows.iter().map(|r| r.join(",") + "\n").collect();
        assert_eq!(parse_omni_csv(&p, &shuffled).unwrap(), set);
        assert_eq!(read_omni_dir(dir.path()).unwrap(), set);
    }

    #[test]
    fn csv_errors_name_file_line_and_column() {
        let p = Path::new("omni.csv");
        let row = "car,1,5,10,0,1,0.1,0.5,0.5,100,0,0,4,4";
        let body = |rows: &str| format!("{}\n{rows}", omni_csv_header());
        let e = parse_omni_csv(p, &body(&format!("{row}\n\n{}\n", row.replacen(",1,0.1", ",x,0.1", 1)))).unwrap_err();
        assert_eq!(e.to_string().split(": ").take(2).collect::<Vec<_>>(), ["omni.csv:4", "column \"area\""]);
        let e = parse_omni_csv(p, &body(&row.replacen("car", "truck", 1))).unwrap_err().to_string();
        assert!(e.contains("omni.csv:2") && e.contains("\"class\"") && e.contains("truck"), "{e}");
        let e = parse_omni_csv(p, &body(&row.replacen(",5,", ",-5,", 1))).unwrap_err().to_string();
        assert!(e.contains("object_id"), "{e}");
        let e = parse_omni_csv(p, &body(&row.replacen("0.5,100,", "inf,100,", 1))).unwrap_err().to_string();
        assert!(e.contains("hw_radial") && e.contains("not finite"), "{e}");
        let e = parse_omni_csv(p, &body("car,1,0.1\n")).unwrap_err().to_string();
        assert!(e.contains("3 fields, expected 14"), "{e}");
        let e = parse_omni_csv(p, "class,area\n").unwrap_err().to_string();
        assert!(e.contains("omni.csv:1") && e.contains("\"seed\"") && e.contains("missing"), "{e}");
        let e = parse_omni_csv(p, &omni_csv_header().replace("hw_image", "hw_imag")).unwrap_err().to_string();
        assert!(e.contains("\"hw_imag\"") && e.contains("unknown column"), "{e}");
        let e = parse_omni_csv(p, &format!("{},seed\n", omni_csv_header())).unwrap_err().to_string();
        assert!(e.contains("more than once"), "{e}");
        assert!(parse_omni_csv(p, "").unwrap_err().to_string().contains("empty"));
        let dir = tempfile::tempdir().unwrap();
        let e = read_omni_dir(dir.path()).unwrap_err().to_string();
        assert!(e.contains("no samples"), "{e}");
    }

    #[test]
    fn split_and_counts() {
        let mut set = vec![sample(Car, 800.0, 0.5, 1), sample(Car, 810.0, 0.5, 1), sample(Van, 1500.0, 0.6, 2)];
        let mut other = sample(Pedestrian, 40.0, 2.0, 1);
        other.seed = 9;
        set.push(other);
        let (train, test) = split_by_seed(&set, &[9]);
        assert_eq!((train.len(), test.len()), (3, 1));
        assert!(test.iter().all(|s| s.seed == 9));
        let c = class_counts(&set);
        assert_eq!(c.samples, [1, 2, 0, 1]);
        assert_eq!(c.objects, [1, 1, 0, 1], "two frames of car 1 are one object");
    }

    fn cluster_set(seed: u64, n: u64) -> Vec<OmniSample> {
        (0..n)
            .flat_map(|i| {
                let d = i as f64;
                [
                    sample(Car, 800.0 + d, 0.5, i),
                    sample(Van, 1600.0 + 2.0 * d, 0.7, 100 + i),
                    sample(Motorcycle, 120.0 + d, 0.8, 200 + i),
                    sample(Pedestrian, 60.0 + d, 2.5, 300 + i),
                ]
            })
            .map(|mut s| {
                s.seed = seed;
                s
            })
            .collect()
    }

    #[test]
    fn evaluate_counts_true_rows_and_predicted_columns() {
        let train = cluster_set(1, 6);
        let model = train_knn(&train, KnnParams::default()).unwrap();
        // Object 9 ("van") has two car-like blobs and one van-like one: per blob 1/3 right, per
        // object a van classified as car.
        let mut test = vec![sample(Car, 805.0, 0.5, 5), sample(Pedestrian, 61.0, 2.4, 6)];
        for (f, area, hw) in [(1, 790.0, 0.5), (2, 1610.0, 0.7), (3, 801.0, 0.5)] {
            let mut s = sample(Van, area, hw, 9);
            s.frame = f;
            test.push(s);
        }
        let ev = evaluate_knn(&model, &test);
        let m = ev.per_blob.0;
        assert_eq!(m[Car.index()][Car.index()], 1);
        assert_eq!(m[Van.index()][Car.index()], 2);
        assert_eq!(m[Van.index()][Van.index()], 1);
        assert_eq!(m[Pedestrian.index()][Pedestrian.index()], 1);
        assert_eq!(ev.per_blob.total(), 5);
        assert!((ev.per_blob.accuracy() - 3.0 / 5.0).abs() < 1e-12);
        assert_eq!(ev.per_object.total(), 3);
        assert_eq!(ev.per_object.0[Van.index()][Car.index()], 1);
        assert!((ev.per_object.accuracy() - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(ev.per_object.per_class(), [Some(0.0), Some(1.0), None, Some(1.0)]);
    }

    #[test]
    fn compare_picks_the_mode_that_separates_the_classes() {
        // Motorcycles and pedestrians differ only in the radial H/W (image H/W equal): radial
        // must win, and all four variants are reported.
        let make = |seed: u64| -> Vec<OmniSample> {
            (0..8u64)
                .flat_map(|i| {
                    let d = i as f64 + 0.25 * seed as f64;
                    let mut m = sample(Motorcycle, 100.0 + d, 1.0, i);
                    m.hw_radial = 0.6 + 0.01 * d;
                    let mut p = sample(Pedestrian, 100.0 + d, 1.0, 50 + i);
                    p.hw_radial = 2.0 + 0.01 * d;
                    [m, p]
                })
                .map(|mut s| {
                    s.seed = seed;
                    s
                })
                .collect()
        };
        let r = compare_hw_modes(&make(1), &make(2)).unwrap();
        assert_eq!(r.variants.len(), 4);
        assert_eq!(r.best_hw_mode, HwMode::Radial);
        let radial = r.variants.iter().find(|v| v.hw_mode == HwMode::Radial).unwrap();
        assert_eq!(radial.test_object_accuracy, 1.0);
        assert!(r.variants.iter().filter(|v| v.hw_mode == HwMode::ImageAxes).all(|v| v.test_blob_accuracy < 0.9));
        assert_eq!(r.test_counts.objects, [0, 0, 8, 8]);
        // Equal data for both modes → the paper's image axes and log area.
        let same = cluster_set(1, 6);
        let mut same_test = cluster_set(2, 3);
        for s in same_test.iter_mut() {
            s.hw_radial = s.hw_image;
        }
        let mut same_train = same.clone();
        for s in same_train.iter_mut() {
            s.hw_radial = s.hw_image;
        }
        let r = compare_hw_modes(&same_train, &same_test).unwrap();
        assert_eq!((r.best_hw_mode, r.best_area), (HwMode::ImageAxes, AreaScale::Log));
        assert!(compare_hw_modes(&same_train, &[]).is_err());
    }
}
