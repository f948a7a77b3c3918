//! Omni loop stages at 528x480, each next to an OpenCV (or brute-force) baseline in the same run.
//!
//! Frames: CDnet highway resized to 528x480 when `../shared/data/real` is present, else the
//! synthetic sequence of `hybridcam::omni::bench`.

use std::path::Path;

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use hybridcam::classify::features::{shape_features, HwMode};
use hybridcam::image::GrayImage;
use hybridcam::omni::abl::{Abl, AblParams};
use hybridcam::omni::bench::{synthetic_frames, synthetic_model, to_mats, video_frames, OpencvBaseline, BENCH_H, BENCH_W, SYNTH_PERIOD};
use hybridcam::omni::blobs::{Blob, BlobExtractor, CleanupParams};
use hybridcam::omni::pipeline::{OmniConfig, OmniPipeline};
use hybridcam::track::tracker::{Detection, Tracker, TrackerConfig, TrackerUpdate};
use opencv::core::Mat;

fn frames() -> Vec<GrayImage> {
    let hw = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/real/bgs/highway/input.avi");
    if hw.exists() {
        if let Ok(f) = video_frames(&hw.to_string_lossy(), SYNTH_PERIOD, BENCH_W, BENCH_H) {
            eprintln!("omni bench: CDnet highway resized to {BENCH_W}x{BENCH_H}");
            return f;
        }
    }
    eprintln!("omni bench: synthetic {BENCH_W}x{BENCH_H} sequence");
    synthetic_frames(BENCH_W, BENCH_H)
}

/// Raw exact-mode masks of the whole sequence (after one warm-up cycle).
fn raw_masks(frames: &[GrayImage]) -> Vec<GrayImage> {
    let mut abl = Abl::new(AblParams::exact()).unwrap();
    let mut m = GrayImage::new(0, 0);
    for f in frames {
        abl.apply(f, &mut m).unwrap();
    }
    frames
        .iter()
        .map(|f| {
            abl.apply(f, &mut m).unwrap();
            m.clone()
        })
        .collect()
}

fn bench_abl(c: &mut Criterion, frames: &[GrayImage], mats: &[Mat]) {
    let mut g = c.benchmark_group("omni_abl_528x480");
    for (name, p) in [("exact", AblParams::exact()), ("site", AblParams::site())] {
        let mut abl = Abl::new(p).unwrap();
        let mut m = GrayImage::new(0, 0);
        let mut k = 0;
        g.bench_function(name, |b| {
            b.iter(|| {
                abl.apply(&frames[k % frames.len()], &mut m).unwrap();
                k += 1;
                black_box(&m);
            })
        });
    }
    let mut base = OpencvBaseline::new(&AblParams::exact(), 40, TrackerConfig::default()).unwrap();
    let mut k = 0;
    g.bench_function("baseline_opencv_bgslibrary_style", |b| {
        b.iter(|| {
            base.abl(&mats[k % mats.len()]).unwrap();
            k += 1;
        })
    });
    // The floor: one pass over the frame.
    let mut dst = vec![0u8; BENCH_W * BENCH_H];
    g.bench_function("floor_copy_frame", |b| {
        b.iter(|| {
            dst.copy_from_slice(&frames[0].data);
            black_box(&dst);
        })
    });
    g.finish();
}

fn bench_blobs(c: &mut Criterion, masks: &[GrayImage]) -> Vec<Vec<Blob>> {
    let mut g = c.benchmark_group("omni_cleanup_blobs_528x480");
    let mut ex = BlobExtractor::new(CleanupParams::default()).unwrap();
    let mut k = 0;
    g.bench_function("cleanup_only", |b| {
        b.iter(|| {
            ex.clean(&masks[k % masks.len()]).unwrap();
            k += 1;
        })
    });
    g.bench_function("cleanup_and_blobs", |b| {
        b.iter(|| {
            black_box(ex.extract(&masks[k % masks.len()]).unwrap().len());
            k += 1;
        })
    });
    let mut base = OpencvBaseline::new(&AblParams::exact(), 40, TrackerConfig::default()).unwrap();
    let mats: Vec<Mat> = to_mats(masks).unwrap();
    g.bench_function("baseline_opencv_morphology_ex_connected_components", |b| {
        b.iter(|| {
            black_box(base.cleanup_and_label(&mats[k % mats.len()]).unwrap());
            k += 1;
        })
    });
    g.finish();
    masks.iter().map(|m| ex.extract(m).unwrap().to_vec()).collect()
}

fn bench_knn_tracker(c: &mut Criterion, blobs: &[Vec<Blob>]) {
    let model = synthetic_model(HwMode::ImageAxes).unwrap();
    let index = model.index().unwrap();
    let centre = hybridcam::geom::Point2::new(BENCH_W as f64 / 2.0, BENCH_H as f64 / 2.0);
    let all: Vec<&Blob> = blobs.iter().flatten().collect();
    let mut g = c.benchmark_group("omni_features_knn_per_blob");
    let mut k = 0;
    g.bench_function("kdtree", |b| {
        b.iter(|| {
            let f = shape_features(all[k % all.len()], centre, HwMode::ImageAxes);
            k += 1;
            black_box(index.predict(f.to_array()))
        })
    });
    g.bench_function("baseline_linear_scan", |b| {
        b.iter(|| {
            let f = shape_features(all[k % all.len()], centre, HwMode::ImageAxes);
            k += 1;
            black_box(model.predict(f.to_array()))
        })
    });
    g.finish();

    let dets: Vec<Vec<Detection>> =
        blobs.iter().map(|v| v.iter().enumerate().map(|(i, b)| Detection::from_blob(b, i)).collect()).collect();
    let mut g = c.benchmark_group("omni_tracker_update");
    let mut tr = Tracker::new(TrackerConfig::default()).unwrap();
    let mut out = TrackerUpdate::default();
    let mut k = 0;
    g.bench_function("update_into", |b| {
        b.iter(|| {
            tr.update_into(&dets[k % dets.len()], &mut out);
            k += 1;
            black_box(out.tracks.len())
        })
    });
    g.finish();
}

fn bench_loop(c: &mut Criterion, frames: &[GrayImage], mats: &[Mat]) {
    let model = synthetic_model(HwMode::ImageAxes).unwrap();
    let mut g = c.benchmark_group("omni_loop_528x480");
    for (name, p) in [("exact", AblParams::exact()), ("site", AblParams::site())] {
        let mut cfg = OmniConfig::for_size(BENCH_W, BENCH_H);
        cfg.abl = p;
        let mut pipe = OmniPipeline::new(cfg, &model).unwrap();
        for f in frames {
            pipe.process_gray(f).unwrap();
        }
        let mut k = 0;
        g.bench_function(name, |b| {
            b.iter(|| {
                black_box(pipe.process_gray(&frames[k % frames.len()]).unwrap().tracks.len());
                k += 1;
            })
        });
    }
    let mut base = OpencvBaseline::new(&AblParams::exact(), 40, TrackerConfig::default()).unwrap();
    for m in mats {
        base.process(m).unwrap();
    }
    let mut k = 0;
    g.bench_function("baseline_opencv_loop", |b| {
        b.iter(|| {
            black_box(base.process(&mats[k % mats.len()]).unwrap());
            k += 1;
        })
    });
    g.finish();
}

fn omni(c: &mut Criterion) {
    // The figures `hybridcam bench omni --json` prints, for both ABL modes.
    for abl in [AblParams::exact(), AblParams::site()] {
        let opts = hybridcam::omni::bench::BenchOptions { frames: 3000, abl, video: None, model: None };
        match hybridcam::omni::bench::run(&opts) {
            Ok(r) => eprintln!("bench::run {}", serde_json::to_string(&r).unwrap_or_default()),
            Err(e) => eprintln!("bench::run failed: {e}"),
        }
    }
    let frames = frames();
    let mats = to_mats(&frames).unwrap();
    bench_abl(c, &frames, &mats);
    let masks = raw_masks(&frames);
    let blobs = bench_blobs(c, &masks);
    bench_knn_tracker(c, &blobs);
    bench_loop(c, &frames, &mats);
}

criterion_group!(benches, omni);
criterion_main!(benches);
