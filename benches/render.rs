//! Rendering speed of the simulated site: one omni frame and one PTZ frame of the busy default
//! scene, single-threaded. The issue asks for omni ≥ 200 fps and PTZ ≥ 60 fps; the baseline in
//! the same run is a plain copy of one frame buffer of each size (memory bandwidth of this
//! machine), so figures can be compared across machines as ratios.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use hybridcam::driver::PtzPose;
use hybridcam::image::BgrImage;
use hybridcam::sim::scenario::Scenario;
use hybridcam::sim::Simulator;

fn busy_sim() -> Simulator {
    let scenario = match Scenario::load(&Scenario::default_path(), Some(1), &[]) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    };
    let mut sim = match Simulator::new(scenario) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    };
    for _ in 0..50 {
        sim.step();
    }
    sim
}

fn render(c: &mut Criterion) {
    let mut sim = busy_sim();
    eprintln!("objects on site: {}", sim.objects().len());
    let mut g = c.benchmark_group("sim_render");
    let (mut omni, mut ptz) = (BgrImage::new(528, 480), BgrImage::new(1024, 768));
    let src_o = BgrImage::new(528, 480);
    let src_p = BgrImage::new(1024, 768);
    g.bench_function("baseline_copy_omni_frame", |b| b.iter(|| omni.data.copy_from_slice(black_box(&src_o.data))));
    g.bench_function("baseline_copy_ptz_frame", |b| b.iter(|| ptz.data.copy_from_slice(black_box(&src_p.data))));
    g.bench_function("omni_frame", |b| b.iter(|| sim.render_omni(&mut omni)));
    let home = sim.ptz_home();
    g.bench_function("ptz_frame_home_still", |b| b.iter(|| sim.render_ptz(home, home, &mut ptz)));
    // Zoomed onto the near lanes: objects cover much of the frame.
    let zoomed = PtzPose::new(-20.0, -25.0, 3.0);
    g.bench_function("ptz_frame_zoom3_still", |b| b.iter(|| sim.render_ptz(zoomed, zoomed, &mut ptz)));
    // A moving camera: new pose every frame (background re-traced) plus motion blur.
    let mut k = 0.0;
    g.bench_function("ptz_frame_panning_120deg_s", |b| {
        b.iter(|| {
            k += 1.0;
            let mid = -20.0 + (k % 100.0) * 0.1;
            sim.render_ptz(PtzPose::new(mid - 1.2, -19.0, 1.0), PtzPose::new(mid + 1.2, -19.0, 1.0), &mut ptz)
        })
    });
    g.bench_function("step_world", |b| b.iter(|| sim.step()));
    g.finish();
}

criterion_group!(benches, render);
criterion_main!(benches);
