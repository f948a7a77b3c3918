//! Integration tests: omni_pipeline — ABL against pybgs goldens, blobs against OpenCV, the whole
//! omni loop's events, and the CDnet highway scores of the ABL modes.

use std::path::{Path, PathBuf};

use hybridcam::class::ObjectClass;
use hybridcam::classify::features::HwMode;
use hybridcam::classify::knn::{KnnModel, KnnSample};
use hybridcam::geom::Point2;
use hybridcam::image::{BgrImage, GrayImage};
use hybridcam::omni::abl::{Abl, AblParams};
use hybridcam::omni::bgs_eval::CdnetSequence;
use hybridcam::omni::blobs::{BlobExtractor, CleanupParams, KernelShape};
use hybridcam::omni::pipeline::{OmniConfig, OmniError, OmniEvent, OmniPipeline};
use hybridcam::video::{read_gray, VideoReader};
use opencv::core::{self as cvcore, Mat, Point, Point2f, Size, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn golden(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/abl").join(name)
}

fn real(rel: &str) -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/real").join(rel);
    if p.exists() {
        Some(p)
    } else {
        // Worktrees sit one level deeper than the main checkout.
        let alt = Path::new("/work/shared/data/real").join(rel);
        alt.exists().then_some(alt)
    }
}

fn fnv1a64(data: &[u8]) -> u64 {
    data.iter().fold(0xCBF29CE484222325u64, |h, &b| (h ^ b as u64).wrapping_mul(0x100000001B3))
}

/// Splits a vertical stack of `n` frames of height `h`.
fn unstack(im: &GrayImage, h: usize) -> Vec<GrayImage> {
    im.data
        .chunks_exact(im.width * h)
        .map(|c| GrayImage { width: im.width, height: h, data: c.to_vec() })
        .collect()
}

#[test]
fn abl_exact_is_bit_exact_with_pybgs_on_the_synthetic_golden() {
    let input = unstack(&read_gray(&golden("synth_input.png")).unwrap(), 48);
    let masks = unstack(&read_gray(&golden("synth_masks.png")).unwrap(), 48);
    assert_eq!(input.len(), 40);
    assert_eq!(masks.len(), 40);
    let mut abl = Abl::new(AblParams::exact()).unwrap();
    let mut m = GrayImage::new(0, 0);
    let mut fg = 0;
    for (k, (f, want)) in input.iter().zip(&masks).enumerate() {
        abl.apply(f, &mut m).unwrap();
        let diff = m.data.iter().zip(&want.data).filter(|(a, b)| a != b).count();
        assert_eq!(diff, 0, "frame {k}: {diff} pixels differ from pybgs");
        fg += m.data.iter().filter(|&&v| v != 0).count();
    }
    assert!(fg > 1000, "the golden must exercise foreground ({fg} px)");
}

#[test]
fn abl_exact_is_bit_exact_with_pybgs_on_cdnet_highway() {
    let Some(video) = real("bgs/highway/input.avi") else {
        println!("SKIP abl_exact_is_bit_exact_with_pybgs_on_cdnet_highway: ../shared/data/real absent");
        return;
    };
    let text = std::fs::read_to_string(golden("highway_fnv.txt")).unwrap();
    let rows: Vec<(u64, u64, usize)> = text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let t: Vec<&str> = l.split_whitespace().collect();
            (u64::from_str_radix(t[1], 16).unwrap(), u64::from_str_radix(t[2], 16).unwrap(), t[3].parse().unwrap())
        })
        .collect();
    assert_eq!(rows.len(), 60);
    let mut reader = VideoReader::open(video.to_str().unwrap()).unwrap();
    let mut bgr = BgrImage::new(0, 0);
    let mut abl = Abl::new(AblParams::exact()).unwrap();
    let mut m = GrayImage::new(0, 0);
    for (k, &(in_fnv, mask_fnv, count)) in rows.iter().enumerate() {
        assert!(reader.read_bgr(&mut bgr).unwrap(), "video ended at frame {k}");
        let g = bgr.to_gray();
        assert_eq!(fnv1a64(&g.data), in_fnv, "frame {k}: decoded grey input differs from the golden's");
        abl.apply(&g, &mut m).unwrap();
        assert_eq!(m.data.iter().filter(|&&v| v != 0).count(), count, "frame {k}: mask pixel count");
        assert_eq!(fnv1a64(&m.data), mask_fnv, "frame {k}: mask differs from pybgs");
    }
}

// ---------------------------------------------------------------- blobs vs OpenCV

fn to_mat(im: &GrayImage) -> Mat {
    Mat::new_rows_cols_with_data(im.height as i32, im.width as i32, &im.data).unwrap().try_clone().unwrap()
}

fn from_mat(m: &Mat) -> GrayImage {
    GrayImage { width: m.cols() as usize, height: m.rows() as usize, data: m.data_bytes().unwrap().to_vec() }
}

/// OpenCV's opening then closing with the same kernel (default border).
fn cv_clean(mask: &GrayImage, shape: KernelShape, size: usize) -> GrayImage {
    let s = match shape {
        KernelShape::Square => imgproc::MORPH_RECT,
        KernelShape::Ellipse => imgproc::MORPH_ELLIPSE,
    };
    let k = imgproc::get_structuring_element(s, Size::new(size as i32, size as i32), Point::new(-1, -1)).unwrap();
    let border = imgproc::morphology_default_border_value().unwrap();
    let (mut a, mut b) = (Mat::default(), Mat::default());
    let src = to_mat(mask);
    imgproc::morphology_ex(&src, &mut a, imgproc::MORPH_OPEN, &k, Point::new(-1, -1), 1, cvcore::BORDER_CONSTANT, border).unwrap();
    imgproc::morphology_ex(&a, &mut b, imgproc::MORPH_CLOSE, &k, Point::new(-1, -1), 1, cvcore::BORDER_CONSTANT, border).unwrap();
    from_mat(&b)
}

/// (area, x, y, w, h, cx, cy) of every OpenCV component (background excluded), sorted.
fn cv_components(m: &GrayImage) -> Vec<(i32, i32, i32, i32, i32, i64, i64)> {
    let (mut labels, mut stats, mut cents) = (Mat::default(), Mat::default(), Mat::default());
    let n = imgproc::connected_components_with_stats(&to_mat(m), &mut labels, &mut stats, &mut cents, 8, cvcore::CV_32S).unwrap();
    let mut v: Vec<_> = (1..n)
        .map(|i| {
            let s = |c| *stats.at_2d::<i32>(i, c).unwrap();
            let (cx, cy) = (*cents.at_2d::<f64>(i, 0).unwrap(), *cents.at_2d::<f64>(i, 1).unwrap());
            // Centroids compared to 1e-6 px (OpenCV: pixel indices; ours: centres, +0.5).
            (s(4), s(0), s(1), s(2), s(3), ((cx + 0.5) * 1e6).round() as i64, ((cy + 0.5) * 1e6).round() as i64)
        })
        .collect();
    v.sort();
    v
}

/// Area of OpenCV's minAreaRect over every pixel corner of a component's pixels.
fn cv_min_rect_area(pixels: &[(usize, usize)]) -> f64 {
    let mut pts = Vector::<Point2f>::new();
    for &(x, y) in pixels {
        for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            pts.push(Point2f::new((x + dx) as f32, (y + dy) as f32));
        }
    }
    let r = imgproc::min_area_rect(&pts).unwrap();
    r.size.width as f64 * r.size.height as f64
}

/// A component's key (area and bbox corner) and its pixels.
type Component = ((i32, i32, i32), Vec<(usize, usize)>);

/// Pixels of each component by OpenCV labels, keyed by their (area, bbox).
fn cv_component_pixels(m: &GrayImage) -> Vec<Component> {
    let (mut labels, mut stats, mut cents) = (Mat::default(), Mat::default(), Mat::default());
    let n = imgproc::connected_components_with_stats(&to_mat(m), &mut labels, &mut stats, &mut cents, 8, cvcore::CV_32S).unwrap();
    let mut px: Vec<Vec<(usize, usize)>> = vec![Vec::new(); n as usize];
    for y in 0..m.height {
        for x in 0..m.width {
            let l = *labels.at_2d::<i32>(y as i32, x as i32).unwrap();
            if l > 0 {
                px[l as usize].push((x, y));
            }
        }
    }
    (1..n as usize)
        .map(|i| {
            let s = |c| *stats.at_2d::<i32>(i as i32, c).unwrap();
            ((s(4), s(0), s(1)), std::mem::take(&mut px[i]))
        })
        .collect()
}

fn random_mask(rng: &mut ChaCha8Rng, w: usize, h: usize) -> GrayImage {
    let mut m = GrayImage::new(w, h);
    for _ in 0..rng.gen_range(3..15) {
        // Rotated filled ellipses, some touching the border, plus salt.
        let (cx, cy) = (rng.gen_range(-5.0..w as f64 + 5.0), rng.gen_range(-5.0..h as f64 + 5.0));
        let (a, b) = (rng.gen_range(1.0..25.0), rng.gen_range(1.0..12.0));
        let t: f64 = rng.gen_range(0.0..std::f64::consts::PI);
        let (s, c) = t.sin_cos();
        for y in 0..h {
            for x in 0..w {
                let (dx, dy) = (x as f64 + 0.5 - cx, y as f64 + 0.5 - cy);
                let (u, v) = (dx * c + dy * s, -dx * s + dy * c);
                if (u / a).powi(2) + (v / b).powi(2) <= 1.0 && rng.gen_bool(0.93) {
                    m.set(x, y, 255);
                }
            }
        }
    }
    for _ in 0..(w * h / 40) {
        let (x, y) = (rng.gen_range(0..w), rng.gen_range(0..h));
        m.set(x, y, 255);
    }
    m
}

/// Our clean-up, components and rotated rectangles against OpenCV on one mask.
fn check_against_opencv(mask: &GrayImage, shape: KernelShape, size: usize, min_area: u32, what: &str) {
    let p = CleanupParams { open_size: size, close_size: size, shape, min_area };
    let mut ex = BlobExtractor::new(p).unwrap();
    ex.clean(mask).unwrap();
    let cv = cv_clean(mask, shape, size);
    let ours = ex.cleaned_mask().clone();
    let bad = ours.data.iter().zip(&cv.data).filter(|(a, b)| a != b).count();
    assert_eq!(bad, 0, "{what}: {bad} cleaned pixels differ from OpenCV ({shape:?} {size})");
    let blobs = ex.label().to_vec();
    assert_eq!(ex.component_count(), cv_components(&cv).len(), "{what}: component count");
    let mut want: Vec<_> = cv_components(&cv).into_iter().filter(|c| c.0 >= min_area as i32).collect();
    want.sort();
    let mut got: Vec<_> = blobs
        .iter()
        .map(|b| {
            (
                b.area as i32,
                b.bbox.x as i32,
                b.bbox.y as i32,
                b.bbox.w as i32,
                b.bbox.h as i32,
                (b.centroid.x * 1e6).round() as i64,
                (b.centroid.y * 1e6).round() as i64,
            )
        })
        .collect();
    got.sort();
    assert_eq!(got, want, "{what}: components differ from OpenCV");
    // The area filter erased exactly the small components.
    let mut filtered = cv.clone();
    for ((area, _, _), px) in cv_component_pixels(&cv) {
        if area < min_area as i32 {
            for (x, y) in px {
                filtered.set(x, y, 0);
            }
        }
    }
    assert_eq!(ex.cleaned_mask(), &filtered, "{what}: area-filtered mask");
    // Rotated rectangles: same area as OpenCV's minAreaRect over every pixel corner.
    for ((area, x, y), px) in cv_component_pixels(&cv) {
        if area < min_area as i32 {
            continue;
        }
        let b = blobs.iter().find(|b| (b.area as i32, b.bbox.x as i32, b.bbox.y as i32) == (area, x, y)).unwrap();
        let ours = b.min_rect.width * b.min_rect.height;
        let theirs = cv_min_rect_area(&px);
        assert!(
            (ours - theirs).abs() <= 1e-4 * theirs + 1e-3,
            "{what}: min-area rect {ours} vs OpenCV {theirs} for blob at ({x}, {y}) area {area}"
        );
        assert!(ours <= b.bbox.w * b.bbox.h + 1e-9);
    }
}

#[test]
fn blobs_equal_opencv_on_random_masks() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for case in 0..24 {
        // Widths that are and are not multiples of the 64-pixel words.
        let w = match case {
            5 => 64,
            6 => 128,
            _ => rng.gen_range(20..120),
        };
        let h = rng.gen_range(15..90);
        let m = random_mask(&mut rng, w, h);
        let (shape, size) = [(KernelShape::Square, 3), (KernelShape::Ellipse, 3), (KernelShape::Square, 5), (KernelShape::Ellipse, 5)][case % 4];
        let min_area = [1, 10, 40][case % 3];
        check_against_opencv(&m, shape, size, min_area, &format!("random case {case} ({w}x{h})"));
    }
}

#[test]
fn blobs_equal_opencv_on_real_highway_masks() {
    let Some(video) = real("bgs/highway/input.avi") else {
        println!("SKIP blobs_equal_opencv_on_real_highway_masks: ../shared/data/real absent");
        return;
    };
    let mut reader = VideoReader::open(video.to_str().unwrap()).unwrap();
    let mut bgr = BgrImage::new(0, 0);
    let mut abl = Abl::new(AblParams::exact()).unwrap();
    let mut m = GrayImage::new(0, 0);
    for k in 0..120 {
        assert!(reader.read_bgr(&mut bgr).unwrap());
        abl.apply(&bgr.to_gray(), &mut m).unwrap();
        if k % 20 == 19 {
            check_against_opencv(&m, KernelShape::Square, 3, 20, &format!("highway frame {k}"));
        }
    }
}

// ---------------------------------------------------------------- the whole loop

/// Pedestrian = small, car = large (hand-made model).
fn tiny_model() -> KnnModel {
    let mut s = Vec::new();
    for k in 0..10 {
        let d = k as f64;
        s.push(KnnSample { features: [60.0 + d, 0.6, 2.0, 150.0], class: ObjectClass::Pedestrian });
        s.push(KnnSample { features: [380.0 + 5.0 * d, 0.5, 0.5, 150.0], class: ObjectClass::Car });
    }
    KnnModel::train(&s, 5, HwMode::ImageAxes).unwrap()
}

/// A 200x200 scene: a 30x12 bright car moving right along y = 150 (below the centre, where the
/// road normal points, so θ sweeps from about +60° through 0 to −60°).
fn background() -> GrayImage {
    let mut f = GrayImage::new(200, 200);
    for (i, p) in f.data.iter_mut().enumerate() {
        *p = 60 + ((i * 7919) % 7) as u8;
    }
    f
}

/// The omni loop's settings for the 200x200 scene (site ABL, road normal pointing down).
fn scene_config() -> OmniConfig {
    let mut cfg = OmniConfig::for_size(200, 200);
    cfg.abl = AblParams::site();
    cfg.road_normal_deg = 90.0;
    cfg
}

fn car_frame(k: usize) -> GrayImage {
    car_at(20 + 3 * k)
}

#[test]
fn omni_loop_emits_entered_classified_lost_once_per_object() {
    let model = tiny_model();
    let mut pipe = OmniPipeline::new(scene_config(), &model).unwrap();
    let mut events = Vec::new();
    let mut saw_theta = Vec::new();
    // Background only, then the car drives across and leaves the image.
    let empty = background();
    for _ in 0..5 {
        pipe.process_gray(&empty).unwrap();
    }
    for k in 0..70 {
        let out = pipe.process_gray(&car_frame(k)).unwrap();
        for t in &out.tracks {
            if t.state != hybridcam::track::tracker::TrackState::Tentative {
                saw_theta.push(t.theta_deg);
            }
        }
        events.extend(out.events.iter().copied());
    }
    for _ in 0..10 {
        events.extend(pipe.process_gray(&empty).unwrap().events.iter().copied());
    }
    events.extend(pipe.finish());
    let entered: Vec<_> = events.iter().filter(|e| matches!(e, OmniEvent::EnteredRegion { .. })).collect();
    let classified: Vec<_> = events.iter().filter_map(|e| match e {
        OmniEvent::Classified { class, votes, .. } => Some((*class, *votes)),
        _ => None,
    }).collect();
    let lost = events.iter().filter(|e| matches!(e, OmniEvent::Lost { .. })).count();
    assert_eq!(entered.len(), 1, "{events:?}");
    assert_eq!(classified.len(), 1, "{events:?}");
    assert_eq!(classified[0].0, Some(ObjectClass::Car), "{classified:?}");
    assert!(classified[0].1[ObjectClass::Car.index()] >= 5, "{classified:?}");
    assert_eq!(lost, 1, "{events:?}");
    if let OmniEvent::EnteredRegion { theta_deg, .. } = entered[0] {
        // Left of the centre, below it: image angle > 90°, so θ > 0 (θ grows clockwise on screen).
        assert!(theta_deg.abs() <= 30.0 && *theta_deg > 0.0, "enters from the left: θ = {theta_deg}");
    }
    assert!(saw_theta.iter().any(|&t| t < -30.0) && saw_theta.iter().any(|&t| t > 30.0));
    // The dashboard streams frames and events as JSON.
    let json = serde_json::to_string(&events).unwrap();
    assert!(json.contains("\"event\":\"entered_region\"") && json.contains("\"class\":\"car\""), "{json}");
    let t = pipe.stage_times();
    assert_eq!(t.frames, 85);
    assert!(t.abl_ns > 0 && t.total_ns() >= t.abl_ns);
}

/// The car of [`car_frame`] with its left edge at `x0`.
fn car_at(x0: usize) -> GrayImage {
    let mut f = background();
    for y in 144..156 {
        for x in x0..(x0 + 30).min(200) {
            f.set(x, y, 220);
        }
    }
    f
}

#[test]
fn a_track_that_turns_round_is_split_and_the_split_comes_before_its_loss() {
    // What a track looks like when the tracker moves it onto an object coming the other way:
    // its blob goes right, then back left. The loop reports the split (with the new track on
    // the blob) before the split track's loss, and the new track counts as one more object.
    let model = tiny_model();
    let mut pipe = OmniPipeline::new(scene_config(), &model).unwrap();
    for _ in 0..5 {
        pipe.process_gray(&background()).unwrap();
    }
    let mut events = Vec::new();
    for k in 0..80 {
        let x = if k < 40 { 20 + 2 * k } else { 100 - 2 * (k - 40) };
        events.extend(pipe.process_gray(&car_at(x)).unwrap().events.iter().copied());
    }
    let split: Vec<usize> = events.iter().enumerate().filter(|(_, e)| matches!(e, OmniEvent::Split { .. })).map(|(i, _)| i).collect();
    assert_eq!(split.len(), 1, "{events:?}");
    let OmniEvent::Split { track_id, successor, .. } = events[split[0]] else { unreachable!() };
    let lost = events.iter().position(|e| matches!(e, OmniEvent::Lost { track_id: t, .. } if *t == track_id)).expect("the split track is lost");
    assert!(split[0] < lost, "{events:?}");
    let successor = successor.expect("the blob starts a new track");
    assert!(successor > track_id);
    assert!(events.iter().any(|e| matches!(e, OmniEvent::EnteredRegion { track_id: t, .. } if *t == successor)), "{events:?}");
    let json = serde_json::to_string(&events[split[0]]).unwrap();
    assert!(json.contains("\"event\":\"split\"") && json.contains(&format!("\"successor\":{successor}")), "{json}");
}

#[test]
fn wrong_frame_size_or_type_is_an_error_naming_the_frame() {
    let model = tiny_model();
    let mut pipe = OmniPipeline::new(OmniConfig::for_size(64, 48), &model).unwrap();
    pipe.process_gray(&GrayImage::new(64, 48)).unwrap();
    pipe.process_gray(&GrayImage::new(64, 48)).unwrap();
    let e = pipe.process_gray(&GrayImage::new(48, 64)).unwrap_err();
    assert!(matches!(e, OmniError::FrameSize { frame: 2, .. }), "{e}");
    assert_eq!(e.to_string(), "frame 2: size 48x64, but the loop runs on 64x48");
    let bad = BgrImage { width: 64, height: 48, data: vec![0; 64 * 48] };
    let e = pipe.process_bgr(&bad).unwrap_err();
    assert_eq!(e.to_string(), "frame 2: 64x48 BGR frame must hold 9216 bytes, holds 3072");
    // After errors the loop goes on.
    pipe.process_bgr(&BgrImage::new(64, 48)).unwrap();
    assert_eq!(pipe.frames(), 3);
    let mut cfg = OmniConfig::for_size(64, 48);
    cfg.region_half_deg = 0.0;
    assert!(OmniPipeline::new(cfg, &model).is_err());
    cfg.region_half_deg = 30.0;
    cfg.center = Point2::new(f64::NAN, 0.0);
    assert!(OmniPipeline::new(cfg, &model).is_err());
}

// ---------------------------------------------------------------- CDnet highway, ABL modes

#[test]
fn site_abl_beats_exact_and_colour_beats_grey_on_cdnet_highway() {
    let Some(dir) = real("bgs/highway") else {
        println!("SKIP site_abl_beats_exact_and_colour_beats_grey_on_cdnet_highway: ../shared/data/real absent");
        return;
    };
    let seq = CdnetSequence::load(&dir).unwrap();
    assert_eq!(seq.first_scored, 469);
    let c = CleanupParams::default();
    let exact = seq.score(&AblParams::exact(), &c).unwrap();
    let site = seq.score(&AblParams::site(), &c).unwrap();
    let colour = seq.score(&AblParams::site_colour(), &c).unwrap();
    println!("highway exact: {exact:?}\nhighway site:  {site:?}\nhighway site, colour: {colour:?}");
    assert!(exact.frames_scored > 1200);
    assert!(exact.raw_f > 0.5, "exact mode must detect the cars: {exact:?}");
    assert!(site.cleaned_f > exact.cleaned_f + 0.02, "site {site:?} vs exact {exact:?}");
    // Colour recovers the parts of cars that match the road's grey (measured 0.949 vs 0.923).
    assert!(colour.cleaned_f > site.cleaned_f + 0.01, "site on colour frames {colour:?} vs grey {site:?}");
}

/// The measurement behind `AblParams::site()` (run: `cargo test --release --test tests
/// abl_site_study -- --ignored --nocapture`).
#[test]
#[ignore]
fn abl_site_study() {
    let Some(dir) = real("bgs/highway") else {
        println!("SKIP abl_site_study: ../shared/data/real absent");
        return;
    };
    let seq = CdnetSequence::load(&dir).unwrap();
    let c = CleanupParams::default();
    let mut variants: Vec<(String, AblParams)> =
        vec![("exact (bgslibrary)".into(), AblParams::exact()), ("site on colour frames".into(), AblParams::site_colour())];
    for &alpha in &[0.05, 0.02, 0.01, 0.005] {
        for &afg in &[alpha, 0.1 * alpha, 0.0] {
            for &(go, nk) in &[(false, 0.0), (true, 0.0), (true, 5.0)] {
                let p = AblParams { alpha, alpha_fg: afg, global_offset: go, noise_k: nk, ..AblParams::site() };
                variants.push((format!("site a={alpha} a_fg={afg} offset={go} noise_k={nk}"), p));
            }
        }
    }
    for &t in &[12.0, 20.0] {
        let p = AblParams { threshold: t, ..AblParams::site() };
        variants.push((format!("site default, threshold {t}"), p));
    }
    for (name, cp) in [
        ("min_area 15", CleanupParams { min_area: 15, ..c }),
        ("min_area 100", CleanupParams { min_area: 100, ..c }),
        ("5x5 ellipse", CleanupParams { open_size: 5, close_size: 5, shape: KernelShape::Ellipse, ..c }),
    ] {
        let s = seq.score(&AblParams::site(), &cp).unwrap();
        println!("site default, {name}: raw F {:.4}, cleaned F {:.4} (P {:.4}, R {:.4})", s.raw_f, s.cleaned_f, s.cleaned_precision, s.cleaned_recall);
    }
    println!("| variant | raw F | raw P | raw R | cleaned F | cleaned P | cleaned R |");
    for (name, p) in variants {
        let s = seq.score(&p, &c).unwrap();
        println!(
            "| {name} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} |",
            s.raw_f, s.raw_precision, s.raw_recall, s.cleaned_f, s.cleaned_precision, s.cleaned_recall
        );
    }
}

#[test]
fn bench_run_reports_both_loops_on_528x480() {
    use hybridcam::omni::bench::{run, BenchOptions};
    let r = run(&BenchOptions { frames: 20, abl: AblParams::site(), video: None, model: None }).unwrap();
    assert_eq!((r.width, r.height, r.frames), (528, 480, 20));
    assert!(r.fps > 0.0 && r.baseline_fps > 0.0);
    assert!((r.speedup - r.fps / r.baseline_fps).abs() < 1e-9);
    let staged: f64 = r.stages.values().sum();
    assert!(staged > 0.0 && staged <= r.ms_per_frame * 1.05, "{r:?}");
    let json = serde_json::to_value(&r).unwrap();
    assert!(json["stages"]["abl"].as_f64().is_some(), "{json}");
}
