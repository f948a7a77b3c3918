//! The omni training-sample file (CSV) written by `hybridcam dataset` and read by
//! `hybridcam train knn`, and a confusion-matrix evaluation of a kNN model on it.
//!
//! # Format
//! UTF-8 text, one header line then one sample per line, comma-separated, no quoting:
//! ```text
//! class,area,elongation,hw_image,hw_radial,theta_deg,track_or_object_id,seed
//! car,812,0.41,0.52,0.47,-12.5,17,42
//! ```
//! `class` is a class name; `area` ... `theta_deg` are finite numbers; `track_or_object_id`
//! and `seed` unsigned integers. Both H/W variants are stored so either [`HwMode`] can be
//! trained from the same file. Blank lines are skipped.

use super::features::HwMode;
use super::knn::{KnnModel, KnnSample};
use super::ClassifyError;
use crate::class::ObjectClass;
use std::fmt::Write as _;
use std::path::Path;

/// The header line, exactly.
pub const OMNI_CSV_HEADER: &str = "class,area,elongation,hw_image,hw_radial,theta_deg,track_or_object_id,seed";

/// One blob of one track seen inside the region, with its true class.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OmniSample {
    pub class: ObjectClass,
    pub area: f64,
    pub elongation: f64,
    pub hw_image: f64,
    pub hw_radial: f64,
    pub theta_deg: f64,
    /// Track id (from a tracker run) or ground-truth object id (from the simulator).
    pub track_or_object_id: u64,
    /// Seed of the scenario the sample came from (lets a split keep runs apart).
    pub seed: u64,
}

impl OmniSample {
    /// The kNN feature vector with the H/W of `mode`.
    pub fn features(&self, mode: HwMode) -> [f64; 3] {
        let hw = match mode {
            HwMode::ImageAxes => self.hw_image,
            HwMode::Radial => self.hw_radial,
        };
        [self.area, self.elongation, hw]
    }

    /// As a kNN training sample.
    pub fn to_knn(&self, mode: HwMode) -> KnnSample {
        KnnSample { features: self.features(mode), class: self.class }
    }
}

/// Writes `samples` as CSV (header first).
pub fn write_omni_csv(path: &Path, samples: &[OmniSample]) -> Result<(), ClassifyError> {
    let mut out = String::with_capacity(64 * (samples.len() + 1));
    out.push_str(OMNI_CSV_HEADER);
    out.push('\n');
    for s in samples {
        // `{}` on f64 prints the shortest text that parses back to the same value.
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{}",
            s.class, s.area, s.elongation, s.hw_image, s.hw_radial, s.theta_deg, s.track_or_object_id, s.seed
        );
    }
    std::fs::write(path, out).map_err(|e| ClassifyError::io(path, e))
}

/// Reads a CSV written by [`write_omni_csv`]; errors name the file, line and column.
pub fn read_omni_csv(path: &Path) -> Result<Vec<OmniSample>, ClassifyError> {
    let text = std::fs::read_to_string(path).map_err(|e| ClassifyError::io(path, e))?;
    parse_omni_csv(path, &text)
}

/// Parses CSV text; `path` is only used in error messages.
pub fn parse_omni_csv(path: &Path, text: &str) -> Result<Vec<OmniSample>, ClassifyError> {
    let cols: Vec<&str> = OMNI_CSV_HEADER.split(',').collect();
    let err = |line: usize, column: &str, problem: String| ClassifyError::Csv {
        path: path.to_path_buf(),
        line,
        column: column.to_string(),
        problem,
    };
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim_end_matches('\r')));
    match lines.next() {
        Some((_, h)) if h.trim() == OMNI_CSV_HEADER => {}
        Some((_, h)) => return Err(err(1, "header", format!("expected {OMNI_CSV_HEADER:?}, found {h:?}"))),
        None => return Err(err(1, "header", "the file is empty".into())),
    }
    let mut out = Vec::new();
    for (n, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != cols.len() {
            return Err(err(n, "*", format!("{} fields, expected {}", fields.len(), cols.len())));
        }
        let num = |i: usize| -> Result<f64, ClassifyError> {
            match fields[i].parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                Ok(_) => Err(err(n, cols[i], format!("{:?} is not finite", fields[i]))),
                Err(e) => Err(err(n, cols[i], format!("{:?}: {e}", fields[i]))),
            }
        };
        let int = |i: usize| -> Result<u64, ClassifyError> {
            fields[i].parse::<u64>().map_err(|e| err(n, cols[i], format!("{:?}: {e}", fields[i])))
        };
        out.push(OmniSample {
            class: fields[0].parse().map_err(|e| err(n, cols[0], format!("{e}")))?,
            area: num(1)?,
            elongation: num(2)?,
            hw_image: num(3)?,
            hw_radial: num(4)?,
            theta_deg: num(5)?,
            track_or_object_id: int(6)?,
            seed: int(7)?,
        });
    }
    Ok(out)
}

/// Confusion matrix of `model` on `samples`: `m[true][predicted]`, table order
/// ([`ObjectClass::index`]). Uses the model's H/W mode.
pub fn evaluate(model: &KnnModel, samples: &[OmniSample]) -> [[u32; 4]; 4] {
    let mut m = [[0u32; 4]; 4];
    let index = model.index();
    for s in samples {
        let f = s.features(model.hw_mode());
        let (pred, _) = match &index {
            Ok(ix) => ix.predict(f),
            Err(_) => model.predict(f),
        };
        m[s.class.index()][pred.index()] += 1;
    }
    m
}

/// Fraction of the diagonal (0 for an empty matrix).
pub fn accuracy(m: &[[u32; 4]; 4]) -> f64 {
    let total: u32 = m.iter().flatten().sum();
    let diag: u32 = (0..4).map(|i| m[i][i]).sum();
    if total == 0 {
        0.0
    } else {
        diag as f64 / total as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ObjectClass::*;

    fn sample(class: ObjectClass, area: f64, hw: f64, id: u64) -> OmniSample {
        OmniSample {
            class,
            area,
            elongation: 0.25,
            hw_image: hw,
            hw_radial: hw * 1.5,
            theta_deg: -12.5,
            track_or_object_id: id,
            seed: 7,
        }
    }

    #[test]
    fn csv_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("omni.csv");
        let set = vec![sample(Car, 812.0, 0.1 + 0.2, 1), sample(Pedestrian, 40.5, 2.75, 2)];
        write_omni_csv(&p, &set).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.starts_with(OMNI_CSV_HEADER));
        assert_eq!(read_omni_csv(&p).unwrap(), set, "floats round-trip exactly");
    }

    #[test]
    fn csv_errors_name_file_line_and_column() {
        let p = Path::new("omni.csv");
        let body = |rows: &str| format!("{OMNI_CSV_HEADER}\n{rows}");
        let e = parse_omni_csv(p, &body("car,1,0.1,0.5,0.5,0,1,1\n\ncar,x,0.1,0.5,0.5,0,1,1\n")).unwrap_err();
        assert_eq!(e.to_string().split(": ").take(2).collect::<Vec<_>>(), ["omni.csv:4", "column \"area\""]);
        let e = parse_omni_csv(p, &body("truck,1,0.1,0.5,0.5,0,1,1\n")).unwrap_err().to_string();
        assert!(e.contains("omni.csv:2") && e.contains("\"class\"") && e.contains("truck"), "{e}");
        let e = parse_omni_csv(p, &body("car,1,0.1,0.5,0.5,0,-1,1\n")).unwrap_err().to_string();
        assert!(e.contains("track_or_object_id"), "{e}");
        let e = parse_omni_csv(p, &body("car,1,0.1,0.5,inf,0,1,1\n")).unwrap_err().to_string();
        assert!(e.contains("hw_radial") && e.contains("not finite"), "{e}");
        let e = parse_omni_csv(p, &body("car,1,0.1\n")).unwrap_err().to_string();
        assert!(e.contains("3 fields, expected 8"), "{e}");
        assert!(parse_omni_csv(p, "class,area\n").unwrap_err().to_string().contains("header"));
        assert!(parse_omni_csv(p, "").is_err());
    }

    #[test]
    fn evaluate_counts_true_rows_and_predicted_columns() {
        let train: Vec<_> = (0..5)
            .flat_map(|i| [sample(Car, 800.0 + i as f64, 0.5, i), sample(Pedestrian, 40.0 + i as f64, 2.5, i)])
            .map(|s| s.to_knn(HwMode::ImageAxes))
            .collect();
        let model = KnnModel::train(&train, 5, HwMode::ImageAxes).unwrap();
        // A "van" that looks like a car is counted in row van, column car.
        let test = [sample(Car, 805.0, 0.5, 9), sample(Van, 790.0, 0.5, 9), sample(Pedestrian, 41.0, 2.4, 9)];
        let m = evaluate(&model, &test);
        assert_eq!(m[Car.index()][Car.index()], 1);
        assert_eq!(m[Van.index()][Car.index()], 1);
        assert_eq!(m[Pedestrian.index()][Pedestrian.index()], 1);
        assert_eq!(m.iter().flatten().sum::<u32>(), 3);
        assert!((accuracy(&m) - 2.0 / 3.0).abs() < 1e-12);
    }
}
