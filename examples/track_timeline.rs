//! Which objects did an omni track follow, and when? Runs the simulated site through the omni
//! loop and prints, for the chosen tracks, the track's events (region entry, omni class, split,
//! loss) and the stretches of frames it spent on one ground-truth object (best IoU ≥ 0.5, or
//! `-` for none) inside or outside the classification region — the quickest way to see an
//! identity switch behind a wrong hybrid answer (`hybrid_diag` names the object and its track).
//!
//! `cargo run --release --example track_timeline -- SECONDS SEED TRACK_ID… [KEY=VALUE…] [--frames]`
//! (`KEY=VALUE`: scenario keys; `--frames`: one line per frame with the track's box and every
//! object it overlaps).

use hybridcam::classify::knn::KnnModel;
use hybridcam::image::BgrImage;
use hybridcam::lockstep::omni_config_for;
use hybridcam::omni::pipeline::{OmniEvent, OmniPipeline};
use hybridcam::sim::scenario::Scenario;
use hybridcam::sim::Simulator;
use std::collections::BTreeMap;
use std::path::Path;

/// IoU at which a track box counts as on an object (that of omni scoring).
const ON_OBJECT_IOU: f64 = 0.5;

/// A run of frames of one track on one object, in or out of the region.
struct Stretch {
    from_s: f64,
    to_s: f64,
    object: Option<u32>,
    in_region: bool,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let per_frame = args.iter().any(|a| a == "--frames");
    // KEY=VALUE arguments are scenario keys (e.g. the sparse traffic rates of `make eval-sparse`).
    let sets: Vec<String> = args.iter().filter(|a| a.contains('=')).cloned().collect();
    let rest: Vec<&String> = args.iter().filter(|a| *a != "--frames" && !a.contains('=')).collect();
    let [seconds, seed, ids @ ..] = &rest[..] else { return Err("usage: track_timeline SECONDS SEED TRACK_ID… [KEY=VALUE…] [--frames]".into()) };
    let (seconds, seed): (f64, u64) = (seconds.parse()?, seed.parse()?);
    let ids: Vec<u64> = ids.iter().map(|a| a.parse()).collect::<Result<_, _>>()?;
    if ids.is_empty() {
        return Err("name at least one track id".into());
    }
    let model = KnnModel::load(Path::new("training/models/knn.json"))?;
    let mut sim = Simulator::new(Scenario::load(&Scenario::default_path(), Some(seed), &sets)?)?;
    let mut pipeline = OmniPipeline::new(omni_config_for(&sim), &model)?;
    let (w, h) = (sim.scenario().omni.width as usize, sim.scenario().omni.height as usize);
    let mut frame = BgrImage::new(w, h);
    let mut stretches: BTreeMap<u64, Vec<Stretch>> = BTreeMap::new();
    for _ in 0..(seconds * sim.fps()).round() as u64 {
        let t = sim.time_s();
        sim.render_omni(&mut frame);
        let out = pipeline.process_bgr(&frame)?.clone();
        let truth = sim.truth();
        sim.step();
        for e in &out.events {
            let id = match e {
                OmniEvent::EnteredRegion { track_id, .. } | OmniEvent::Classified { track_id, .. } | OmniEvent::Lost { track_id, .. } | OmniEvent::Split { track_id, .. } => *track_id,
            };
            if ids.contains(&id) {
                println!("{t:7.2} track {id} {e:?}");
            }
        }
        for tr in out.tracks.iter().filter(|tr| ids.contains(&tr.id)) {
            let mut overlaps: Vec<(u32, f64, String)> = truth.objects.iter().filter_map(|o| o.omni_bbox.map(|b| (o.id, b.iou(&tr.bbox), format!("{:?}", o.class)))).filter(|x| x.1 > 0.0).collect();
            overlaps.sort_by(|a, b| b.1.total_cmp(&a.1));
            let object = overlaps.first().filter(|o| o.1 >= ON_OBJECT_IOU).map(|o| o.0);
            if per_frame {
                let ov: Vec<String> = overlaps.iter().map(|(i, u, c)| format!("{i}:{c}:{u:.2}")).collect();
                let b = tr.bbox;
                println!("{t:7.2} track {} {:?} region {} box {:.0},{:.0} {:.0}x{:.0} votes {:?} | {}", tr.id, tr.state, tr.in_region as u8, b.x, b.y, b.w, b.h, tr.votes, ov.join(" "));
            }
            let list = stretches.entry(tr.id).or_default();
            match list.last_mut() {
                Some(s) if s.object == object && s.in_region == tr.in_region => s.to_s = t,
                _ => list.push(Stretch { from_s: t, to_s: t, object, in_region: tr.in_region }),
            }
        }
    }
    for (id, list) in &stretches {
        println!("track {id}:");
        for s in list {
            let object = s.object.map_or_else(|| "-".to_string(), |o| o.to_string());
            println!("  {:7.2} – {:7.2}  object {object:>4}  {}", s.from_s, s.to_s, if s.in_region { "in the region" } else { "" });
        }
    }
    Ok(())
}
