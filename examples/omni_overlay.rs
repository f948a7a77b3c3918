//! Renders the simulated site, runs the omni loop, and writes PNGs of chosen frames with the
//! ground-truth boxes (green) and the confirmed tracks (red; coasting ones orange) drawn on the
//! frame, next to the cleaned mask — for looking at what the loop does.
//!
//! `cargo run --release --example omni_overlay -- MODEL OUT_DIR FRAME [FRAME…]` (the scenario's
//! seed, or the one in the environment variable `SEED`)

use hybridcam::classify::knn::KnnModel;
use hybridcam::geom::Rect;
use hybridcam::image::BgrImage;
use hybridcam::lockstep::omni_config_for;
use hybridcam::omni::pipeline::OmniPipeline;
use hybridcam::sim::scenario::Scenario;
use hybridcam::sim::Simulator;
use hybridcam::track::tracker::TrackState;
use std::path::Path;

fn draw(img: &mut BgrImage, r: &Rect, c: [u8; 3]) {
    let (x0, y0) = (r.x.max(0.0) as usize, r.y.max(0.0) as usize);
    let x1 = (r.right().ceil() as usize).min(img.width).saturating_sub(1);
    let y1 = (r.bottom().ceil() as usize).min(img.height).saturating_sub(1);
    for x in x0..=x1.max(x0) {
        for y in [y0, y1] {
            if x < img.width && y < img.height {
                img.set(x, y, c);
            }
        }
    }
    for y in y0..=y1.max(y0) {
        for x in [x0, x1] {
            if x < img.width && y < img.height {
                img.set(x, y, c);
            }
        }
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 4 {
        return Err("usage: omni_overlay MODEL OUT_DIR FRAME [FRAME…]".into());
    }
    let model = KnnModel::load(Path::new(&args[1]))?;
    let out = Path::new(&args[2]);
    std::fs::create_dir_all(out)?;
    let frames: Vec<u64> = args[3..].iter().map(|a| a.parse()).collect::<Result<_, _>>()?;
    let last = *frames.iter().max().unwrap_or(&0);
    let seed = std::env::var("SEED").ok().map(|s| s.parse()).transpose()?;
    let scenario = Scenario::load(&Scenario::default_path(), seed, &[])?;
    let mut sim = Simulator::new(scenario)?;
    let mut pipeline = OmniPipeline::new(omni_config_for(&sim), &model)?;
    let (w, h) = (sim.scenario().omni.width as usize, sim.scenario().omni.height as usize);
    let mut frame = BgrImage::new(w, h);
    for i in 0..=last {
        sim.render_omni(&mut frame);
        let tracks = pipeline.process_bgr(&frame)?.tracks.clone();
        if frames.contains(&i) {
            let mut sheet = BgrImage::new(2 * w, h);
            let mask = pipeline.cleaned_mask();
            for y in 0..h {
                for x in 0..w {
                    sheet.set(x, y, frame.get(x, y));
                    let m = mask.get(x, y);
                    sheet.set(w + x, y, [m, m, m]);
                }
            }
            for o in sim.truth().objects {
                if let Some(b) = o.omni_bbox {
                    let c = if o.visible_fraction >= 0.3 { [0, 255, 0] } else { [0, 110, 0] };
                    draw(&mut sheet, &b, c);
                    draw(&mut sheet, &Rect::new(b.x + w as f64, b.y, b.w, b.h), c);
                }
            }
            for t in tracks.iter().filter(|t| t.state != TrackState::Tentative) {
                let c = if t.state == TrackState::Confirmed { [0, 0, 255] } else { [0, 140, 255] };
                draw(&mut sheet, &t.bbox, c);
                draw(&mut sheet, &Rect::new(t.bbox.x + w as f64, t.bbox.y, t.bbox.w, t.bbox.h), c);
            }
            let path = out.join(format!("overlay_{i:05}.png"));
            hybridcam::video::write_bgr(&path, &sheet)?;
            eprintln!("wrote {}", path.display());
        }
        sim.step();
    }
    Ok(())
}
