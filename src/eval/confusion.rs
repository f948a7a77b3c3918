//! 4x4 confusion matrix over [`ObjectClass`] (rows = true class, columns = predicted class, both
//! in table order van, car, motorcycle, pedestrian), with a separate "unclassified" column for
//! objects the system never gave a class (missed, or a track that never left the region). Keeping
//! that column apart lets a report show both the accuracy over every object and over the
//! classified ones without hiding either.

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use crate::class::ObjectClass;

/// Counts of (true class, predicted class); serialises as `{"confusion": [[..4..] x4],
/// "unclassified": [..4..]}`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ConfusionMatrix {
    /// `confusion[true][predicted]`.
    pub confusion: [[u64; 4]; 4],
    /// `unclassified[true]`: objects of that class without a prediction.
    pub unclassified: [u64; 4],
}

/// Recall, precision and F1 of one class (0 when undefined), with its number of true objects.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ClassScores {
    /// Correct / objects of this class (unclassified ones count as wrong).
    pub recall: f64,
    /// Correct / objects predicted as this class.
    pub precision: f64,
    pub f1: f64,
    /// Objects whose true class is this one.
    pub support: u64,
}

/// One value per class, named (JSON keys in table order).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PerClass<T> {
    pub van: T,
    pub car: T,
    pub motorcycle: T,
    pub pedestrian: T,
}

impl<T: Copy> PerClass<T> {
    fn from_fn(f: impl Fn(ObjectClass) -> T) -> Self {
        Self {
            van: f(ObjectClass::Van),
            car: f(ObjectClass::Car),
            motorcycle: f(ObjectClass::Motorcycle),
            pedestrian: f(ObjectClass::Pedestrian),
        }
    }
    pub fn get(&self, c: ObjectClass) -> T {
        match c {
            ObjectClass::Van => self.van,
            ObjectClass::Car => self.car,
            ObjectClass::Motorcycle => self.motorcycle,
            ObjectClass::Pedestrian => self.pedestrian,
        }
    }
}

/// Everything a report prints about a confusion matrix.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConfusionReport {
    /// Correct / all objects (unclassified count as wrong).
    pub accuracy: f64,
    /// Correct / classified objects.
    pub accuracy_classified: f64,
    pub per_class: PerClass<ClassScores>,
    /// Rows = true class, columns = predicted class, table order.
    pub confusion: [[u64; 4]; 4],
    pub unclassified: [u64; 4],
    /// Objects with a prediction.
    pub classified: u64,
    pub total: u64,
}

fn ratio(a: u64, b: u64) -> f64 {
    if b == 0 {
        0.0
    } else {
        a as f64 / b as f64
    }
}

impl ConfusionMatrix {
    pub fn new() -> Self {
        Self::default()
    }

    /// Counts one object.
    pub fn add(&mut self, truth: ObjectClass, predicted: Option<ObjectClass>) {
        match predicted {
            Some(p) => self.confusion[truth.index()][p.index()] += 1,
            None => self.unclassified[truth.index()] += 1,
        }
    }

    /// Adds another matrix's counts (e.g. several runs).
    pub fn merge(&mut self, other: &ConfusionMatrix) {
        for t in 0..4 {
            for p in 0..4 {
                self.confusion[t][p] += other.confusion[t][p];
            }
            self.unclassified[t] += other.unclassified[t];
        }
    }

    pub fn count(&self, truth: ObjectClass, predicted: ObjectClass) -> u64 {
        self.confusion[truth.index()][predicted.index()]
    }

    /// Objects counted, unclassified included.
    pub fn total(&self) -> u64 {
        self.classified() + self.unclassified.iter().sum::<u64>()
    }

    /// Objects with a prediction.
    pub fn classified(&self) -> u64 {
        self.confusion.iter().flatten().sum()
    }

    /// Objects predicted as their true class.
    pub fn correct(&self) -> u64 {
        (0..4).map(|i| self.confusion[i][i]).sum()
    }

    /// Correct / total (unclassified count as wrong); 0 when empty.
    pub fn accuracy(&self) -> f64 {
        ratio(self.correct(), self.total())
    }

    /// Correct / classified; 0 when nothing was classified.
    pub fn accuracy_classified(&self) -> f64 {
        ratio(self.correct(), self.classified())
    }

    /// Objects of true class `c` (unclassified included).
    pub fn support(&self, c: ObjectClass) -> u64 {
        self.confusion[c.index()].iter().sum::<u64>() + self.unclassified[c.index()]
    }

    /// Objects predicted as `c`.
    pub fn predicted(&self, c: ObjectClass) -> u64 {
        (0..4).map(|t| self.confusion[t][c.index()]).sum()
    }

    pub fn recall(&self, c: ObjectClass) -> f64 {
        ratio(self.count(c, c), self.support(c))
    }

    pub fn precision(&self, c: ObjectClass) -> f64 {
        ratio(self.count(c, c), self.predicted(c))
    }

    pub fn scores(&self, c: ObjectClass) -> ClassScores {
        let (r, p) = (self.recall(c), self.precision(c));
        let f1 = if r + p == 0.0 { 0.0 } else { 2.0 * r * p / (r + p) };
        ClassScores { recall: r, precision: p, f1, support: self.support(c) }
    }

    pub fn report(&self) -> ConfusionReport {
        ConfusionReport {
            accuracy: self.accuracy(),
            accuracy_classified: self.accuracy_classified(),
            per_class: PerClass::from_fn(|c| self.scores(c)),
            confusion: self.confusion,
            unclassified: self.unclassified,
            classified: self.classified(),
            total: self.total(),
        }
    }

    /// A Markdown table (also readable as plain text): counts, the unclassified column, recall per
    /// row, precision per column, and an accuracy line under it.
    pub fn to_markdown(&self) -> String {
        let pct = |x: f64| format!("{:.1}%", 100.0 * x);
        let mut s = String::from("| true \\ predicted |");
        for c in ObjectClass::ALL {
            let _ = write!(s, " {c} |");
        }
        s.push_str(" unclassified | recall |\n|---|");
        s.push_str(&"---:|".repeat(6));
        s.push('\n');
        for t in ObjectClass::ALL {
            let _ = write!(s, "| {t} |");
            for p in ObjectClass::ALL {
                let _ = write!(s, " {} |", self.count(t, p));
            }
            let _ = writeln!(s, " {} | {} |", self.unclassified[t.index()], pct(self.recall(t)));
        }
        s.push_str("| precision |");
        for p in ObjectClass::ALL {
            let _ = write!(s, " {} |", pct(self.precision(p)));
        }
        s.push_str(" | |\n\n");
        let _ = writeln!(
            s,
            "Accuracy {} ({} of {} objects); over the {} classified: {}.",
            pct(self.accuracy()),
            self.correct(),
            self.total(),
            self.classified(),
            pct(self.accuracy_classified())
        );
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ObjectClass::*;

    fn example() -> ConfusionMatrix {
        let mut m = ConfusionMatrix::new();
        // 3 vans: 2 right, 1 taken for a car. 4 cars: 3 right, 1 unclassified.
        // 2 motorcycles right, 1 pedestrian taken for a motorcycle.
        for (t, p, n) in [
            (Van, Some(Van), 2),
            (Van, Some(Car), 1),
            (Car, Some(Car), 3),
            (Car, None, 1),
            (Motorcycle, Some(Motorcycle), 2),
            (Pedestrian, Some(Motorcycle), 1),
        ] {
            for _ in 0..n {
                m.add(t, p);
            }
        }
        m
    }

    #[test]
    fn counts_and_ratios_by_hand() {
        let m = example();
        assert_eq!(m.total(), 10);
        assert_eq!(m.classified(), 9);
        assert_eq!(m.correct(), 7);
        assert!((m.accuracy() - 0.7).abs() < 1e-12);
        assert!((m.accuracy_classified() - 7.0 / 9.0).abs() < 1e-12);
        assert!((m.recall(Van) - 2.0 / 3.0).abs() < 1e-12);
        assert!((m.recall(Car) - 0.75).abs() < 1e-12);
        assert!((m.precision(Car) - 0.75).abs() < 1e-12); // 3 of 4 predicted cars
        assert!((m.precision(Motorcycle) - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(m.recall(Pedestrian), 0.0);
        assert_eq!(m.precision(Pedestrian), 0.0); // never predicted: defined as 0
        assert_eq!(m.support(Car), 4);
        let s = m.scores(Motorcycle);
        assert!((s.f1 - 0.8).abs() < 1e-12); // 2·1·(2/3) / (5/3)
    }

    #[test]
    fn json_is_nested_arrays_in_table_order() {
        let m = example();
        let v = serde_json::to_value(m).unwrap();
        assert_eq!(v["confusion"], serde_json::json!([[2, 1, 0, 0], [0, 3, 0, 0], [0, 0, 2, 0], [0, 0, 1, 0]]));
        assert_eq!(v["unclassified"], serde_json::json!([0, 1, 0, 0]));
        let back: ConfusionMatrix = serde_json::from_value(v).unwrap();
        assert_eq!(back, m);
        let r = serde_json::to_value(m.report()).unwrap();
        assert_eq!(r["per_class"]["car"]["support"], 4);
        assert_eq!(r["classified"], 9);
    }

    #[test]
    fn markdown_table_has_every_row_and_the_figures() {
        let t = example().to_markdown();
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines[0], "| true \\ predicted | van | car | motorcycle | pedestrian | unclassified | recall |");
        assert_eq!(lines[2], "| van | 2 | 1 | 0 | 0 | 0 | 66.7% |");
        assert_eq!(lines[3], "| car | 0 | 3 | 0 | 0 | 1 | 75.0% |");
        assert_eq!(lines[6], "| precision | 100.0% | 75.0% | 66.7% | 0.0% | | |");
        assert!(t.contains("Accuracy 70.0% (7 of 10 objects); over the 9 classified: 77.8%."));
    }

    #[test]
    fn merge_adds_and_empty_is_zero() {
        let mut a = example();
        a.merge(&example());
        assert_eq!(a.total(), 20);
        assert_eq!(a.count(Van, Car), 2);
        let e = ConfusionMatrix::new();
        assert_eq!((e.accuracy(), e.accuracy_classified(), e.recall(Van)), (0.0, 0.0, 0.0));
    }
}
