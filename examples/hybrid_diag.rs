//! Runs the hybrid evaluation and prints, per crossing object, its three answers and the PTZ
//! diagnosis (schedule events, still frames, frames the object was in view, blob vs true box) as
//! JSON lines, then a summary — for finding out why an object got no or a wrong PTZ vote.
//!
//! `cargo run --release --example hybrid_diag -- SECONDS SEED [MODELS_DIR] [KEY=VALUE…]`
//! (`loop.NAME=VALUE` PTZ-loop settings, `tracker.share_blobs` / `tracker.box_model` /
//! `tracker.split_off` / `tracker.split=RECENT,OLDER,COS,MIN_SPEED_PX` / `tracker.merge_off` /
//! `tracker.merge=ONSET,GAP,SIZE,SPEED` / `tracker.merge_frames=N` / `tracker.split_speed_ratio=R` / `tracker.split_speed_up_ratio=R` / `tracker.max_misses=N` /
//! `tracker.gate_size=FACTOR,MIN_PX` /
//! `abl.colour` omni switches, anything else a scenario key; `KNN=FILE` in the environment for a
//! kNN model trained for another background model; `DUMP=TRACK:DIR` writes every PTZ frame with
//! a vote for that track, the voting blob, every foreground blob and the true boxes drawn on it,
//! named by frame number and time; `DUMPT=T0:T1` with it also writes every frame between T0 and
//! T1 s, voted or not).

use hybridcam::classify::knn::KnnModel;
use hybridcam::classify::svm::PtzClassifier;
use hybridcam::lockstep::hybrid_eval::{evaluate_hybrid, HybridEvalParams};
use hybridcam::mapping::lut::Lut;
use hybridcam::sim::scenario::Scenario;
use std::path::Path;

/// `loop.NAME=VALUE`: one PTZ loop or scheduler setting, for trying policies without a rebuild.
fn tweak(p: &mut HybridEvalParams, arg: &str) -> Result<(), Box<dyn std::error::Error>> {
    let (k, v) = arg.trim_start_matches("loop.").split_once('=').ok_or("loop.NAME=VALUE")?;
    let f = || v.parse::<f64>();
    let c = &mut p.ptz;
    match k {
        "classify_unseen_frames" => c.classify_unseen_frames = v.parse()?,
        "min_votes" => c.min_votes = v.parse()?,
        "max_votes" => c.max_votes = v.parse()?,
        "assoc_margin" => c.assoc_margin = f()?,
        "blob_gone_frames" => c.blob_gone_frames = v.parse()?,
        "classify_zoom_factor" => c.classify_zoom_factor = f()?,
        "classify_hold_zoom_ratio" => c.classify_hold_zoom_ratio = if v == "none" { None } else { Some(f()?) },
        "classify_fill" => c.classify_fill = f()?,
        "classify_aim_on_path" => c.classify_aim_on_path = v.parse()?,
        "classify_hold_middle" => c.classify_hold_middle = f()?,
        "classify_entry_margin_s" => c.classify_entry_margin_s = if v == "none" { None } else { Some(f()?) },
        "classify_max_s" => c.scheduler.classify_max_s = f()?,
        "classify_max_wait_s" => c.scheduler.classify_max_wait_s = f()?,
        "classify_max_queue" => c.scheduler.classify_max_queue = v.parse()?,
        "classify_enabled" => c.scheduler.classify_enabled = v.parse()?,
        "follow_early_votes" => c.scheduler.follow_early_votes = v.parse()?,
        "follow_nearest_first" => c.scheduler.follow_nearest_first = v.parse()?,
        "follow_handover_s" => c.scheduler.follow_handover_s = f()?,
        "follow_handover_min_cos" => c.scheduler.follow_handover_min_cos = f()?,
        "split_successor_jobs" => c.scheduler.split_successor_jobs = serde_json::from_value(serde_json::Value::String(v.into()))?,
        "follow_handover_radius_px" => c.scheduler.follow_handover_radius_px = f()?,
        "follow_turn_handover_s" => c.scheduler.follow_turn_handover_s = f()?,
        "classify_order" => c.scheduler.classify_order = serde_json::from_value(serde_json::Value::String(v.into()))?,
        "follow_standby_s" => c.scheduler.follow_standby_s = f()?,
        "follow_standby_votes" => c.scheduler.follow_standby_votes = v.parse()?,
        "follow_standby_share" => c.scheduler.follow_standby_share = f()?,
        "vote_speed_ratio" => c.vote_speed_ratio = if v == "off" { None } else { Some(f()?) },
        "hybrid_by_group_votes" => c.hybrid_routing.by_group_votes = v.parse()?,
        "hybrid_min_omni_votes" => c.hybrid_routing.min_omni_votes = v.parse()?,
        "hybrid_omni_weight" => c.hybrid_routing.omni_weight = v.parse()?,
        "follow_pedestrian_max_speed_m_s" => c.follow_pedestrian_max_speed_m_s = f()?,
        "follow_speed_window" => c.follow_speed_window = v.parse()?,
        "follow_reversal_window" => c.follow_reversal_window = v.parse()?,
        "follow_velocity_window" => c.follow_velocity_window = v.parse()?,
        "follow_zoom" => p.follow_zoom = v.parse()?,
        "follow_acquire_share" => c.follow_acquire_share = if v == "off" { None } else { Some(f()?) },
        "follow_reversal_history" => c.follow_reversal_history = v.parse()?,
        "follow_reversal_cos" => c.follow_reversal_cos = f()?,
        "follow_reversal_min_speed_px" => c.follow_reversal_min_speed_px = f()?,
        "follow_reversal_prehistory" => c.follow_reversal_prehistory = v.parse()?,
        "target_class" => p.target_class = Some(v.parse()?),
        "lead" => p.lead = hybridcam::lockstep::hybrid_eval::lead_by_name(v)?,
        "warmup_frames" => p.foreground.warmup_frames = v.parse()?,
        "shadow_threshold" => p.foreground.shadow_threshold = f()?,
        "learning_rate" => p.foreground.learning_rate = f()?,
        "history" => p.foreground.history = v.parse()?,
        "var_threshold" => p.foreground.var_threshold = f()?,
        "close_px" => p.foreground.close_px = f()?,
        other => return Err(format!("unknown loop setting {other}").into()),
    }
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        return Err("usage: hybrid_diag SECONDS SEED [MODELS_DIR] [KEY=VALUE…]".into());
    }
    let seconds: f64 = args[1].parse()?;
    let seed: u64 = args[2].parse()?;
    let models_dir = args.get(3).map_or("training/models", |s| s.as_str());
    let (tweaks, rest): (Vec<String>, Vec<String>) = args.iter().skip(4).cloned().partition(|a| a.starts_with("loop."));
    let (tracker, sets): (Vec<String>, Vec<String>) = rest.into_iter().partition(|a| a.starts_with("tracker.") || a.starts_with("abl."));
    let sc = Scenario::load(&Scenario::default_path(), Some(seed), &sets)?;
    // A kNN model of another background model (e.g. colour) from the environment variable KNN.
    let knn_path = std::env::var("KNN").unwrap_or_else(|_| "training/models/knn.json".into());
    let knn = KnnModel::load(Path::new(&knn_path))?;
    let lut = Lut::load(Path::new("lut/default.json"))?;
    let models = PtzClassifier::load_dir(Path::new(models_dir))?;
    let mut p = HybridEvalParams::default();
    p.omni.seconds = seconds;
    for t in &tweaks {
        tweak(&mut p, t)?;
    }
    let mut omni = hybridcam::lockstep::omni_config_for(&hybridcam::sim::Simulator::new(sc.clone())?);
    for t in &tracker {
        match t.as_str() {
            "tracker.share_blobs" => omni.tracker.share_blobs = true,
            "tracker.box_model" => omni.tracker.box_model = true,
            "tracker.split_on_reversal" => omni.tracker.split_on_reversal = hybridcam::track::heading::HeadingCheck::SPLIT,
            "tracker.split_off" => omni.tracker.split_on_reversal = hybridcam::track::heading::HeadingCheck::OFF,
            "abl.colour" => omni.abl.colour = true,
            "tracker.merge_off" => omni.tracker.split_on_merge_exit = hybridcam::track::merge_exit::MergeCheck::OFF,
            other if other.starts_with("tracker.merge=") => {
                // ONSET,GAP,SIZE,SPEED
                let f: Vec<&str> = other.strip_prefix("tracker.merge=").unwrap_or_default().split(',').collect();
                let [o, g, z, v] = f[..] else { return Err("tracker.merge=ONSET,GAP,SIZE,SPEED".into()) };
                omni.tracker.split_on_merge_exit = hybridcam::track::merge_exit::MergeCheck { onset_area_ratio: o.parse()?, gap_frames: g.parse()?, size_ratio: z.parse()?, speed_ratio: v.parse()?, ..hybridcam::track::merge_exit::MergeCheck::SPLIT };
            }
            other if other.starts_with("tracker.merge_frames=") => {
                omni.tracker.split_on_merge_exit.max_merge_frames = other.strip_prefix("tracker.merge_frames=").unwrap_or_default().parse()?;
            }
            other if other.starts_with("tracker.gate_size=") => {
                let f: Vec<&str> = other.strip_prefix("tracker.gate_size=").unwrap_or_default().split(',').collect();
                let [k, m] = f[..] else { return Err("tracker.gate_size=FACTOR,MIN_PX".into()) };
                omni.tracker.gate_size_factor = k.parse()?;
                omni.tracker.gate_min_px = m.parse()?;
            }
            other if other.starts_with("tracker.max_misses=") => {
                omni.tracker.max_misses = other.strip_prefix("tracker.max_misses=").unwrap_or_default().parse()?;
            }
            other if other.starts_with("tracker.split_speed_up_ratio=") => {
                let v = other.strip_prefix("tracker.split_speed_up_ratio=").unwrap_or_default();
                omni.tracker.split_on_reversal.speed_up_ratio = v.parse()?;
            }
            other if other.starts_with("tracker.split_slow_down=") => {
                let f: Vec<&str> = other.strip_prefix("tracker.split_slow_down=").unwrap_or_default().split(',').collect();
                let [r, m] = f[..] else { return Err("tracker.split_slow_down=RATIO,MIN_OLDER_PX".into()) };
                omni.tracker.split_on_reversal.slow_down_ratio = r.parse()?;
                omni.tracker.split_on_reversal.slow_down_min_px = m.parse()?;
            }
            other if other.starts_with("tracker.split_speed_ratio=") => {
                let v = other.strip_prefix("tracker.split_speed_ratio=").unwrap_or_default();
                omni.tracker.split_on_reversal.speed_ratio = v.parse()?;
            }
            other => match other.strip_prefix("tracker.split=") {
                // RECENT,OLDER,COS,MIN_SPEED_PX
                Some(v) => {
                    let f: Vec<&str> = v.split(',').collect();
                    let [r, o, c, m] = f[..] else { return Err("tracker.split=RECENT,OLDER,COS,MIN_SPEED_PX".into()) };
                    omni.tracker.split_on_reversal = hybridcam::track::heading::HeadingCheck { recent: r.parse()?, older: o.parse()?, cos: c.parse()?, min_speed_px: m.parse()?, ..omni.tracker.split_on_reversal };
                }
                None => return Err(format!("unknown tracker switch {other}").into()),
            },
        }
    }
    // DUMP=TRACK:DIR writes every PTZ frame with a vote for that track (voting blob in green, or
    // blue when not counted; foreground blobs in cyan; true boxes in red), to look at what the
    // loop voted on.
    let dump = std::env::var("DUMP").ok().and_then(|d| d.split_once(':').map(|(t, dir)| (t.parse::<u64>(), dir.to_string())));
    // DUMPT=T0:T1 also writes every PTZ frame between T0 and T1 s (with DUMP).
    let window = match std::env::var("DUMPT") {
        Ok(w) => Some(w.split_once(':').and_then(|(a, b)| Some((a.parse::<f64>().ok()?, b.parse::<f64>().ok()?))).ok_or(format!("DUMPT={w}: want T0:T1 in seconds"))?),
        Err(_) => None,
    };
    let r = match dump {
        Some((Ok(track), dir)) => {
            std::fs::create_dir_all(&dir)?;
            let mut n = 0u32;
            hybridcam::lockstep::hybrid_eval::evaluate_hybrid_with(sc, &knn, Some(omni), &lut, &models, &p, |_, _| {}, |sim, frame, out, blobs| {
                let votes: Vec<_> = out.votes_cast.iter().filter(|v| v.track_id == track).collect();
                let in_window = window.is_some_and(|(a, b)| (a..=b).contains(&sim.time_s()));
                if votes.is_empty() && !in_window {
                    return Ok(());
                }
                let mut img = frame.clone();
                let mut rect = |b, c| hybridcam::sim::render::draw_rect(&mut img, b, c);
                for o in &sim.truth().objects {
                    if let Some(b) = o.ptz_bbox {
                        rect(b, [0, 0, 255]);
                    }
                }
                for b in blobs {
                    rect(b.bbox, [255, 255, 0]);
                }
                for v in &votes {
                    rect(v.bbox, if v.counted { [0, 255, 0] } else { [255, 0, 0] });
                }
                n += 1;
                if let Err(e) = hybridcam::video::write_bgr(Path::new(&format!("{dir}/{n:04}_{:.2}.png", sim.time_s())), &img) {
                    eprintln!("DUMP: {e}");
                }
                Ok(())
            })?
        }
        _ => evaluate_hybrid(sc, &knn, Some(omni), &lut, &models, &p, |_, _| {})?,
    };
    for o in &r.per_object {
        println!("{}", serde_json::to_string(o)?);
    }
    for (t, ev) in &r.other_tracks {
        println!("{}", serde_json::json!({ "other_track": t, "schedule": ev }));
    }
    let acc = |c: &hybridcam::eval::confusion::ConfusionReport| (c.accuracy, c.classified, c.total);
    eprintln!(
        "omni {:?} ptz_only {:?} wrong {} hybrid {:?} wrong {} system {:?} no_vote {} ptz_ms {:.2}",
        acc(&r.omni.classification),
        acc(&r.ptz_only.classification),
        r.ptz_only.wrong_svm,
        acc(&r.hybrid.classification),
        r.hybrid.wrong_svm,
        acc(&r.system),
        r.per_object.iter().filter(|o| o.ptz_frames == 0).count(),
        r.ptz_ms_per_frame
    );
    if let Some(f) = &r.follow {
        eprintln!("follow {}", serde_json::to_string(f)?);
    }
    Ok(())
}
