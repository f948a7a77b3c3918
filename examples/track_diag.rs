//! Where do the omni tracker's errors come from? Runs the simulated site through the omni loop
//! and, scoring against the simulator's truth exactly as `hybridcam eval` does (same don't-care
//! rules, IoU ≥ 0.5), prints:
//! - the system's CLEAR MOT / ID figures, and those of the raw blobs scored as if each blob were a
//!   one-frame track (the detector's own FP/FN: what no tracker on these blobs can avoid);
//! - what the blobs are: per scorable gt box, whether one blob fits it (IoU ≥ 0.5), whether it is
//!   merged with another object's box in one blob, or split into fragments;
//! - per missed gt box (FN) and per false-positive track box (FP), the reason class;
//! - per ID switch, what the object's blob looked like around that frame.
//!
//! `cargo run --release --example track_diag -- SECONDS SEED [--verbose] [KEY=VALUE…]`, the
//! key-values being tracker configuration fields in TOML (`share_blobs=false`, `max_misses=8`)
//! or `abl.threshold=20` / `abl.colour=false` for the background model.

use std::collections::HashMap;
use std::path::Path;

use hybridcam::classify::knn::KnnModel;
use hybridcam::eval::mot::{MotAccumulator, MotBox};
use hybridcam::geom::Rect;
use hybridcam::image::BgrImage;
use hybridcam::lockstep::omni_config_for;
use hybridcam::omni::pipeline::OmniPipeline;
use hybridcam::sim::scenario::Scenario;
use hybridcam::sim::Simulator;
use hybridcam::track::tracker::{Detection, TrackState, Tracker};

/// Share of `a` covered by `b`.
fn covered(a: &Rect, b: &Rect) -> f64 {
    a.intersection_area(b) / a.area().max(1e-9)
}

#[derive(Default, Debug)]
struct Counts {
    splits_on_switch: u64,
    splits_same_object: u64,
    splits_unknown: u64,
    gt_boxes: u64,
    gt_one_blob: u64,
    gt_merged: u64,
    gt_fragmented: u64,
    gt_no_blob: u64,
    fn_with_good_blob: u64,
    fn_merged: u64,
    fn_fragmented: u64,
    fn_no_blob: u64,
    fn_other: u64,
    fp_coasting: u64,
    fp_merged_blob: u64,
    fp_fragment: u64,
    fp_orphan_blob: u64,
    fp_good_blob_other: u64,
    fp_bad_box: u64,
    sw_merged_recent: u64,
    sw_after_gap: u64,
    sw_other: u64,
    /// Fragmented gt boxes: how many fragments, and whether their union box fits (IoU ≥ 0.5).
    frag_single: u64,
    frag_multi: u64,
    frag_union_fits: u64,
    /// Merged gt boxes by class.
    merged_by_class: [u64; 4],
    frag_by_class: [u64; 4],
    none_by_class: [u64; 4],
    boxes_by_class: [u64; 4],
    /// Fragmented / merged gt boxes whose object had a fitting blob within the 5 frames before.
    frag_recent_good: u64,
    merged_recent_good: u64,
    none_recent_good: u64,
    /// Matched confirmed tracks whose box differs from their blob's (box model / fragments):
    /// [grown, shrunk] × [better, same, worse] IoU with the best-fitting gt box than the blob's.
    corrections: [[u64; 3]; 2],
    /// Track-frames spent sharing a blob.
    shared_frames: u64,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        return Err("usage: track_diag SECONDS SEED [--verbose]".into());
    }
    let seconds: f64 = args[1].parse()?;
    let seed: u64 = args[2].parse()?;
    let verbose = args.iter().any(|a| a == "--verbose");
    let model = KnnModel::load(Path::new("training/models/knn.json"))?;
    let scenario = Scenario::load(&Scenario::default_path(), Some(seed), &[])?;
    let mut sim = Simulator::new(scenario)?;
    let mut cfg = omni_config_for(&sim);
    // `abl.threshold=…`, `abl.colour=…` set the background model; the rest the tracker.
    for a in args[3..].iter().filter_map(|a| a.strip_prefix("abl.")) {
        match a.split_once('=') {
            Some(("threshold", v)) => cfg.abl.threshold = v.parse()?,
            Some(("colour", v)) => cfg.abl.colour = v.parse()?,
            _ => return Err(format!("unknown ABL override {a:?}").into()),
        }
    }
    let overrides: Vec<&str> = args[3..].iter().filter(|a| a.contains('=') && !a.starts_with("abl.")).map(|a| a.as_str()).collect();
    cfg.tracker = toml::from_str(&overrides.join("\n"))?;
    let min_pixels = cfg.cleanup.min_area * 3 / 2;
    let mut pipeline = OmniPipeline::new(cfg, &model)?;
    // The same tracker fed the same blobs, for what the pipeline's tracks do not say.
    let mut shadow = Tracker::new(cfg.tracker)?;
    let (w, h) = (
        sim.scenario().omni.width as usize,
        sim.scenario().omni.height as usize,
    );
    let mut frame = BgrImage::new(w, h);
    let frames = (seconds * sim.fps()).round() as u64;
    let warmup = (2.0 * sim.fps()).round() as u64;

    let mut sys = MotAccumulator::new();
    let mut det = MotAccumulator::new();
    let mut c = Counts::default();
    // gt id → frames since it was last in a merged blob / last matched.
    let mut last_merged: HashMap<u64, u64> = HashMap::new();
    let mut last_match: HashMap<u64, (u64, u64)> = HashMap::new(); // gt → (frame, hyp)
    let mut next_det_id = 1u64;
    let mut last_good: HashMap<u64, u64> = HashMap::new();
    let mut gt_history: HashMap<u64, Vec<Option<u64>>> = HashMap::new();
    let best_gt = |truth: &hybridcam::sim::truth::FrameTruth, b: &Rect| {
        truth.objects.iter().filter_map(|o| o.omni_bbox.map(|g| (o.id as u64, g.iou(b)))).filter(|x| x.1 >= 0.3).max_by(|a, b| a.1.total_cmp(&b.1)).map(|x| x.0)
    };
    let mut splits_log: Vec<(u64, Option<u64>, Option<u64>)> = Vec::new(); // frame, before, now
    for i in 0..frames {
        sim.render_omni(&mut frame);
        let out = pipeline.process_bgr(&frame)?.clone();
        let truth = sim.truth();
        sim.step();
        if i < warmup {
            continue;
        }
        let blobs: Vec<Rect> = pipeline.blobs().iter().map(|b| b.bbox).collect();
        let dets: Vec<Detection> = pipeline.blobs().iter().enumerate().map(|(k, b)| Detection::from_blob(b, k)).collect();
        let su = shadow.update(&dets);
        c.shared_frames += su.tracks.iter().filter(|r| r.shared_detection.is_some()).count() as u64;
        // Splits (`split_on_reversal`): was the split track on another object before its turn
        // than the detection it ended on? Before = the object it overlapped most over the frames
        // ahead of the check's windows.
        for id in &su.split {
            let before = gt_history.get(&id.lost).and_then(|h| {
                let mut n: HashMap<u64, usize> = HashMap::new();
                for g in h.iter().take(h.len().saturating_sub(36)).flatten() {
                    *n.entry(*g).or_default() += 1;
                }
                n.into_iter().max_by_key(|x| x.1).map(|x| x.0)
            });
            let now = su.tracks.iter().find(|t| t.age == 1 && t.detection.is_some()).and_then(|t| best_gt(&truth, &t.bbox));
            splits_log.push((i, before, now));
            match (before, now) {
                (Some(a), Some(b)) if a != b => c.splits_on_switch += 1,
                (Some(_), Some(_)) => c.splits_same_object += 1,
                _ => c.splits_unknown += 1,
            }
        }
        for t in &su.tracks {
            let h = gt_history.entry(t.id).or_default();
            h.push(best_gt(&truth, &t.bbox));
            if h.len() > 120 {
                h.remove(0);
            }
        }
        let gt: Vec<MotBox> = truth
            .objects
            .iter()
            .filter_map(|o| {
                let b = o.omni_bbox?;
                let dc = o.visible_fraction < 0.3 || b.area() < 40.0 || o.omni_pixels < min_pixels;
                Some(MotBox {
                    id: o.id as u64,
                    rect: b,
                    dont_care: dc,
                })
            })
            .collect();
        let tracks: Vec<_> = out
            .tracks
            .iter()
            .filter(|t| t.state != TrackState::Tentative)
            .collect();
        let hyp: Vec<MotBox> = tracks.iter().map(|t| MotBox::new(t.id, t.bbox)).collect();
        sys.add_numbered_frame(i, &gt, &hyp)?;
        let dets: Vec<MotBox> = blobs
            .iter()
            .map(|b| {
                next_det_id += 1;
                MotBox::new(next_det_id, *b)
            })
            .collect();
        det.add_numbered_frame(i, &gt, &dets)?;

        // Blob ↔ gt relations (all gts, don't care included: a hidden object still merges).
        let all_gt: Vec<&MotBox> = gt.iter().collect();
        let merged_blob =
            |b: &Rect| all_gt.iter().filter(|g| covered(&g.rect, b) >= 0.5).count() >= 2;
        let mut gt_kind: HashMap<u64, &'static str> = HashMap::new();
        for g in gt.iter().filter(|g| !g.dont_care) {
            c.gt_boxes += 1;
            let good = blobs.iter().any(|b| b.iou(&g.rect) >= 0.5);
            let merged = blobs
                .iter()
                .any(|b| covered(&g.rect, b) >= 0.5 && merged_blob(b) && b.iou(&g.rect) < 0.5);
            let frags = blobs
                .iter()
                .filter(|b| covered(b, &g.rect) >= 0.6 && b.iou(&g.rect) < 0.5)
                .count();
            let cls = truth
                .objects
                .iter()
                .find(|o| o.id as u64 == g.id)
                .map_or(0, |o| o.class.index());
            c.boxes_by_class[cls] += 1;
            let kind = if good {
                c.gt_one_blob += 1;
                "good"
            } else if merged {
                c.gt_merged += 1;
                c.merged_by_class[cls] += 1;
                "merged"
            } else if frags >= 1 {
                c.gt_fragmented += 1;
                c.frag_by_class[cls] += 1;
                let fr: Vec<&Rect> = blobs
                    .iter()
                    .filter(|b| covered(b, &g.rect) >= 0.6)
                    .collect();
                if fr.len() == 1 {
                    c.frag_single += 1
                } else {
                    c.frag_multi += 1
                }
                let u = fr.iter().fold(*fr[0], |a, b| {
                    Rect::from_corners(
                        a.x.min(b.x),
                        a.y.min(b.y),
                        a.right().max(b.right()),
                        a.bottom().max(b.bottom()),
                    )
                });
                if u.iou(&g.rect) >= 0.5 {
                    c.frag_union_fits += 1
                }
                if verbose {
                    println!(
                        "fragment frame {i} gt {} class {cls} box {:?} fragments {:?}",
                        g.id, g.rect, fr
                    );
                }
                "fragmented"
            } else {
                c.gt_no_blob += 1;
                c.none_by_class[cls] += 1;
                "none"
            };
            if merged {
                last_merged.insert(g.id, i);
            }
            let recent_good = last_good.get(&g.id).is_some_and(|&f| i - f <= 5);
            match kind {
                "good" => {
                    last_good.insert(g.id, i);
                }
                "merged" if recent_good => c.merged_recent_good += 1,
                "fragmented" if recent_good => c.frag_recent_good += 1,
                "none" if recent_good => c.none_recent_good += 1,
                _ => {}
            }
            gt_kind.insert(g.id, kind);
        }
        let matches: HashMap<u64, u64> = sys.last_matches().iter().copied().collect();
        let matched_h: Vec<u64> = matches.values().copied().collect();
        for g in gt.iter().filter(|g| !g.dont_care) {
            match matches.get(&g.id) {
                None => match gt_kind[&g.id] {
                    "good" => c.fn_with_good_blob += 1,
                    "merged" => c.fn_merged += 1,
                    "fragmented" => c.fn_fragmented += 1,
                    "none" => c.fn_no_blob += 1,
                    _ => c.fn_other += 1,
                },
                Some(&hid) => {
                    if let Some(&(_, prev)) = last_match.get(&g.id) {
                        if prev != hid {
                            let recent = last_merged.get(&g.id).is_some_and(|&f| i - f <= 10);
                            let gap = last_match.get(&g.id).is_some_and(|&(f, _)| i - f > 1);
                            if recent {
                                c.sw_merged_recent += 1;
                            } else if gap {
                                c.sw_after_gap += 1;
                            } else {
                                c.sw_other += 1;
                            }
                            if verbose {
                                println!(
                                    "switch frame {i} gt {} {prev}→{hid} merged_recent={recent} gap={gap} kind={}",
                                    g.id, gt_kind[&g.id]
                                );
                            }
                        }
                    }
                    last_match.insert(g.id, (i, hid));
                }
            }
        }
        for t in tracks.iter().filter(|t| t.state == TrackState::Confirmed) {
            let Some(b) = t.blob.map(|k| blobs[k]) else { continue };
            if b == t.bbox {
                continue;
            }
            let best = |r: &Rect| gt.iter().map(|g| g.rect.iou(r)).fold(0.0, f64::max);
            let (bt, bb) = (best(&t.bbox), best(&b));
            let kind = if t.bbox.area() > b.area() { 0 } else { 1 };
            let q = if bt >= 0.5 && bb < 0.5 {
                0
            } else if (bt >= 0.5) == (bb >= 0.5) {
                1
            } else {
                2
            };
            c.corrections[kind][q] += 1;
        }
        // False positives: unmatched track boxes not on a don't-care box.
        for t in &tracks {
            if matched_h.contains(&t.id)
                || gt.iter().any(|g| g.dont_care && g.rect.iou(&t.bbox) >= 0.5)
            {
                continue;
            }
            let b = t.blob.map(|k| blobs[k]);
            match b {
                None => c.fp_coasting += 1,
                Some(b) if merged_blob(&b) => c.fp_merged_blob += 1,
                Some(b) if gt.iter().any(|g| b.iou(&g.rect) >= 0.5) => c.fp_good_blob_other += 1,
                Some(b) if gt.iter().any(|g| covered(&b, &g.rect) >= 0.6) => c.fp_fragment += 1,
                Some(b) if gt.iter().any(|g| covered(&g.rect, &b) >= 0.5) => c.fp_bad_box += 1,
                Some(_) => c.fp_orphan_blob += 1,
            }
        }
    }
    let s = sys.summary();
    let d = det.summary();
    println!(
        "system: MOTA {:.3} IDF1 {:.3} IDSW {} frag {} FP {} FN {}",
        s.mota, s.idf1, s.id_switches, s.fragmentations, s.fp, s.fn_
    );
    println!(
        "blobs as tracks: FP {} FN {} (MOTP {:.3})",
        d.fp, d.fn_, d.motp
    );
    println!("{c:#?}");
    // Splits on a switch that pair up: two tracks that swapped objects head-on (each one's
    // object before its turn is the other's after).
    let on_switch: Vec<_> = splits_log.iter().filter_map(|&(f, b, n)| Some((f, b?, n?))).filter(|x| x.1 != x.2).collect();
    let swaps = on_switch
        .iter()
        .enumerate()
        .filter(|(k, a)| on_switch.iter().skip(k + 1).any(|b| b.0.abs_diff(a.0) <= 24 && a.1 == b.2 && a.2 == b.1))
        .count();
    println!("splits on a switch: {}, swapped pairs among them: {swaps}", on_switch.len());
    Ok(())
}
