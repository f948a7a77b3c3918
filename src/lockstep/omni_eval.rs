//! Scoring the omni loop on a simulated scenario (`hybridcam eval`, the omni part).
//!
//! Ground truth comes from the simulator, the system output from [`OmniPipeline`]. Tracking is
//! scored with CLEAR MOT / ID metrics on the omni view; classification per ground-truth object
//! that crossed the classification region (the class of the track that matched it most often);
//! counting as objects that crossed the region vs objects the system classified.
//!
//! Rules (also in the README): the first `warmup_s` seconds are processed but not scored (the
//! background model starts from a frame full of traffic, as on a real site at start-up); a
//! ground-truth box less than 30 % visible, under 40 px², or with fewer visible pixels than 1.5x the
//! loop's `min_area` is *don't care*; an object *crossed*
//! the region when it was seen inside it (|θ| ≤ half-angle, and not don't care there) and is
//! outside it (or gone) at the end of the run — objects still inside at the end cannot have been classified yet.

use super::{frames_for, omni_config_for, LockstepError};
use crate::class::ObjectClass;
use crate::classify::knn::KnnModel;
use crate::eval::confusion::ConfusionReport;
use crate::eval::mot::MotSummary;
use crate::eval::omni_score::{score_omni, GtObjectInfo, GtObservation, OmniFrame as ScoreFrame, OmniScoreConfig, SystemTrack};
use crate::image::BgrImage;
use crate::omni::pipeline::{OmniConfig, OmniEvent, OmniPipeline};
use crate::sim::scenario::Scenario;
use crate::sim::Simulator;
use crate::track::tracker::TrackState;
use crate::omni::abl::AblParams;
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::time::Instant;

/// Settings of an omni evaluation run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OmniEvalParams {
    pub seconds: f64,
    pub warmup_s: f64,
    pub score: OmniScoreConfig,
    /// Report coasting (predicted, unmatched) tracks as hypotheses too.
    pub report_coasting: bool,
    /// Background model to use instead of the site's (e.g. bgslibrary-exact ABL for comparison).
    pub abl: Option<AblParams>,
}

impl Default for OmniEvalParams {
    fn default() -> Self {
        Self { seconds: 60.0, warmup_s: 2.0, score: OmniScoreConfig::default(), report_coasting: true, abl: None }
    }
}

/// The omni part of `hybridcam eval --json`.
#[derive(Debug, Clone, Serialize)]
pub struct OmniEvalReport {
    pub frames: u64,
    /// Ground-truth objects seen in the omni view after warm-up.
    pub objects: u64,
    pub classification: ConfusionReport,
    pub tracking: MotSummary,
    pub counting_truth: u64,
    pub counting_counted: u64,
    pub counting_accuracy: f64,
    pub spurious_tracks: u64,
    /// Mean wall time of the omni loop per frame (rendering excluded), ms.
    pub omni_ms_per_frame: f64,
    /// Per ground-truth object: id, true class, predicted class, track.
    pub per_object: Vec<ObjectOutcome>,
    /// Per track, the object it was matched to in most frames (`OmniScore::track_objects`).
    #[serde(skip)]
    pub track_objects: BTreeMap<u64, u64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct ObjectOutcome {
    pub id: u64,
    pub class: ObjectClass,
    pub crossed_region: bool,
    pub track: Option<u64>,
    pub predicted: Option<ObjectClass>,
    /// The kNN votes the track's omni class was decided on (index order of [`ObjectClass`]).
    pub omni_votes: Option<[u32; 4]>,
}

/// Runs the omni loop over `params.seconds` of `scenario` and scores it.
pub fn evaluate_omni(
    scenario: Scenario,
    model: &KnnModel,
    omni: Option<OmniConfig>,
    params: &OmniEvalParams,
    progress: impl FnMut(u64, u64),
) -> Result<OmniEvalReport, LockstepError> {
    evaluate_omni_with(Simulator::new(scenario)?, model, omni, params, progress, |_, _| Ok(()))
}

/// [`evaluate_omni`] on a given simulator, calling `per_frame(sim, omni_output)` after the omni
/// loop processed each frame and before the simulator steps, so another loop (the PTZ side) can
/// run in the same lockstep on the same objects.
pub fn evaluate_omni_with(
    mut sim: Simulator,
    model: &KnnModel,
    omni: Option<OmniConfig>,
    params: &OmniEvalParams,
    mut progress: impl FnMut(u64, u64),
    mut per_frame: impl FnMut(&mut Simulator, &crate::omni::pipeline::OmniFrame) -> Result<(), LockstepError>,
) -> Result<OmniEvalReport, LockstepError> {
    params.score.validate()?;
    let frames = frames_for(&sim, params.seconds)?;
    let mut cfg = omni.unwrap_or_else(|| omni_config_for(&sim));
    if let Some(abl) = params.abl {
        cfg.abl = abl;
    }
    let mut score_cfg = params.score;
    // Objects smaller than the blobs the loop keeps are don't care (opening also trims a blob's
    // rim, hence the margin).
    score_cfg.min_pixels = score_cfg.min_pixels.max(cfg.cleanup.min_area * 3 / 2);
    let region = cfg.region_half_deg;
    let mut pipeline = OmniPipeline::new(cfg, model)?;
    let (w, h) = (sim.scenario().omni.width as usize, sim.scenario().omni.height as usize);
    let mut frame = BgrImage::new(w, h);
    let warmup = (params.warmup_s * sim.fps()).round() as u64;

    let mut score_frames: Vec<ScoreFrame> = Vec::new();
    let mut objects: BTreeMap<u64, (ObjectClass, bool)> = BTreeMap::new(); // id → (class, seen inside)
    let mut inside_at_end: HashMap<u64, bool> = HashMap::new();
    let mut final_class: HashMap<u64, Option<ObjectClass>> = HashMap::new();
    let mut final_votes: HashMap<u64, [u32; 4]> = HashMap::new();
    let mut busy = std::time::Duration::ZERO;
    for i in 0..frames {
        sim.render_omni(&mut frame);
        let t0 = Instant::now();
        let out = pipeline.process_bgr(&frame)?;
        busy += t0.elapsed();
        for e in &out.events {
            if let OmniEvent::Classified { track_id, class, votes, .. } = *e {
                final_class.insert(track_id, class);
                final_votes.insert(track_id, votes);
            }
        }
        let truth = sim.truth();
        if i >= warmup {
            let mut gt = Vec::new();
            for o in &truth.objects {
                let Some(bbox) = o.omni_bbox else { continue };
                let id = o.id as u64;
                // Inside = in the region and scorable there (not don't care): an object too small
                // or too hidden for the loop to see is not expected to be classified or counted.
                let inside = o.omni_theta_deg.is_some_and(|t| t.abs() <= region)
                    && o.visible_fraction >= score_cfg.min_visible_fraction
                    && o.omni_pixels >= score_cfg.min_pixels
                    && bbox.area() >= score_cfg.min_area_px;
                let entry = objects.entry(id).or_insert((o.class, false));
                entry.1 |= inside;
                inside_at_end.insert(id, inside);
                gt.push(GtObservation { id, bbox, visible_fraction: o.visible_fraction, pixels: o.omni_pixels });
            }
            // Objects that left the view this frame are no longer inside.
            for (id, ins) in inside_at_end.iter_mut() {
                if !gt.iter().any(|g| g.id == *id) {
                    *ins = false;
                }
            }
            let tracks = out
                .tracks
                .iter()
                .filter(|t| t.state == TrackState::Confirmed || (params.report_coasting && t.state == TrackState::Coasting))
                .map(|t| SystemTrack { id: t.id, bbox: t.bbox, class: None })
                .collect();
            score_frames.push(ScoreFrame { frame: i, gt, tracks });
        }
        per_frame(&mut sim, out)?;
        sim.step();
        progress(i + 1, frames);
    }
    for e in pipeline.finish() {
        if let OmniEvent::Classified { track_id, class, votes, .. } = e {
            final_class.insert(track_id, class);
            final_votes.insert(track_id, votes);
        }
    }
    // A track's class is known only once it left the region; score every frame of the track
    // with its final class, so tracks lost right after classification are credited too.
    for f in &mut score_frames {
        for t in &mut f.tracks {
            t.class = final_class.get(&t.id).copied().flatten();
        }
    }
    let infos: Vec<GtObjectInfo> = objects
        .iter()
        .map(|(&id, &(class, seen_inside))| GtObjectInfo { id, class, crossed_region: seen_inside && !inside_at_end.get(&id).copied().unwrap_or(false) })
        .collect();
    let score = score_omni(score_cfg, &infos, &score_frames)?;
    let per_object = score
        .objects
        .iter()
        .map(|o| ObjectOutcome { id: o.id, class: o.class, crossed_region: o.crossed_region, track: o.track, predicted: o.predicted, omni_votes: o.track.and_then(|t| final_votes.get(&t).copied()) })
        .collect();
    Ok(OmniEvalReport {
        frames,
        objects: infos.len() as u64,
        classification: score.classification,
        tracking: score.tracking,
        counting_truth: score.counting.truth,
        counting_counted: score.counting.objects_counted,
        counting_accuracy: score.counting.accuracy,
        spurious_tracks: score.counting.spurious_tracks,
        omni_ms_per_frame: busy.as_secs_f64() * 1e3 / frames as f64,
        per_object,
        track_objects: score.track_objects,
    })
}
