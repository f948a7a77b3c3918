//! The PTZ loop per frame on simulated 1024x768 PTZ frames (`hybridcam::ptz::bench`): MOG2 alone
//! and the whole MOG2 → blob → crop → HOG → SVM frame, ours (MOG2 on the 4x-shrunk frame, with
//! and without the mask closing) against the full-resolution baseline in the same run. HOG, SVM
//! predict and SVM training per stage are in `benches/classify.rs`.
//!
//! `cargo bench --bench ptz` (set CARGO_TARGET_DIR as usual).

use criterion::{criterion_group, criterion_main, Criterion};
use hybridcam::classify::svm::PtzClassifier;
use hybridcam::ptz::bench::{ping_pong, ptz_frames, PtzFrameLoop};
use hybridcam::ptz::foreground::{ForegroundParams, PtzForeground};
use hybridcam::sim::scenario::Scenario;
use hybridcam::video::{Codec, FfmpegWriter, VideoFileWriter};
use std::path::Path;

fn ptz(c: &mut Criterion) {
    opencv::core::set_num_threads(1).unwrap();
    let sc = Scenario::load(&Scenario::default_path(), Some(201), &[]).unwrap();
    let frames = ptz_frames(sc, 16, 5.0).unwrap();
    let models = PtzClassifier::load_dir(&Path::new(env!("CARGO_MANIFEST_DIR")).join("training/models")).unwrap();
    let ours = ForegroundParams::default();
    let mut g = c.benchmark_group("ptz_loop_1024x768");
    g.sample_size(30);
    // The mask closing's cost: ours without it.
    let variants = [("ours_downscale4", ours), ("ours_no_closing", ForegroundParams { close_px: 0.0, ..ours }), ("baseline_full_res", ForegroundParams { downscale: 1, ..ours })];
    for (name, p) in variants {
        let mut fg = PtzForeground::new(p).unwrap();
        let mut k = 0;
        g.bench_function(format!("mog2_{name}"), |b| {
            b.iter(|| {
                k += 1;
                fg.feed(&frames[ping_pong(k, frames.len())], false).unwrap()
            })
        });
        let mut lp = PtzFrameLoop::new(p, &models).unwrap();
        let mut k = 0;
        g.bench_function(format!("frame_{name}"), |b| {
            b.iter(|| {
                k += 1;
                lp.process(&frames[ping_pong(k, frames.len())]).unwrap()
            })
        });
    }
    g.finish();

    // Recording a followed target: one 1024x768 frame into the clip. ffmpeg (x264 ultrafast,
    // what the recorder uses; a child process, so its own threads) beside OpenCV's writers in the
    // same run: H.264 (the fallback without ffmpeg), VP8 and Motion-JPEG. The recorder runs on its
    // own thread, so this bounds the frame rate a clip keeps without dropping frames.
    let dir = tempfile::tempdir().unwrap();
    let mut g = c.benchmark_group("record_1024x768");
    g.sample_size(20);
    let f0 = &frames[0];
    let ffmpeg = Path::new("ffmpeg");
    if FfmpegWriter::available(ffmpeg) {
        let mut w = FfmpegWriter::create(ffmpeg, &dir.path().join("bench_ffmpeg.mp4"), f0.width, f0.height, 25.0).unwrap();
        let mut k = 0;
        g.bench_function("ffmpeg_x264_ultrafast", |b| {
            b.iter(|| {
                k += 1;
                w.write(&frames[ping_pong(k, frames.len())]).unwrap()
            })
        });
        w.finish().unwrap();
    }
    for codec in [Codec::H264, Codec::Vp8, Codec::Mjpg] {
        let path = dir.path().join(format!("bench.{}", codec.extension()));
        let mut w = VideoFileWriter::create(&path, f0.width, f0.height, 25.0, codec).unwrap();
        let mut k = 0;
        g.bench_function(format!("opencv_{codec:?}").to_lowercase(), |b| {
            b.iter(|| {
                k += 1;
                w.write(&frames[ping_pong(k, frames.len())]).unwrap()
            })
        });
        w.finish().unwrap();
    }
    g.finish();
    crop(c, &frames, &models);
}

/// Crop → both HOGs → both SVMs for one blob: the fused crop straight from the colour frame
/// (`WindowCropper`, what the loop uses) against the previous path as baseline ("ours": grey copy
/// of the crops' region, OpenCV pad + resize, our HOG), OpenCV's HOG, and converting the whole
/// 1024x768 frame to grey first; then per window (crop + HOG + SVM, crop alone, HOG alone), and
/// both windows for a pedestrian 90x220 and a car 300x140 box.
fn crop(c: &mut Criterion, frames: &[hybridcam::image::BgrImage], models: &PtzClassifier) {
    use hybridcam::classify::crop_fast::WindowCropper;
    use hybridcam::classify::hog::{crop_window_mat, enlarge_to_aspect, gray_crop, gray_mat, HogBackend};
    use hybridcam::classify::svm::{PtzExtractors, PtzRoute};
    use hybridcam::geom::Rect;
    use hybridcam::ptz::foreground::ForegroundResult;
    let mut fg = PtzForeground::new(ForegroundParams::default()).unwrap();
    let (frame, bbox) = frames
        .iter()
        .chain(frames.iter())
        .find_map(|f| match fg.feed(f, false).unwrap() {
            ForegroundResult::Ready { blob: Some(b) } => Some((f, b.bbox)),
            _ => None,
        })
        .expect("a blob in the bench frames");
    let routes = [PtzRoute::PedestrianMotorcycle, PtzRoute::CarVan];
    let windows = routes.map(|r| r.window());
    let enlarged = windows.map(|w| enlarge_to_aspect(bbox, w.aspect_w_over_h())).map(|r| (r.width, r.height));
    eprintln!("crop bench: blob box {:.1}x{:.1} in a {}x{} frame, enlarged to {enlarged:?}", bbox.w, bbox.h, frame.width, frame.height);
    let backends = [("ours", HogBackend::Ours), ("baseline_opencv_hog", HogBackend::OpenCv)];
    let mut g = c.benchmark_group("crop_hog_svm");
    let mut buf = hybridcam::image::GrayImage::new(0, 0);
    let mut fused = PtzExtractors::new().unwrap();
    g.bench_function("fused_crop", |b| b.iter(|| routes.map(|r| models.svm(r).predict(&fused.extract_bgr(r, frame, bbox).unwrap()).unwrap().0)));
    for (name, backend) in backends {
        let mut ex = PtzExtractors::with_backend(backend).unwrap();
        g.bench_function(name, |b| {
            b.iter(|| {
                let local = gray_crop(frame, bbox, &windows, &mut buf).unwrap();
                let m = gray_mat(&buf).unwrap();
                routes.map(|r| models.svm(r).predict(&ex.for_route(r).extract_mat(&m, local).unwrap()).unwrap().0)
            })
        });
    }
    let mut ex = PtzExtractors::new().unwrap();
    g.bench_function("baseline_grey_whole_frame", |b| {
        b.iter(|| {
            let full = frame.to_gray();
            let m = gray_mat(&full).unwrap();
            routes.map(|r| models.svm(r).predict(&ex.for_route(r).extract_mat(&m, bbox).unwrap()).unwrap().0)
        })
    });
    g.finish();

    let mut cropper = WindowCropper::new();
    let mut g = c.benchmark_group("crop_hog_svm_per_window");
    for r in routes {
        let (w, h) = r.window().size();
        let local = gray_crop(frame, bbox, &[r.window()], &mut buf).unwrap();
        let m = gray_mat(&buf).unwrap();
        let win = crop_window_mat(&m, local, r.window()).unwrap();
        g.bench_function(format!("{w}x{h}_crop_hog_svm_fused"), |b| b.iter(|| models.svm(r).predict(&fused.extract_bgr(r, frame, bbox).unwrap()).unwrap().0));
        g.bench_function(format!("{w}x{h}_crop_only_fused"), |b| b.iter(|| cropper.crop(frame, bbox, r.window()).unwrap()[0]));
        g.bench_function(format!("{w}x{h}_crop_only_ours"), |b| {
            b.iter(|| {
                let local = gray_crop(frame, bbox, &[r.window()], &mut buf).unwrap();
                crop_window_mat(&gray_mat(&buf).unwrap(), local, r.window()).unwrap()
            })
        });
        for (name, backend) in backends {
            let mut ex = PtzExtractors::with_backend(backend).unwrap();
            g.bench_function(format!("{w}x{h}_crop_hog_svm_{name}"), |b| {
                b.iter(|| {
                    let local = gray_crop(frame, bbox, &[r.window()], &mut buf).unwrap();
                    let m = gray_mat(&buf).unwrap();
                    models.svm(r).predict(&ex.for_route(r).extract_mat(&m, local).unwrap()).unwrap().0
                })
            });
            g.bench_function(format!("{w}x{h}_hog_only_{name}"), |b| b.iter(|| ex.for_route(r).compute_window(&win).unwrap()));
        }
    }
    g.finish();

    // Larger boxes than the bench scene's blob, as a zoomed PTZ sees them in 1024x768.
    let mut g = c.benchmark_group("crop_hog_svm_boxes");
    let mut ex = PtzExtractors::new().unwrap();
    for (name, bx) in [("pedestrian_90x220", Rect::new(480.0, 300.0, 90.0, 220.0)), ("car_300x140", Rect::new(360.0, 330.0, 300.0, 140.0))] {
        g.bench_function(format!("{name}_fused"), |b| b.iter(|| routes.map(|r| models.svm(r).predict(&fused.extract_bgr(r, frame, bx).unwrap()).unwrap().0)));
        g.bench_function(format!("{name}_ours"), |b| {
            b.iter(|| {
                let local = gray_crop(frame, bx, &windows, &mut buf).unwrap();
                let m = gray_mat(&buf).unwrap();
                routes.map(|r| models.svm(r).predict(&ex.for_route(r).extract_mat(&m, local).unwrap()).unwrap().0)
            })
        });
        for r in routes {
            let (w, h) = r.window().size();
            g.bench_function(format!("{name}_{w}x{h}_crop_only_fused"), |b| b.iter(|| cropper.crop(frame, bx, r.window()).unwrap()[0]));
            g.bench_function(format!("{name}_{w}x{h}_crop_only_ours"), |b| {
                b.iter(|| {
                    let local = gray_crop(frame, bx, &[r.window()], &mut buf).unwrap();
                    crop_window_mat(&gray_mat(&buf).unwrap(), local, r.window()).unwrap()
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, ptz);
criterion_main!(benches);
