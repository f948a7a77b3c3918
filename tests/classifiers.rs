//! Integration tests: classifiers (omni kNN through its CSV/model files; PTZ HOG+SVM on drawn
//! silhouettes and, when present, on the real crops of ../shared/data/real).

use hybridcam::class::ObjectClass;
use hybridcam::classify::dataset::{
    class_counts, compare_hw_modes, evaluate_knn, read_omni_dir, split_by_seed, train_knn_from_dir, write_omni_csv,
    OmniSample,
};
use hybridcam::classify::features::HwMode;
use hybridcam::classify::knn::KnnModel;
use hybridcam::classify::svm::{PtzClassifier, PtzExtractors, PtzRoute, PtzTrainingSet, SvmParams};
use hybridcam::geom::Rect;
use opencv::core::{self, Mat, Point, Scalar, Size};
use opencv::prelude::*;
use opencv::{imgcodecs, imgproc};
use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};

/// Omni samples of one seed: four classes with class-typical (area, elongation, H/W) and noise;
/// the radial H/W is the cleaner one (as it should be in a fisheye).
fn omni_samples(seed: u64, objects_per_class: u64) -> Vec<OmniSample> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    for (ci, class) in ObjectClass::ALL.iter().enumerate() {
        let (area, elong, hw) = [(2600.0, 0.55, 0.55), (1500.0, 0.55, 0.45), (260.0, 0.35, 0.8), (180.0, 0.6, 2.2)][ci];
        for o in 0..objects_per_class {
            let size = rng.gen_range(0.7..1.4);
            for f in 0..8u64 {
                let hw_r = hw * rng.gen_range(0.92..1.08);
                out.push(OmniSample {
                    class: *class,
                    seed,
                    object_id: ci as u64 * 1000 + o,
                    frame: 100 * o + f,
                    theta_deg: -28.0 + 7.0 * f as f64,
                    area: area * size * rng.gen_range(0.9..1.1),
                    elongation: elong + rng.gen_range(-0.05..0.05),
                    hw_image: hw_r * rng.gen_range(0.6..1.6),
                    hw_radial: hw_r,
                    radius_px: rng.gen_range(120.0..200.0),
                    bbox: Rect::new(100.0, 100.0, 30.0, 20.0),
                });
            }
        }
    }
    out
}

#[test]
fn knn_trains_from_a_csv_directory_and_evaluates_per_object() {
    let dir = tempfile::tempdir().unwrap();
    let all: Vec<OmniSample> = (1..=3).flat_map(|s| omni_samples(s, 30)).collect();
    let (train, test) = split_by_seed(&all, &[3]);
    write_omni_csv(&dir.path().join("seed1_2.csv"), &train).unwrap();
    assert_eq!(read_omni_dir(dir.path()).unwrap(), train);
    assert_eq!(class_counts(&test).objects, [30; 4]);

    let model = train_knn_from_dir(dir.path(), 5, HwMode::Radial).unwrap();
    let path = dir.path().join("knn.json");
    model.save(&path).unwrap();
    let model = KnnModel::load(&path).unwrap();
    let ev = evaluate_knn(&model, &test);
    println!(
        "synthetic omni kNN (radial): per-blob {:.3}, per-object {:.3}",
        ev.per_blob.accuracy(),
        ev.per_object.accuracy()
    );
    assert!(ev.per_object.accuracy() >= 0.97, "{:?}", ev.per_object);
    assert!(ev.per_object.accuracy() >= ev.per_blob.accuracy() - 1e-9, "voting over frames helps");

    let report = compare_hw_modes(&train, &test).unwrap();
    for v in &report.variants {
        println!(
            "  {:?}/{:?}: train LOO {:.3}, test per-blob {:.3}, per-object {:.3}",
            v.hw_mode, v.area, v.train_loo, v.test_blob_accuracy, v.test_object_accuracy
        );
    }
    assert_eq!(report.best_hw_mode, HwMode::Radial, "{report:#?}");
}

/// Draws a grey silhouette of `class` at `(x, y)` (top-left) with size factor `s` on a textured
/// background, returning the box the drawing occupies (what MOG2's blob would give).
fn draw_object(img: &mut Mat, class: ObjectClass, x: i32, y: i32, s: f64, shade: f64) -> Rect {
    let c = Scalar::all(shade);
    let px = |v: f64| (v * s).round() as i32;
    let circle = |img: &mut Mat, cx: f64, cy: f64, r: f64| {
        imgproc::circle(img, Point::new(x + px(cx), y + px(cy)), px(r), c, -1, imgproc::LINE_8, 0).unwrap()
    };
    let rect = |img: &mut Mat, x0: f64, y0: f64, w: f64, h: f64| {
        imgproc::rectangle(img, core::Rect::new(x + px(x0), y + px(y0), px(w), px(h)), c, -1, imgproc::LINE_8, 0).unwrap()
    };
    let (w, h) = match class {
        ObjectClass::Pedestrian => {
            circle(img, 10.0, 6.0, 6.0);
            rect(img, 4.0, 12.0, 12.0, 26.0);
            rect(img, 4.0, 38.0, 4.0, 22.0);
            rect(img, 12.0, 38.0, 4.0, 22.0);
            (20.0, 60.0)
        }
        ObjectClass::Motorcycle => {
            circle(img, 12.0, 38.0, 12.0);
            circle(img, 58.0, 38.0, 12.0);
            rect(img, 12.0, 22.0, 46.0, 8.0);
            rect(img, 28.0, 2.0, 12.0, 22.0);
            (70.0, 50.0)
        }
        ObjectClass::Car => {
            rect(img, 0.0, 16.0, 120.0, 22.0);
            rect(img, 28.0, 0.0, 60.0, 18.0);
            circle(img, 24.0, 38.0, 10.0);
            circle(img, 96.0, 38.0, 10.0);
            (120.0, 48.0)
        }
        ObjectClass::Van => {
            rect(img, 0.0, 0.0, 130.0, 52.0);
            circle(img, 26.0, 52.0, 10.0);
            circle(img, 104.0, 52.0, 10.0);
            (130.0, 62.0)
        }
    };
    Rect::new(x as f64, y as f64, (w * s).round(), (h * s).round())
}

fn scene(rng: &mut impl Rng, class: ObjectClass) -> (Mat, Rect) {
    let mut img = Mat::new_rows_cols_with_default(360, 480, core::CV_8UC1, Scalar::all(90.0)).unwrap();
    for _ in 0..40 {
        let (x, y) = (rng.gen_range(0..470), rng.gen_range(0..350));
        let r = core::Rect::new(x, y, rng.gen_range(3..10), rng.gen_range(3..10));
        imgproc::rectangle(&mut img, r, Scalar::all(rng.gen_range(60.0..120.0)), -1, imgproc::LINE_8, 0).unwrap();
    }
    let s = rng.gen_range(1.2..2.2);
    let shade = if rng.gen_bool(0.5) { rng.gen_range(10.0..50.0) } else { rng.gen_range(150.0..240.0) };
    let b = draw_object(&mut img, class, rng.gen_range(10..150), rng.gen_range(10..200), s, shade);
    let mut blurred = Mat::default();
    imgproc::gaussian_blur(&img, &mut blurred, Size::new(3, 3), 0.0, 0.0, core::BORDER_DEFAULT).unwrap();
    (blurred, b)
}

#[test]
fn ptz_classifier_learns_drawn_silhouettes_and_reloads() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut ex = PtzExtractors::new().unwrap();
    let mut set = PtzTrainingSet::new();
    for i in 0..80 {
        let class = ObjectClass::ALL[i % 4];
        let (img, b) = scene(&mut rng, class);
        set.add(&mut ex, &img, b, class, i < 40).unwrap();
    }
    assert_eq!(set.len(), (20 * 13 + 20, 20 * 13 + 20));
    let model = set.train(&SvmParams::default(), &SvmParams::decider()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    model.save_dir(dir.path()).unwrap();
    let model = PtzClassifier::load_dir(dir.path()).unwrap();
    let t = model.decider.threshold();
    assert!(t > 0.48 && t < 0.71, "drawn vehicles have H/W ≤ 0.48, people/bikes ≥ 0.71: threshold {t}");
    let (mut ptz_ok, mut hyb_ok, n) = (0, 0, 80);
    for i in 0..n {
        let class = ObjectClass::ALL[i % 4];
        let (img, b) = scene(&mut rng, class);
        let a = model.classify(&mut ex, &img, b, Some(class)).unwrap();
        assert_eq!(a.hybrid_route, Some(PtzRoute::for_class(class)));
        ptz_ok += usize::from(a.ptz_only == class);
        hyb_ok += usize::from(a.hybrid == Some(class));
    }
    println!("drawn silhouettes: PTZ-only {ptz_ok}/{n}, hybrid {hyb_ok}/{n}");
    assert!(hyb_ok >= n * 97 / 100 && ptz_ok >= n * 95 / 100, "PTZ-only {ptz_ok}, hybrid {hyb_ok} of {n}");
}

/// `../shared/data/real` seen from the project root (or `$HYBRIDCAM_REAL_DATA`); a worktree one
/// level deeper also looks two levels up.
fn real_data() -> Option<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    std::env::var_os("HYBRIDCAM_REAL_DATA")
        .map(PathBuf::from)
        .into_iter()
        .chain([root.join("../shared/data/real"), root.join("../../shared/data/real")])
        .find(|p| p.join("MANIFEST.md").is_file())
}

/// Image files of `dir`, sorted by name.
fn images(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| rd.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    v.retain(|p| p.extension().and_then(|e| e.to_str()).is_some_and(|e| ["jpg", "png", "pgm"].contains(&e)));
    v.sort();
    v
}

/// Trains the `route` SVM on 3 of every 4 files of each class directory (with 12x augmentation
/// of the whole-image box) and returns the accuracy on the 4th.
fn real_crop_accuracy(route: PtzRoute, dirs: [(ObjectClass, PathBuf); 2]) -> Option<(f64, usize, usize)> {
    let mut ex = PtzExtractors::new().unwrap();
    let (mut train_x, mut train_y, mut test) = (Vec::new(), Vec::new(), Vec::new());
    for (class, dir) in &dirs {
        let files = images(dir);
        if files.is_empty() {
            return None;
        }
        for (i, f) in files.iter().enumerate() {
            let img = imgcodecs::imread(f.to_str().unwrap(), imgcodecs::IMREAD_GRAYSCALE).unwrap();
            assert!(!img.empty(), "{} did not decode", f.display());
            let whole = Rect::new(0.0, 0.0, img.cols() as f64, img.rows() as f64);
            let hog = ex.for_route(route);
            if i % 4 == 3 {
                test.push((hog.extract_mat(&img, whole).unwrap(), *class));
            } else {
                for b in std::iter::once(whole).chain(hybridcam::classify::svm::augment_box(whole)) {
                    train_x.push(hog.extract_mat(&img, b).unwrap());
                    train_y.push(*class);
                }
            }
        }
    }
    let t0 = std::time::Instant::now();
    let svm = hybridcam::classify::svm::HogSvm::train(route, &train_x, &train_y, &SvmParams::default()).unwrap();
    println!("{}: trained on {} rows in {:.2?}: {:?}", route.name(), train_x.len(), t0.elapsed(), svm.report());
    let ok = test.iter().filter(|(x, c)| svm.predict(x).unwrap().0 == *c).count();
    Some((ok as f64 / test.len() as f64, ok, test.len()))
}

#[test]
fn real_crops_pedestrian_vs_motorcycle() {
    let Some(real) = real_data() else {
        println!("SKIP real_crops_pedestrian_vs_motorcycle: ../shared/data/real not found");
        return;
    };
    let c = real.join("crops");
    let dirs = [(ObjectClass::Pedestrian, c.join("pedestrian_side")), (ObjectClass::Motorcycle, c.join("motorcycle_side"))];
    let Some((acc, ok, n)) = real_crop_accuracy(PtzRoute::PedestrianMotorcycle, dirs) else {
        println!("SKIP real_crops_pedestrian_vs_motorcycle: crop directories missing");
        return;
    };
    println!("real crops pedestrian vs motorcycle (HOG 120x120 + linear SVM): {ok}/{n} = {:.1}%", 100.0 * acc);
    assert!(acc >= 0.95, "accuracy {acc}");
}

#[test]
fn real_crops_car_vs_van() {
    let Some(real) = real_data() else {
        println!("SKIP real_crops_car_vs_van: ../shared/data/real not found");
        return;
    };
    let c = real.join("crops/oblique");
    let dirs = [(ObjectClass::Car, c.join("car")), (ObjectClass::Van, c.join("van"))];
    let Some((acc, ok, n)) = real_crop_accuracy(PtzRoute::CarVan, dirs) else {
        println!("SKIP real_crops_car_vs_van: crop directories missing");
        return;
    };
    println!("real oblique crops car vs van (HOG 300x120 + linear SVM): {ok}/{n} = {:.1}%", 100.0 * acc);
    assert!(acc >= 0.80, "accuracy {acc}");
}

/// The fused crop from the colour image (what the PTZ loop uses) against the reference (grey
/// image, OpenCV's pad + resize) on every real crop, for the whole-image box and (every fourth
/// file) its 12 augmented boxes (which leave the image: border replication) in both
/// windows: equal window bytes, so equal descriptors and SVM decisions.
#[test]
fn real_crops_fused_crop_equals_the_opencv_crop() {
    use hybridcam::classify::crop_fast::WindowCropper;
    use hybridcam::classify::hog::{crop_window_mat, gray_from_mat, gray_mat};
    let Some(real) = real_data() else {
        println!("SKIP real_crops_fused_crop_equals_the_opencv_crop: ../shared/data/real not found");
        return;
    };
    let models = PtzClassifier::load_dir(&Path::new(env!("CARGO_MANIFEST_DIR")).join("training/models")).unwrap();
    let c = real.join("crops");
    let mut fused = PtzExtractors::new().unwrap();
    let mut reference = PtzExtractors::new().unwrap();
    let mut cropper = WindowCropper::new();
    let (mut files, mut windows) = (0, 0);
    for dir in ["pedestrian_side", "motorcycle_side", "oblique/car", "oblique/van"] {
        for f in images(&c.join(dir)) {
            let img = hybridcam::video::read_bgr(&f).unwrap();
            let grey = img.to_gray();
            let gm = gray_mat(&grey).unwrap();
            let whole = Rect::new(0.0, 0.0, img.width as f64, img.height as f64);
            // The augmented boxes on every fourth file keep the test to a few seconds.
            let augmented = hybridcam::classify::svm::augment_box(whole).into_iter().filter(|_| files % 4 == 0);
            for (i, b) in std::iter::once(whole).chain(augmented).enumerate() {
                for route in [PtzRoute::PedestrianMotorcycle, PtzRoute::CarVan] {
                    let want = gray_from_mat(&crop_window_mat(&gm, b, route.window()).unwrap()).unwrap().data;
                    assert_eq!(cropper.crop(&img, b, route.window()).unwrap(), want.as_slice(), "{} box {b:?} {route:?}", f.display());
                    if i == 0 {
                        let (x, y) = (fused.extract_bgr(route, &img, b).unwrap(), reference.for_route(route).extract_mat(&gm, b).unwrap());
                        assert_eq!(x, y, "{} {route:?}", f.display());
                        assert_eq!(models.svm(route).predict(&x).unwrap(), models.svm(route).predict(&y).unwrap());
                    }
                    windows += 1;
                }
            }
            files += 1;
        }
    }
    println!("fused crop = OpenCV crop on {windows} windows of {files} real crops");
    assert!(files > 300, "only {files} real crops found");
}
