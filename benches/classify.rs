//! Classifier stages: shape features + kNN per blob (against a naive brute-force kNN baseline
//! measured in the same run), HOG per crop for both windows, SVM predict and training.
//!
//! `cargo bench --bench classify` (set CARGO_TARGET_DIR as usual).

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use hybridcam::class::ObjectClass;
use hybridcam::classify::features::{shape_features, HwMode};
use hybridcam::classify::hog::{crop_window_mat, HogExtractor, HogWindow};
use hybridcam::classify::knn::{KnnModel, KnnSample};
use hybridcam::classify::svm::{LinearSvm, SvmParams};
use hybridcam::geom::{Point2, Rect, RotatedRect};
use hybridcam::omni::blobs::Blob;
use opencv::core::{self, Mat, Scalar};
use opencv::prelude::*;
use rand::{Rng, SeedableRng};

fn training_set(n: usize) -> Vec<KnnSample> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    (0..n)
        .map(|i| {
            let (a, e, h) = [(2600.0, 0.55, 0.55), (1500.0, 0.55, 0.45), (260.0, 0.35, 0.8), (180.0, 0.6, 2.2)][i % 4];
            KnnSample {
                features: [a * rng.gen_range(0.6..1.5), e + rng.gen_range(-0.1..0.1), h * rng.gen_range(0.8..1.2), rng.gen_range(100.0..220.0)],
                class: ObjectClass::ALL[i % 4],
            }
        })
        .collect()
}

fn blob() -> Blob {
    let c = Point2::new(300.0, 260.0);
    Blob {
        area: 1480,
        centroid: c,
        bbox: Rect::new(272.0, 245.0, 56.0, 30.0),
        min_rect: RotatedRect { center: c, width: 54.0, height: 28.0, angle_deg: 8.0 },
        hull: vec![
            Point2::new(272.0, 250.0),
            Point2::new(280.0, 275.0),
            Point2::new(328.0, 272.0),
            Point2::new(325.0, 245.0),
            Point2::new(290.0, 245.0),
        ],
    }
}

/// The naive baseline: every distance into a vector, full sort, vote (ties to the nearest).
fn brute_force_knn(points: &[[f64; 4]], classes: &[ObjectClass], q: [f64; 4], k: usize) -> ObjectClass {
    let mut d: Vec<(f64, usize)> =
        points.iter().enumerate().map(|(i, p)| ((0..3).map(|j| (p[j] - q[j]).powi(2)).sum::<f64>(), i)).collect();
    d.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut votes = [0u32; 4];
    for &(_, i) in &d[..k.min(d.len())] {
        votes[classes[i].index()] += 1;
    }
    let best = *votes.iter().max().unwrap_or(&0);
    d.iter().map(|&(_, i)| classes[i]).find(|c| votes[c.index()] == best).unwrap_or(ObjectClass::Car)
}

fn knn(c: &mut Criterion) {
    let centre = Point2::new(264.0, 240.0);
    for n in [421usize, 2000] {
        let set = training_set(n);
        let model = KnnModel::train(&set, 5, HwMode::Radial).unwrap();
        let index = model.index().unwrap();
        let norm = *model.normalisation();
        let points: Vec<[f64; 4]> = set.iter().map(|s| norm.apply(s.features)).collect();
        let classes: Vec<ObjectClass> = set.iter().map(|s| s.class).collect();
        let b = blob();
        let mut g = c.benchmark_group(format!("omni_blob_features_knn_n{n}"));
        g.bench_function("baseline_bruteforce_sort", |bch| {
            bch.iter(|| {
                let f = shape_features(black_box(&b), centre, HwMode::Radial);
                brute_force_knn(&points, &classes, norm.apply(f.to_array()), 5)
            })
        });
        g.bench_function("model_predict_scan", |bch| {
            bch.iter(|| model.predict(shape_features(black_box(&b), centre, HwMode::Radial).to_array()))
        });
        g.bench_function("linfa_kdtree_index", |bch| {
            bch.iter(|| index.predict(shape_features(black_box(&b), centre, HwMode::Radial).to_array()))
        });
        g.finish();
    }
}

fn ptz_frame() -> Mat {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    let mut m = Mat::new_rows_cols_with_default(768, 1024, core::CV_8UC1, Scalar::all(0.0)).unwrap();
    for v in m.data_bytes_mut().unwrap() {
        *v = rng.gen();
    }
    m
}

fn hog(c: &mut Criterion) {
    let frame = ptz_frame();
    let mut g = c.benchmark_group("ptz_hog");
    for (window, bbox) in [
        (HogWindow::Square120, Rect::new(400.0, 200.0, 110.0, 260.0)),
        (HogWindow::Wide300x120, Rect::new(200.0, 300.0, 520.0, 190.0)),
    ] {
        let (w, h) = window.size();
        let mut ex = HogExtractor::new(window).unwrap();
        let win = crop_window_mat(&frame, bbox, window).unwrap();
        g.bench_function(format!("crop_{w}x{h}"), |b| b.iter(|| crop_window_mat(&frame, black_box(bbox), window).unwrap()));
        g.bench_function(format!("hog_{w}x{h}"), |b| b.iter(|| ex.compute_window(black_box(&win)).unwrap()));
        g.bench_function(format!("crop_and_hog_{w}x{h}"), |b| b.iter(|| ex.extract_mat(&frame, black_box(bbox)).unwrap()));
    }
    g.finish();
}

fn svm(c: &mut Criterion) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let mut g = c.benchmark_group("ptz_svm");
    for d in [1764usize, 4788] {
        let w: Vec<f64> = (0..d).map(|_| rng.gen_range(-0.05..0.05)).collect();
        let svm = LinearSvm::from_weights(w, 0.1);
        let x: Vec<f32> = (0..d).map(|_| rng.gen_range(0.0..0.3)).collect();
        g.bench_function(format!("predict_{d}"), |b| b.iter(|| svm.decision(black_box(&x)).unwrap()));
    }
    // Training: 1000 rows of 1764 features (two noisy clouds), the default parameters.
    let dir: Vec<f32> = (0..1764).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let rows: Vec<Vec<f32>> = (0..1000)
        .map(|i| {
            let s = if i % 2 == 0 { 0.01 } else { -0.01 };
            dir.iter().map(|&v| 0.1 + rng.gen_range(-0.05..0.05) + s * v).collect()
        })
        .collect();
    let y: Vec<bool> = (0..1000).map(|i| i % 2 == 0).collect();
    g.sample_size(10);
    g.bench_function("train_1000x1764", |b| b.iter(|| LinearSvm::train(&rows, &y, &SvmParams::default()).unwrap()));
    g.finish();
}

/// One OpenCV thread: the PTZ loop runs on one core (and the figures must not depend on how
/// many idle cores the machine happens to have).
fn single_threaded(c: &mut Criterion) {
    core::set_num_threads(1).unwrap();
    let _ = c;
}

criterion_group!(benches, single_threaded, knn, hog, svm);
criterion_main!(benches);
